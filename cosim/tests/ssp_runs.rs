//! The master on the project's SSP (`dist/RotaryInvertedPendulumLoop.ssp`,
//! built by `./scripts/build`) and on broken copies of it: the parameter set
//! is applied, the orderings differ as they must, and every error names the
//! component and the variable. (Bit-identity with the fmpy master is
//! tests/test_native_master.py.)

use std::io::{Cursor, Read, Seek, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering as AtomicOrdering};

use cosim::{Ordering, Parameter, RunSettings, System, Value};

fn dist_ssp() -> PathBuf {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join("dist")
        .join("RotaryInvertedPendulumLoop.ssp");
    assert!(
        path.is_file(),
        "{} is missing: run ./scripts/build first",
        path.display()
    );
    path
}

/// The zip archive `from` written to `to` with `edit` applied to the bytes of
/// `entry` (and entries named in `drop` left out).
fn rezipped<W: Write + Seek>(
    from: impl Read + Seek,
    to: W,
    entry: &str,
    edit: impl Fn(Vec<u8>) -> Vec<u8>,
    drop: &[&str],
) -> W {
    let mut archive = zip::ZipArchive::new(from).unwrap();
    let mut writer = zip::ZipWriter::new(to);
    for i in 0..archive.len() {
        let mut file = archive.by_index(i).unwrap();
        let name = file.name().to_owned();
        if drop.contains(&name.as_str()) {
            continue;
        }
        let mut bytes = Vec::new();
        file.read_to_end(&mut bytes).unwrap();
        if name == entry {
            bytes = edit(bytes);
        }
        writer
            .start_file(name, zip::write::SimpleFileOptions::default())
            .unwrap();
        writer.write_all(&bytes).unwrap();
    }
    writer.finish().unwrap()
}

/// A copy of the project's SSP, in the temporary directory, with `edit` applied
/// to the bytes of one entry (and entries named in `drop` left out).
fn edited_ssp_bytes(entry: &str, edit: impl Fn(Vec<u8>) -> Vec<u8>, drop: &[&str]) -> PathBuf {
    static COUNT: AtomicUsize = AtomicUsize::new(0);
    let out = std::env::temp_dir().join(format!(
        "cosim-test-{}-{}.ssp",
        std::process::id(),
        COUNT.fetch_add(1, AtomicOrdering::Relaxed)
    ));
    let from = std::fs::File::open(dist_ssp()).unwrap();
    rezipped(
        from,
        std::fs::File::create(&out).unwrap(),
        entry,
        edit,
        drop,
    );
    out
}

/// A copy of the project's SSP with `edit` applied to the text of one entry
/// (and entries named in `drop` left out).
fn edited_ssp(entry: &str, edit: impl Fn(String) -> String, drop: &[&str]) -> PathBuf {
    let text = |bytes: Vec<u8>| edit(String::from_utf8(bytes).unwrap()).into_bytes();
    edited_ssp_bytes(entry, text, drop)
}

/// The project's SSP with its SystemStructure.ssd edited (and the entries in
/// `drop` left out) is refused, with a message that holds each of `expected`.
fn refused(edit: impl Fn(String) -> String, drop: &[&str], expected: &[&str]) {
    let ssp = edited_ssp("SystemStructure.ssd", edit, drop);
    let loaded = System::from_ssp(&ssp);
    std::fs::remove_file(&ssp).ok();
    let message = match loaded {
        Ok(_) => panic!("the edited SSP loaded"),
        Err(e) => e.to_string(),
    };
    for part in expected {
        assert!(message.contains(part), "{part:?} not in: {message}");
    }
}

fn settings(ordering: Ordering, stop: f64) -> RunSettings {
    RunSettings::new(0.0, stop, 1e-3, ordering)
}

fn gains(run: &cosim::Run) -> Vec<f64> {
    (1..=4)
        .map(|i| {
            let name = format!("controller.K{i}");
            match run.after_init.iter().find(|(n, _)| *n == name) {
                Some((_, Value::Real(k))) => *k,
                other => panic!("{name}: {other:?}"),
            }
        })
        .collect()
}

