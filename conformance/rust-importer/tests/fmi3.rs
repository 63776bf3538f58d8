//! The FMI 3.0 FMUs of `dist/fmi3/` (`./scripts/build`) imported with rust-fmi's
//! FMI 3.0 importer: it parses their model descriptions, instantiates them for
//! Co-Simulation and Model Exchange, and the closed loop of the default
//! scenario run through it equals, bit for bit, the same loop of the models
//! called in this process through the FMI 2.0 functions.

use std::path::PathBuf;

use fmi::fmi3::import::Fmi3Import;
use fmi::fmi3::instance::InstanceCS;
use fmi::fmi3::{CoSimulation, Common, Fmi3Model, GetSet, ModelExchange};
use fmi::traits::{FmiImport, FmiInstance};
use rotary_inverted_pendulum::{INFO as PLANT_INFO, Plant};
use state_feedback_controller::{Controller, INFO as CONTROLLER_INFO};
use test_kit::{CoSim, LoopRefs, Pair, closed_loop, workspace_root};

const H: f64 = 1e-3;
const STEPS: usize = 10_000;
const X0: [f64; 4] = [0.0, 0.1, 0.0, 0.0];
const STATE: [&str; 4] = ["theta1", "theta2", "omega1", "omega2"];

/// A packed FMI 3.0 FMU of dist/fmi3; fails (never skips) when it is missing.
///
/// rust-fmi 0.8's FMI 3.0 schema reader misnames two attributes of
/// `<BaseUnit>`: it takes `a` and `k` where fmi3Unit.xsd has `A` and `K`, and
/// refuses the standard's spelling ("unknown field A"). The FMU is handed to it
/// with those two attribute names lowered in modelDescription.xml (only there:
/// the binary and every other entry are the packed ones), so the test shows
/// what the importer does with our binary, not its parser's slip.
fn import(name: &str) -> Fmi3Import {
    use std::io::{Read, Write};
    let path: PathBuf = workspace_root().join("dist").join("fmi3").join(name);
    assert!(
        path.is_file(),
        "{} is missing: run ./scripts/build first",
        path.display()
    );
    let mut archive = zip::ZipArchive::new(std::fs::File::open(&path).unwrap()).unwrap();
    let mut copy = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    for i in 0..archive.len() {
        let mut entry = archive.by_index(i).unwrap();
        let mut bytes = Vec::new();
        entry.read_to_end(&mut bytes).unwrap();
        if entry.name() == "modelDescription.xml" {
            let xml = String::from_utf8(bytes).unwrap();
            let lowered: Vec<String> = xml
                .lines()
                .map(|line| {
                    if line.trim_start().starts_with("<BaseUnit") {
                        line.replace(" A=\"", " a=\"").replace(" K=\"", " k=\"")
                    } else {
                        line.to_owned()
                    }
                })
                .collect();
            bytes = lowered.join("\n").into_bytes();
        }
        copy.start_file(entry.name(), zip::write::SimpleFileOptions::default())
            .unwrap();
        copy.write_all(&bytes).unwrap();
    }
    let bytes = copy.finish().unwrap().into_inner();
    fmi::import::new::<_, Fmi3Import>(std::io::Cursor::new(bytes))
        .unwrap_or_else(|e| panic!("rust-fmi cannot import {}: {e}", path.display()))
}

fn vr(fmu: &Fmi3Import, name: &str) -> u32 {
    fmu.model_description()
        .model_variables
        .find_by_name(name)
        .unwrap_or_else(|| panic!("no variable {name}"))
        .value_reference()
}

/// A rust-fmi FMI 3.0 Co-Simulation instance as the loop sees it.
struct Packed(InstanceCS);

impl CoSim for Packed {
    fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) {
        GetSet::get_float64(&mut self.0, vrs, out).expect("fmi3GetFloat64");
    }
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) {
        GetSet::set_float64(&mut self.0, vrs, values).expect("fmi3SetFloat64");
    }
    fn do_step(&mut self, t: f64, h: f64) {
        let (mut event, mut terminate, mut early, mut last) = (false, false, false, 0.0);
        CoSimulation::do_step(
            &mut self.0,
            t,
            h,
            true,
            &mut event,
            &mut terminate,
            &mut early,
            &mut last,
        )
        .unwrap_or_else(|e| panic!("fmi3DoStep(t = {t}, h = {h}): {e:?}"));
        assert_eq!(
            (event, terminate, early, last),
            (false, false, false, t + h)
        );
    }
}

