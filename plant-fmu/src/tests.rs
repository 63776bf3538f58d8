//! The plant model's unit tests, on its Rust API (the FMI tests are the
//! crate's tests/ and the Python suite).

use super::*;

fmu_core::model_table_tests!(Plant, include_str!("../../docs/reference.md"));

#[test]
fn start_values_are_the_papers() {
    let v = Values::start(VARIABLES);
    assert_eq!(params(&v), Params::PAPER);
    assert_eq!(v.real(Var::theta2_0), 0.1);
}

#[test]
fn calculated_parameters_are_the_linearization() {
    let mut v = Values::start(VARIABLES);
    let mut plant = Plant::new(&v);
    plant.calculate(&mut v).unwrap();
    let (a, b) = linearization_of(&v);
    let (a_ref, b_ref) = Params::PAPER.linearize_upright();
    assert_eq!(a, a_ref);
    assert_eq!(b, b_ref);
}

#[test]
fn state_round_trips_through_save_and_restore() {
    let v = Values::start(VARIABLES);
    let mut plant = Plant::new(&v);
    plant.x = State::new(0.1, -0.2, 0.3, -0.4);
    plant.solver.set_h_next(1e-3);
    let saved = plant.save();
    let mut other = Plant::new(&v);
    other.restore(saved.clone(), &v).unwrap();
    assert_eq!(other.x, plant.x);
    assert_eq!(other.solver.h_next(), 1e-3);
    let mut bad = saved;
    bad.x[2] = f64::NAN;
    assert!(other.restore(bad, &v).is_err());
}

/// A master that reads only the state leaves the energy, the encoders and
/// the accelerations to be computed when they are read: then they are the
/// values of an instance that computed everything at every step.
#[test]
fn values_computed_when_read_are_those_computed_every_step() {
    use fmu_core::Value;
    use model_description::ValueType;
    let every: Vec<u32> = (0..INFO.variables.len() as u32)
        .filter(|&vr| INFO.variables[vr as usize].value_type() == ValueType::Real)
        .collect();
    let state: Vec<u32> = STATE_VARS.iter().map(|v| v.index() as u32).collect();
    let read = |inst: &mut fmu_core::Instance<Plant>, vrs: &[u32]| {
        let mut out = vec![0.0; vrs.len()];
        let status = inst.get("get", ValueType::Real, vrs, &mut out, |v| match v {
            Value::Float64(x) => x,
            other => panic!("{other:?}"),
        });
        assert_eq!(status, fmu_core::Status::Ok);
        out
    };
    let noisy = |inst: &mut fmu_core::Instance<Plant>| {
        let vrs = [Var::noise_std_1, Var::noise_std_2].map(|v| v.index() as u32);
        inst.set("set", ValueType::Real, &vrs, |_| Value::Float64(1e-3))
    };
    let mut lazy = fmu_core::fmu_states::instance_for_tests::<Plant>(false);
    let mut eager = fmu_core::fmu_states::instance_for_tests::<Plant>(false);
    for inst in [&mut lazy, &mut eager] {
        assert_eq!(noisy(inst), fmu_core::Status::Ok);
        assert_eq!(inst.exit_initialization("exit"), fmu_core::Status::Ok);
    }
    let u = [Var::u.index() as u32];
    for k in 0..200 {
        let voltage = |_| Value::Float64(((k % 13) as f64 - 6.0) * 0.5);
        for inst in [&mut lazy, &mut eager] {
            assert_eq!(
                inst.set("set", ValueType::Real, &u, voltage),
                fmu_core::Status::Ok
            );
            let t = k as f64 * 1e-3;
            assert_eq!(inst.do_step("step", t, 1e-3), fmu_core::Status::Ok);
        }
        let all = read(&mut eager, &every);
        let x = read(&mut lazy, &state);
        assert_eq!(x, read(&mut eager, &state));
        if k % 7 == 0 {
            assert_eq!(read(&mut lazy, &every), all, "step {k}");
        }
    }
}

/// Forged FMU states (checksum recomputed) that a run cannot
/// produce are refused, naming what is wrong, and change nothing.
#[test]
fn forged_fmu_states_are_refused() {
    use fmu_core::fmu_states::forgery_refusal;
    use fmu_core::snapshot::Body;
    use fmu_core::{MachineState, Value};
    type Forge = Box<dyn FnOnce(&mut Body<SavedPlant>)>;
    let running: [(&str, Forge); 10] = [
        (
            "has an energy that is not a finite number",
            Box::new(|b| b.model.x = [0.0, 0.0, 1e160, 1e160]),
        ),
        (
            "the time 0.001 is after the stopTime 0.0005",
            Box::new(|b| b.experiment.stop_time = Some(0.5e-3)),
        ),
        (
            "invalid value of m2 in the buffer",
            Box::new(|b| b.values.set_real(Var::m2, -1.0)),
        ),
        (
            "the value of linear has the wrong type",
            Box::new(|b| b.values.set(Var::linear.index(), Value::Float64(0.5))),
        ),
        ("invalid model state", Box::new(|b| b.model.x[1] = f64::NAN)),
        (
            "startTime NaN is not a finite number",
            Box::new(|b| b.experiment.start_time = f64::NAN),
        ),
        (
            "stopTime -1",
            Box::new(|b| b.experiment.stop_time = Some(-1.0)),
        ),
        (
            "the last successful time NaN is not a finite number",
            Box::new(|b| b.last_successful_time = f64::NAN),
        ),
        (
            "the time -1 is before the startTime",
            Box::new(|b| b.clock = fmu_core::Clock::starting_at(0.0).at(-1.0)),
        ),
        (
            "in the buffer, but the model computes",
            Box::new(|b| {
                b.dirty = false;
                b.values.set_real(Var::alpha2, 1e300);
            }),
        ),
    ];
    let uninitialized: [(&str, Forge); 1] = [(
        "the model's run has not started, but the state machine is in StepComplete",
        Box::new(|b| b.machine = MachineState::StepComplete),
    )];
    let mut unexplained = Vec::new();
    for (step, cases) in [
        (true, Vec::from(running)),
        (false, Vec::from(uninitialized)),
    ] {
        let mut inst = fmu_core::fmu_states::instance_for_tests::<Plant>(step);
        for (reason, forge) in cases {
            let why = forgery_refusal(&mut inst, forge);
            if !why.contains(reason) {
                unexplained.push(format!("expected \"{reason}\" in: {why}"));
            }
        }
        assert!(inst.fmu_states.is_empty());
    }
    assert!(unexplained.is_empty(), "{unexplained:#?}");
}