#[test]
fn the_project_ssp_balances_in_every_ordering() {
    let system = System::from_ssp(&dist_ssp()).unwrap();
    assert_eq!(
        system
            .components
            .iter()
            .map(|c| c.name.as_str())
            .collect::<Vec<_>>(),
        ["plant", "controller"]
    );
    assert_eq!(system.experiment.stop_time, Some(10.0));
    let mut final_theta2 = Vec::new();
    for ordering in Ordering::ALL {
        let run = system.run(&settings(ordering, 10.0)).unwrap();
        let rec = &run.recording;
        assert_eq!(rec.rows(), 10_001);
        assert_eq!(rec.columns[..2], ["plant.theta1", "plant.theta2"]);
        let theta2 = rec.column("plant.theta2").unwrap();
        assert_eq!(theta2[0], 0.1, "x0 of the SSV");
        assert!(
            theta2.iter().all(|x| x.abs() <= 0.1 + 1e-3),
            "{ordering}: balanced"
        );
        assert!(theta2[10_000].abs() < 1e-6, "{ordering}: settled");
        final_theta2.push(theta2[20]);
    }
    // The orderings differ (one step of delay, open-loop start) but not by much.
    assert!(final_theta2[0] != final_theta2[1] && final_theta2[1] != final_theta2[2]);
}

#[test]
fn gauss_seidel_has_no_extra_delay_and_jacobi_starts_with_zero_connectors() {
    let system = System::from_ssp(&dist_ssp()).unwrap();
    let gs = system.run(&settings(Ordering::GaussSeidel, 0.01)).unwrap();
    let jacobi = system.run(&settings(Ordering::Jacobi, 0.01)).unwrap();
    let ivp = system.run(&settings(Ordering::JacobiIvp, 0.01)).unwrap();
    let k = gains(&gs);
    let u_of = |run: &cosim::Run| run.recording.column("controller.u").unwrap();
    // Gauss-Seidel: u(t0) = -K x(t0) with x0 = [0, 0.1, 0, 0].
    assert_eq!(u_of(&gs)[0], -(k[1] * 0.1));
    // Jacobi: the controller's inputs start at zero, so u = 0 for the first
    // two plant steps; with initial value propagation u(t0) is -K x(t0).
    assert_eq!(u_of(&jacobi)[0], 0.0);
    assert_eq!(u_of(&jacobi)[1], 0.0);
    assert_eq!(u_of(&ivp)[0], u_of(&gs)[0]);
    // The plant in jacobi-ivp steps [t0, t1) with u(t0), as in Gauss-Seidel.
    let theta2 = |run: &cosim::Run| run.recording.column("plant.theta2").unwrap();
    assert_eq!(theta2(&ivp)[1], theta2(&gs)[1]);
    assert!(theta2(&jacobi)[1] != theta2(&gs)[1]);
}

/// Recording a few variables reads less (in Gauss-Seidel the plant's states
/// only once per point) but gives the same values as recording every output.
/// The few, all Reals, run as the lists of FMI calls, and every output (the
/// controller's include Integers) as the general walk: this holds the lists to
/// the walk bit for bit, in every ordering.
#[test]
fn recording_fewer_variables_changes_no_value() {
    let system = System::from_ssp(&dist_ssp()).unwrap();
    let few = [
        "plant.omega2",
        "controller.u",
        "plant.theta2",
        "plant.current",
    ];
    for ordering in Ordering::ALL {
        let every = system.run(&settings(ordering, 2.0)).unwrap();
        let mut chosen = settings(ordering, 2.0);
        chosen.record = Some(few.map(String::from).to_vec());
        let run = system.run(&chosen).unwrap();
        assert_eq!(run.recording.columns, few);
        assert_eq!(run.recording.time, every.recording.time);
        for name in few {
            // bit for bit: both are the FMUs' own values
            assert_eq!(
                run.recording.column(name),
                every.recording.column(name),
                "{ordering}: {name}"
            );
        }
    }
}