fn co_simulation(fmu: &Fmi3Import, name: &str) -> Packed {
    Packed(
        fmu.instantiate_cs(name, false, false, false, false, &[])
            .unwrap_or_else(|e| panic!("fmi3InstantiateCoSimulation({name}): {e}")),
    )
}

#[test]
fn rust_fmi_reads_the_fmi3_model_descriptions() {
    for (name, info) in [
        ("RotaryInvertedPendulum.fmu", &PLANT_INFO),
        ("StateFeedbackController.fmu", &CONTROLLER_INFO),
    ] {
        let fmu = import(name);
        let md = fmu.model_description();
        assert_eq!(md.fmi_version, "3.0");
        assert_eq!(md.instantiation_token, info.guid());
        for (index, v) in info.variables.iter().enumerate() {
            // rust-fmi 0.8 reads no Enumeration variables (its ModelVariables
            // lacks the element); the controller's design is one
            if matches!(v.kind, model_description::Kind::Enumeration { .. }) {
                continue;
            }
            assert_eq!(vr(&fmu, v.name) as usize, index, "{}", v.name);
        }
        assert_eq!(vr(&fmu, "time") as usize, info.time_value_reference());
        assert_eq!(
            md.model_exchange.is_some(),
            info.capabilities.model_exchange
        );
    }
}

#[test]
fn the_fmi3_closed_loop_through_rust_fmi_equals_the_fmi2_one_in_process() {
    let (plant_fmu, controller_fmu) = (
        import("RotaryInvertedPendulum.fmu"),
        import("StateFeedbackController.fmu"),
    );
    let refs = LoopRefs {
        plant_x: STATE.map(|s| vr(&plant_fmu, s)),
        plant_u: vr(&plant_fmu, "u"),
        controller_x: STATE.map(|s| vr(&controller_fmu, s)),
        controller_u: vr(&controller_fmu, "u"),
    };
    let mut plant = co_simulation(&plant_fmu, "plant");
    let mut controller = co_simulation(&controller_fmu, "controller");
    let x0_vrs = STATE.map(|s| vr(&plant_fmu, &format!("{s}_0")));
    GetSet::set_float64(&mut plant.0, &x0_vrs, &X0).expect("fmi3SetFloat64(x0)");
    for slave in [&mut plant, &mut controller] {
        FmiInstance::enter_initialization_mode(&mut slave.0, None, 0.0, None)
            .expect("fmi3EnterInitializationMode");
        FmiInstance::exit_initialization_mode(&mut slave.0).expect("fmi3ExitInitializationMode");
    }
    let fmi3 = closed_loop(&mut plant, &mut controller, &refs, H, STEPS);

    let fmi2 = Pair::of::<Plant, Controller>().run(X0, H, STEPS);
    assert_eq!(
        fmi3.first_bit_difference(&fmi2.trajectory),
        None,
        "FMI 3.0 and FMI 2.0 loops differ (max |difference| {:e}); run ./scripts/build if the \
         sources changed",
        fmi3.max_abs_difference(&fmi2.trajectory)
    );
    assert!(
        fmi3.x.last().unwrap().iter().all(|x| x.abs() < 1e-4),
        "balanced"
    );
    // the independent variable is the instance's time
    let mut t = [0.0];
    GetSet::get_float64(&mut plant.0, &[vr(&plant_fmu, "time")], &mut t).expect("time");
    assert_eq!(t[0], STEPS as f64 * H);
}

#[test]
fn rust_fmi_runs_the_fmi3_plant_for_model_exchange() {
    let fmu = import("RotaryInvertedPendulum.fmu");
    let mut me = fmu
        .instantiate_me("plant", false, false)
        .expect("fmi3InstantiateModelExchange");
    FmiInstance::enter_initialization_mode(&mut me, None, 0.0, None).expect("init");
    FmiInstance::exit_initialization_mode(&mut me).expect("exit init");
    assert_eq!(me.get_number_of_continuous_states().unwrap(), 4);
    ModelExchange::enter_continuous_time_mode(&mut me).expect("continuous-time mode");
    let mut x = [0.0; 4];
    me.get_continuous_states(&mut x).expect("states");
    assert_eq!(x, X0);
    let mut dx = [0.0; 4];
    me.get_continuous_state_derivatives(&mut dx)
        .expect("derivatives");
    // released at rest from theta2 = 0.1: the pendulum starts to fall (alpha2 > 0)
    assert_eq!((dx[0], dx[1], dx[2]), (0.0, 0.0, dx[2]));
    assert!(dx[3] > 1.0, "alpha2 = {}", dx[3]);
    // the FMU refuses what it does not support, with an error, not a crash
    assert!(Common::enter_configuration_mode(&mut me).is_err());
}
