//! `Plants` on the project's plant FMU (`dist/RotaryInvertedPendulum.fmu`,
//! built by `./scripts/build`): instances on worker threads give the bits of
//! one instance stepped alone, a reset instance those of a new one, and bad
//! input is refused with a message naming what is wrong.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use cosim::{Fmu, Plants, PlantsSpec};

fn plant_fmu() -> Arc<Fmu> {
    let path: PathBuf = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join("dist")
        .join("RotaryInvertedPendulum.fmu");
    assert!(
        path.is_file(),
        "{} is missing: run ./scripts/build first",
        path.display()
    );
    Arc::new(Fmu::from_path("plant", &path).unwrap())
}

fn spec(threads: usize) -> PlantsSpec {
    PlantsSpec {
        inputs: vec!["u".into()],
        observe: ["theta1", "theta2", "omega1", "omega2", "theta2_meas"]
            .map(String::from)
            .to_vec(),
        parameters: ["theta2_0", "m2", "noise_std_2", "noise_seed", "linear"]
            .map(String::from)
            .to_vec(),
        step: 1e-3,
        steps_per_action: 5,
        threads,
    }
}

/// Instance i: its own initial angle, mass and noise seed.
fn parameters(i: usize) -> Vec<f64> {
    vec![
        0.05 + 0.01 * i as f64,
        0.022 * (1.0 + 0.02 * i as f64),
        1e-3,
        i as f64,
        0.0,
    ]
}

fn inputs(count: usize, k: usize) -> Vec<f64> {
    (0..count)
        .map(|i| ((k * 7 + i * 3) % 11) as f64 * 0.4 - 2.0)
        .collect()
}

/// The observations of `count` instances over `actions` actions.
fn trajectory(plants: &Plants, count: usize, actions: usize) -> Vec<f64> {
    let indices: Vec<usize> = (0..count).collect();
    let values: Vec<f64> = indices.iter().flat_map(|&i| parameters(i)).collect();
    let (mut all, _) = plants.reset(&indices, &values).unwrap();
    for k in 0..actions {
        all.extend(plants.step(&inputs(count, k)).unwrap().0);
    }
    all
}

#[test]
fn threads_give_the_bits_of_one_thread() {
    let fmu = plant_fmu();
    let count = 7;
    let one = trajectory(
        &Plants::new(fmu.clone(), count, spec(1)).unwrap(),
        count,
        200,
    );
    let three = trajectory(&Plants::new(fmu, count, spec(3)).unwrap(), count, 200);
    assert_eq!(one.len(), count * 5 * 201);
    assert!(one.iter().all(|x| x.is_finite()));
    assert_eq!(one, three);
    // the instances differ from each other (each its own parameters and noise)
    assert_ne!(one[0..5], one[5..10]);
}

#[test]
fn a_plant_among_many_is_the_plant_alone() {
    let fmu = plant_fmu();
    let many = trajectory(&Plants::new(fmu.clone(), 4, spec(2)).unwrap(), 4, 100);
    // instance 2 alone, stepped through the FMI calls directly
    let mut alone = fmu.instantiate("alone").unwrap();
    alone.setup_experiment(0.0).unwrap();
    let md = &fmu.model_description;
    let vr = |name: &str| md.variable(name).unwrap().value_reference;
    let p = parameters(2);
    alone
        .set_real(&[vr("theta2_0"), vr("m2"), vr("noise_std_2")], &p[..3])
        .unwrap();
    alone.set_integer(&[vr("noise_seed")], &[2]).unwrap();
    alone.set_boolean(&[vr("linear")], &[0]).unwrap();
    alone.enter_initialization_mode().unwrap();
    alone.exit_initialization_mode().unwrap();
    let observe: Vec<u32> = spec(1).observe.iter().map(|n| vr(n)).collect();
    let mut out = [0.0; 5];
    let mut t = 0.0;
    for k in 0..=100 {
        if k > 0 {
            alone.set_real(&[vr("u")], &inputs(4, k - 1)[2..3]).unwrap();
            for _ in 0..5 {
                alone.do_step(t, 1e-3).unwrap();
                t += 1e-3;
            }
        }
        alone.get_real(&observe, &mut out).unwrap();
        let row = k * 4 + 2;
        assert_eq!(out[..], many[row * 5..row * 5 + 5], "action {k}");
    }
}

#[test]
fn a_reset_instance_replays_a_new_one() {
    let fmu = plant_fmu();
    let plants = Plants::new(fmu, 2, spec(1)).unwrap();
    let first = trajectory(&plants, 2, 50);
    // other episodes in between, then the first again on the same (reset) instances
    plants
        .reset(&[1, 0], &[parameters(5), parameters(6)].concat())
        .unwrap();
    plants.step(&[3.0, -3.0]).unwrap();
    assert_eq!(trajectory(&plants, 2, 50), first);
}

#[test]
fn a_reset_of_some_instances_answers_in_their_order() {
    let plants = Plants::new(plant_fmu(), 5, spec(2)).unwrap();
    let (obs, _) = plants
        .reset(&[4, 0], &[parameters(4), parameters(0)].concat())
        .unwrap();
    assert_eq!(obs[1], parameters(4)[0]); // theta2 of instance 4 first
    assert_eq!(obs[6], parameters(0)[0]);
}