/// A Gauss-Seidel point that reads and sets only Reals is walked as its list
/// of FMI calls; a capturing run (the one `fmus_alone` makes, which keeps the
/// connector values) walks the general actions. Both give the same run, bit
/// for bit, recording the states and u or every output, with a set-point step
/// (which drives an input, so both walk the actions) or without.
#[test]
fn the_real_calls_of_a_point_run_as_its_actions_do() {
    let system = System::from_ssp(&dist_ssp()).unwrap();
    let mut few = settings(Ordering::GaussSeidel, 1.0);
    few.record = Some(cosim::batch::SIGNALS.map(String::from).to_vec());
    let mut stepped = settings(Ordering::GaussSeidel, 1.0);
    stepped.step_inputs = vec![cosim::StepInput {
        variable: "controller.theta1_ref".into(),
        before: 0.0,
        after: 0.2,
        at: 0.5,
    }];
    for s in [settings(Ordering::GaussSeidel, 1.0), few, stepped] {
        let fast = system.run(&s).unwrap();
        let (general, _) = system.fmus_alone(&s, false).unwrap();
        assert_eq!(fast.recording.columns, general.recording.columns);
        assert_eq!(fast.recording.time, general.recording.time);
        let bits = |run: &cosim::Run| {
            run.recording
                .values
                .iter()
                .map(|v| v.to_bits())
                .collect::<Vec<_>>()
        };
        assert_eq!(bits(&fast), bits(&general), "{:?}", s.record);
    }
}

/// A variable read at the end of a run is its recorded last value, bit for
/// bit, in every ordering; the metrics from it are those from the recording,
/// and a name that is not a variable is refused before the run.
#[test]
fn values_read_at_the_end_are_the_last_recorded_ones() {
    let system = System::from_ssp(&dist_ssp()).unwrap();
    let at_end = ["controller.effort", "controller.cost", "plant.current"];
    for ordering in Ordering::ALL {
        let every = system.run(&settings(ordering, 2.0)).unwrap();
        let mut chosen = settings(ordering, 2.0);
        chosen.record = Some(cosim::batch::SIGNALS.map(String::from).to_vec());
        chosen.at_end = at_end.map(String::from).to_vec();
        let run = system.run(&chosen).unwrap();
        assert_eq!(run.recording.columns, cosim::batch::SIGNALS);
        let read: Vec<(&str, f64)> = run
            .at_end
            .iter()
            .map(|(name, value)| (name.as_str(), value.as_f64().unwrap()))
            .collect();
        let recorded: Vec<(&str, f64)> = at_end
            .iter()
            .map(|&name| (name, every.recording.last(name).unwrap()))
            .collect();
        assert_eq!(read, recorded, "{ordering}");
        // the effort and cost end where the recorded ones do, and grew on the way
        assert!(recorded[0].1 > 0.0 && recorded[1].1 > 0.0, "{recorded:?}");
        assert_eq!(
            cosim::batch::metrics_of(&run, &chosen).map(|m| m.map(f64::to_bits)),
            cosim::batch::metrics_of(&every, &settings(ordering, 2.0)).map(|m| m.map(f64::to_bits)),
            "{ordering}"
        );
    }
    let mut wrong = settings(Ordering::GaussSeidel, 0.01);
    wrong.at_end = vec!["controller.efort".into()];
    let message = system.run(&wrong).unwrap_err().to_string();
    assert!(
        message.contains("efort") && message.contains("controller"),
        "{message}"
    );
    let mut neither = settings(Ordering::GaussSeidel, 0.01);
    neither.record = Some(cosim::batch::SIGNALS.map(String::from).to_vec());
    let run = system.run(&neither).unwrap();
    let message = cosim::batch::metrics_of(&run, &neither).unwrap_err();
    assert!(
        message.contains("controller.effort") && message.contains("at the end"),
        "{message}"
    );
}

/// The project's SSP whose plant declares one more variable, a String
/// calculated parameter `label` (no FMU of the project has a String variable).
fn ssp_with_a_string_variable() -> PathBuf {
    let label = |bytes: Vec<u8>| {
        let text = String::from_utf8(bytes).unwrap();
        assert!(text.contains("  </ModelVariables>"));
        let variable = "    <ScalarVariable name=\"label\" valueReference=\"999999\" \
                        causality=\"calculatedParameter\" variability=\"fixed\">\n      \
                        <String/>\n    </ScalarVariable>\n  </ModelVariables>";
        text.replace("  </ModelVariables>", variable).into_bytes()
    };
    let plant = |fmu: Vec<u8>| {
        let to = Cursor::new(Vec::new());
        rezipped(Cursor::new(fmu), to, "modelDescription.xml", label, &[]).into_inner()
    };
    edited_ssp_bytes("resources/RotaryInvertedPendulum.fmu", plant, &[])
}

/// A String variable named to be recorded, read after initialization or read
/// at the end is refused before the run, naming it; the default list of
/// values read after initialization leaves it out, and the run goes on.
#[test]
fn a_string_variable_is_refused_wherever_a_run_would_read_it() {
    let ssp = ssp_with_a_string_variable();
    let loaded = System::from_ssp(&ssp);
    std::fs::remove_file(&ssp).ok();
    let system = loaded.unwrap();
    let label = || vec!["plant.label".to_owned()];
    let refusal = |edit: &dyn Fn(&mut RunSettings), what: &str| {
        let mut chosen = settings(Ordering::GaussSeidel, 0.01);
        edit(&mut chosen);
        let message = system.run(&chosen).unwrap_err().to_string();
        let expected = format!("plant.label: String variables cannot be {what}");
        assert!(message.contains(&expected), "{message}");
    };
    refusal(&|s| s.record = Some(label()), "recorded");
    refusal(
        &|s| s.after_init = Some(label()),
        "read after initialization",
    );
    refusal(&|s| s.at_end = label(), "read at the end");
    let run = system.run(&settings(Ordering::GaussSeidel, 0.01)).unwrap();
    let plain = System::from_ssp(&dist_ssp()).unwrap();
    let expected = plain.run(&settings(Ordering::GaussSeidel, 0.01)).unwrap();
    let names = |run: &cosim::Run| -> Vec<String> {
        run.after_init
            .iter()
            .map(|(name, _)| name.clone())
            .collect()
    };
    assert!(!names(&expected).is_empty());
    assert_eq!(names(&run), names(&expected));
}

/// Each FMU stepped alone with its inputs replayed does the coupled run's
/// work: it ends where the coupled run ends, bit for bit, in every ordering.
#[test]
fn fmus_stepped_alone_replay_the_coupled_run() {
    let system = System::from_ssp(&dist_ssp()).unwrap();
    for ordering in Ordering::ALL {
        for read in [false, true] {
            let (run, alone) = system.fmus_alone(&settings(ordering, 1.0), read).unwrap();
            let rows = run.recording.rows();
            assert_eq!(
                alone
                    .iter()
                    .map(|a| a.component.as_str())
                    .collect::<Vec<_>>(),
                ["plant", "controller"]
            );
            for a in &alone {
                assert_eq!(a.steps, 1000);
                assert!(a.seconds > 0.0, "{}: timed", a.component);
                assert!(
                    a.init_seconds > 0.0,
                    "{}: initialization timed",
                    a.component
                );
                assert!(!a.last.is_empty());
                for (name, value) in &a.last {
                    let column = run.recording.column(name).unwrap();
                    assert_eq!(
                        value.to_bits(),
                        column[rows - 1].to_bits(),
                        "{ordering}: {name}"
                    );
                }
            }
        }
    }
}

/// A step input is set by the master at every point from its time on: the
/// run is the plain run until then, and u jumps by K1 x1_ref at it.
#[test]
fn a_step_input_changes_the_run_from_its_time_on() {
    let system = System::from_ssp(&dist_ssp()).unwrap();
    for ordering in Ordering::ALL {
        let plain = system.run(&settings(ordering, 0.02)).unwrap();
        let mut stepped = settings(ordering, 0.02);
        stepped.step_inputs = vec![cosim::StepInput {
            variable: "controller.theta1_ref".into(),
            before: 0.0,
            after: 0.2,
            at: 0.01,
        }];
        let run = system.run(&stepped).unwrap();
        let u = run.recording.column("controller.u").unwrap();
        let u_plain = plain.recording.column("controller.u").unwrap();
        // the first point with t >= 0.01 (row 10, or one later where Jacobi reads u before its step)
        let first = u.iter().zip(&u_plain).position(|(a, b)| a != b).unwrap();
        assert!(
            (10..=12).contains(&first),
            "{ordering}: u changes at row {first}"
        );
        assert_eq!(
            u[..first],
            u_plain[..first],
            "{ordering}: the same run until then"
        );
        // u = -K (x - x_ref) from the same x: it moves by K1 x1_ref (to rounding)
        let jump = gains(&run)[0] * 0.2;
        assert!(
            ((u[first] - u_plain[first]) - jump).abs() <= 1e-9 * jump.abs(),
            "{ordering}: u jumps by {} instead of K1 x1_ref = {jump}",
            u[first] - u_plain[first]
        );
    }
}