#[test]
fn a_step_that_restarts_some_instances_is_a_step_of_the_others_and_a_reset() {
    let fmu = plant_fmu();
    let (count, restarts) = (5, [3, 0]);
    let values = [parameters(7), parameters(8)].concat();
    let (merged, apart) = (
        Plants::new(fmu.clone(), count, spec(2)).unwrap(),
        Plants::new(fmu, count, spec(2)).unwrap(),
    );
    let (mut merged_rows, mut apart_rows) = (
        trajectory(&merged, count, 10),
        trajectory(&apart, count, 10),
    );
    let (obs, _) = merged
        .step_restarting(&inputs(count, 10), &restarts, &values)
        .unwrap();
    let (mut expected, _) = apart.step(&inputs(count, 10)).unwrap();
    let (reset, _) = apart.reset(&restarts, &values).unwrap();
    let n_obs = obs.len() / count;
    for (row, &i) in restarts.iter().enumerate() {
        expected[i * n_obs..(i + 1) * n_obs]
            .copy_from_slice(&reset[row * n_obs..(row + 1) * n_obs]);
    }
    assert_eq!(obs, expected);
    assert_eq!(obs[3 * n_obs + 1], parameters(7)[0]); // instance 3 starts at its theta2_0
    for k in 11..40 {
        merged_rows.extend(merged.step(&inputs(count, k)).unwrap().0);
        apart_rows.extend(apart.step(&inputs(count, k)).unwrap().0);
    }
    assert_eq!(merged_rows, apart_rows);
    let twice = [parameters(1), parameters(1)].concat();
    let message = refusal(merged.step_restarting(&inputs(count, 0), &[1, 1], &twice));
    assert!(
        message.contains("step: instance 1 given twice"),
        "{message}"
    );
}

fn refusal(result: Result<impl std::fmt::Debug, cosim::Error>) -> String {
    result.unwrap_err().to_string()
}

#[test]
fn bad_input_is_refused_naming_what_is_wrong() {
    let fmu = plant_fmu();
    // A spec edited by `edit` is refused with a message holding every one of `words`.
    let refused_saying = |edit: &dyn Fn(&mut PlantsSpec), words: &[&str]| {
        let mut s = spec(1);
        edit(&mut s);
        let message = refusal(Plants::new(fmu.clone(), 2, s));
        assert!(words.iter().all(|w| message.contains(w)), "{message}");
    };
    refused_saying(
        &|s| s.observe.push("theta3".into()),
        &["theta3", "no such variable"],
    );
    refused_saying(&|s| s.observe.push("m2".into()), &["m2", "output"]);
    refused_saying(&|s| s.inputs = vec!["theta1".into()], &["theta1", "input"]);
    refused_saying(
        &|s| s.parameters.push("u".into()),
        &["parameter u", "not a parameter"],
    );
    refused_saying(&|s| s.step = -1e-3, &["step -0.001"]);
    refused_saying(&|s| s.steps_per_action = 0, &["steps_per_action"]);
    refused_saying(&|s| s.threads = 0, &["threads 0"]);
    assert!(refusal(Plants::new(fmu.clone(), 0, spec(1))).contains("count 0"));

    let plants = Plants::new(fmu, 2, spec(2)).unwrap();
    let message = refusal(plants.step(&[0.0, 0.0]));
    assert!(message.contains("has not been reset"), "{message}");
    let mut p = parameters(0);
    p[3] = 1.5;
    let message = refusal(plants.reset(&[0], &p));
    assert!(
        message.contains("noise_seed = 1.5") && message.contains("whole number"),
        "{message}"
    );
    p[3] = 0.0;
    p[4] = 2.0;
    let message = refusal(plants.reset(&[0], &p));
    assert!(
        message.contains("linear = 2") && message.contains("Boolean"),
        "{message}"
    );
    let message = refusal(plants.reset(&[2], &parameters(0)));
    assert!(message.contains("instance 2 does not exist"), "{message}");
    let message = refusal(plants.reset(&[0, 0], &[parameters(0), parameters(0)].concat()));
    assert!(message.contains("given twice"), "{message}");
    // the FMU's own refusal of a parameter value, with its message
    let mut p = parameters(0);
    p[1] = -1.0;
    let message = refusal(plants.reset(&[0], &p));
    assert!(
        message.contains("plant[0]") && message.contains("m2"),
        "{message}"
    );
    plants
        .reset(&[0, 1], &[parameters(0), parameters(1)].concat())
        .unwrap();
    let message = refusal(plants.step(&[0.0, f64::NAN]));
    assert!(
        message.contains("input u of instance 1 is NaN"),
        "{message}"
    );
    let message = refusal(plants.step(&[0.0]));
    assert!(
        message.contains("1 input values for 2 instances"),
        "{message}"
    );
    // after refusals the plants still run
    assert!(plants.step(&[0.0, 0.0]).is_ok());
}