#[test]
fn the_parameter_set_and_set_values_are_applied() {
    let system = System::from_ssp(&dist_ssp()).unwrap();
    let bound: Vec<_> = system
        .parameters
        .iter()
        .map(|p| format!("{}.{}", p.component, p.variable))
        .collect();
    assert!(bound.contains(&"controller.q1".to_owned()) && bound.contains(&"plant.m2".to_owned()));
    let default = system.run(&settings(Ordering::GaussSeidel, 0.01)).unwrap();
    // A q1 changed in the SSV itself changes K.
    let ssp = edited_ssp(
        "resources/PaperDefaults.controller.ssv",
        |ssv| {
            let at = ssv.find("name=\"q1\"").expect("q1 in the controller's SSV");
            let value = at + ssv[at..].find("value=\"").unwrap() + 7;
            let end = value + ssv[value..].find('"').unwrap();
            format!("{}50.0{}", &ssv[..value], &ssv[end..])
        },
        &[],
    );
    let changed = System::from_ssp(&ssp).unwrap();
    let q1_50 = changed.run(&settings(Ordering::GaussSeidel, 0.01)).unwrap();
    let (k0, k50) = (gains(&default), gains(&q1_50));
    // The SSV's Q3 has q1 = 100: a lighter arm weight lowers |K1|.
    assert!(
        k50[0].abs() < k0[0].abs() * 0.9,
        "q1 = 50 lowers |K1|: {k0:?} -> {k50:?}"
    );
    // The same change given at run time (as --set does) gives the same K, bit for bit.
    let mut set = settings(Ordering::GaussSeidel, 0.01);
    set.parameters.push(Parameter {
        component: "controller".into(),
        variable: "q1".into(),
        value: Value::Integer(50),
    });
    assert_eq!(gains(&system.run(&set).unwrap()), k50);
    // And an enumeration by item name.
    set.parameters = vec![Parameter {
        component: "controller".into(),
        variable: "design".into(),
        value: Value::Text("pole_placement".into()),
    }];
    let fsf = system.run(&set).unwrap();
    assert!(gains(&fsf) != k0);
    std::fs::remove_file(ssp).ok();
}

#[test]
fn bad_parameters_name_the_component_and_variable() {
    let system = System::from_ssp(&dist_ssp()).unwrap();
    let cases = [
        ("controller", "q9", Value::Real(1.0), "controller.q9: "),
        (
            "controller",
            "design",
            Value::Text("fuzzy".into()),
            "\"fuzzy\" is not an item of DesignMethod",
        ),
        (
            "controller",
            "K1",
            Value::Real(1.0),
            "is a calculatedParameter, not a parameter or input",
        ),
        (
            "plant",
            "m2",
            Value::Text("heavy".into()),
            "plant.m2: \"heavy\" is not a valid Real value",
        ),
        ("pump", "m2", Value::Real(1.0), "there is no component pump"),
    ];
    for (component, variable, value, expected) in cases {
        let mut s = settings(Ordering::GaussSeidel, 0.01);
        s.parameters.push(Parameter {
            component: component.into(),
            variable: variable.into(),
            value,
        });
        let failure = system.run(&s).unwrap_err();
        assert!(failure.partial.is_none());
        let message = failure.error.to_string();
        assert!(message.contains(expected), "{message}");
    }
    // A value the FMU itself refuses: its own message, with the component.
    let mut s = settings(Ordering::GaussSeidel, 0.01);
    s.parameters.push(Parameter {
        component: "plant".into(),
        variable: "m2".into(),
        value: Value::Real(-1.0),
    });
    let message = system.run(&s).unwrap_err().error.to_string();
    assert!(message.starts_with("plant: fmi2"), "{message}");
    assert!(
        message.contains("m2"),
        "the FMU's message names the parameter: {message}"
    );
}

#[test]
fn a_missing_fmu_is_named_with_its_component() {
    refused(
        |s| s,
        &["resources/StateFeedbackController.fmu"],
        &[
            "component controller",
            "StateFeedbackController.fmu is missing",
        ],
    );
}

#[test]
fn an_unknown_connector_is_named() {
    // In a connection only.
    refused(
        |s| {
            s.replace(
                "endElement=\"controller\" endConnector=\"omega2\"",
                "endElement=\"controller\" endConnector=\"omega3\"",
            )
        },
        &[],
        &[
            "connection plant.omega2 -> controller.omega3",
            "controller has no connector omega3",
        ],
    );
    // Declared in the SSD but not in the FMU.
    refused(
        |s| {
            s.replace(
                "<ssd:Connector name=\"energy\"",
                "<ssd:Connector name=\"power\"",
            )
        },
        &[],
        &["component plant, connector power", "has no such variable"],
    );
}

/// The text of `entry` with the type element of one connector replaced.
fn retyped(ssd: &str, connector: &str, new_type: &str) -> String {
    let at = ssd.find(connector).unwrap();
    let start = at + ssd[at..].find("<ssc:").unwrap();
    let end = start + ssd[start..].find("/>").unwrap() + 2;
    format!("{}{new_type}{}", &ssd[..start], &ssd[end..])
}

const PLANT_U: &str = "<ssd:Connector name=\"u\" kind=\"input\"";
const CONTROLLER_U: &str = "<ssd:Connector name=\"u\" kind=\"output\"";

#[test]
fn a_type_mismatch_is_named() {
    // In a connection: plant.u declared an Integer, fed by controller.u, a Real.
    refused(
        |s| retyped(&s, PLANT_U, "<ssc:Integer/>"),
        &[],
        &[
            "connection controller.u -> plant.u",
            "type mismatch: Real output into Integer input",
        ],
    );
    // Between the SSD and the FMU: both ends Integer in the SSD, Real in the FMUs.
    refused(
        |s| {
            retyped(
                &retyped(&s, PLANT_U, "<ssc:Integer/>"),
                CONTROLLER_U,
                "<ssc:Integer/>",
            )
        },
        &[],
        &[
            "component plant, connector u",
            "type mismatch: Integer in the SSD, Real in the FMU",
        ],
    );
}

#[test]
fn connections_are_checked_against_the_fmus() {
    let dir = std::env::temp_dir().join(format!("cosim-fmus-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut archive = zip::ZipArchive::new(std::fs::File::open(dist_ssp()).unwrap()).unwrap();
    let mut fmus = Vec::new();
    for (component, entry) in [
        ("plant", "resources/RotaryInvertedPendulum.fmu"),
        ("controller", "resources/StateFeedbackController.fmu"),
    ] {
        let mut bytes = Vec::new();
        archive
            .by_name(entry)
            .unwrap()
            .read_to_end(&mut bytes)
            .unwrap();
        let path = dir.join(entry.trim_start_matches("resources/"));
        std::fs::write(&path, bytes).unwrap();
        fmus.push((component.to_owned(), path));
    }
    let connect = |a: &str, x: &str, b: &str, y: &str| cosim::Connection {
        start_element: a.into(),
        start_connector: x.into(),
        end_element: b.into(),
        end_connector: y.into(),
    };
    let error = |connections| match System::from_fmus("loop", &fmus, connections) {
        Ok(_) => panic!("accepted"),
        Err(e) => e.to_string(),
    };
    let message = error(vec![connect("plant", "theta1", "controller", "u")]);
    assert!(
        message.contains("controller.u is a output, not an input"),
        "{message}"
    );
    let message = error(vec![connect("plant", "theta9", "controller", "theta1")]);
    assert!(
        message.contains("plant") && message.contains("has no variable theta9"),
        "{message}"
    );
    let twice = vec![
        connect("controller", "u", "plant", "u"),
        connect("controller", "u", "plant", "u"),
    ];
    assert!(error(twice).contains("already connected"));
    let message = error(vec![connect("plant", "theta1", "pump", "x")]);
    assert!(message.contains("there is no component pump"), "{message}");
    let missing = vec![("plant".to_owned(), dir.join("Nothing.fmu"))];
    let message = match System::from_fmus("loop", &missing, vec![]) {
        Ok(_) => panic!("accepted"),
        Err(e) => e.to_string(),
    };
    assert!(
        message.contains("component plant") && message.contains("Nothing.fmu is missing"),
        "{message}"
    );
    std::fs::remove_dir_all(dir).ok();
}
