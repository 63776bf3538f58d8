//! The packed FMUs of `dist/` (`./scripts/build`) imported with rust-fmi (the
//! `fmi` crate): the closed loop plant + controller of the default scenario
//! (design dlqr Q3, Ts = 1 ms, x0 = [0, 0.1, 0, 0], communication step 1 ms,
//! 10 s) must give, bit for bit,
//!
//! - the same trajectory and final FMU states as the same two models called in
//!   this process (the workspace's sources, compiled into this test), and
//! - the same trajectory as fmpy (`FMU2Slave`, driven by an inline script run
//!   with `<workspace>/.venv/bin/python`; skipped with a message if the venv
//!   does not exist).
//!
//! All three runs use the same loop: at `t_k = k h`, read the plant's theta1
//! theta2 omega1 omega2, set them on the controller, read its u, set the
//! plant's u, then step the plant and the controller from t_k.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation, Common, InstanceCS};
use fmi::traits::{FmiImport, FmiInstance};
use rotary_inverted_pendulum::{INFO as PLANT_INFO, Plant};
use state_feedback_controller::{Controller, INFO as CONTROLLER_INFO};
use test_kit::{
    CoSim, LoopRefs, Pair, Run, Trajectory, assert_bit_identical, closed_loop, workspace_root,
};

const H: f64 = 1e-3;
const STEPS: usize = 10_000;
const X0: [f64; 4] = [0.0, 0.1, 0.0, 0.0];
const STATE: [&str; 4] = ["theta1", "theta2", "omega1", "omega2"];
const PLANT_FMU: &str = "RotaryInvertedPendulum.fmu";
const CONTROLLER_FMU: &str = "StateFeedbackController.fmu";
/// The paper's discrete LQR gain for Q3 (docs/model.md section 5).
const K_DLQR_Q3: [f64; 4] = [-9.8671, -137.635, -6.84259, -18.7242];

/// A packed FMU of dist/; fails (never skips) when it is missing.
fn dist_fmu(name: &str) -> PathBuf {
    let path = workspace_root().join("dist").join(name);
    assert!(
        path.is_file(),
        "{} is missing: run ./scripts/build first",
        path.display()
    );
    path
}

fn import(name: &str) -> Fmi2Import {
    let path = dist_fmu(name);
    fmi::import::from_path::<Fmi2Import>(&path)
        .unwrap_or_else(|e| panic!("rust-fmi cannot import {}: {e}", path.display()))
}

fn in_process() -> Pair {
    Pair::of::<Plant, Controller>()
}

/// A value reference by name, from the modelDescription.xml that rust-fmi parsed.
fn vr(fmu: &Fmi2Import, name: &str) -> u32 {
    fmu.model_description()
        .model_variable_by_name(name)
        .unwrap_or_else(|e| panic!("no variable {name}: {e}"))
        .value_reference
}

/// A rust-fmi Co-Simulation instance as the loop sees it.
struct Packed(InstanceCS);

impl CoSim for Packed {
    fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) {
        Common::get_real(&mut self.0, vrs, out).expect("fmi2GetReal");
    }
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) {
        Common::set_real(&mut self.0, vrs, values).expect("fmi2SetReal");
    }
    fn do_step(&mut self, t: f64, h: f64) {
        CoSimulation::do_step(&self.0, t, h, true)
            .unwrap_or_else(|e| panic!("fmi2DoStep(t = {t}, h = {h}): {e}"));
    }
}

impl Packed {
    fn new(fmu: &Fmi2Import, name: &str) -> Packed {
        Packed(
            fmu.instantiate_cs(name, false, false)
                .unwrap_or_else(|e| panic!("fmi2Instantiate({name}): {e}")),
        )
    }

    fn initialize(&mut self) {
        FmiInstance::enter_initialization_mode(&mut self.0, None, 0.0, None)
            .expect("fmi2SetupExperiment + fmi2EnterInitializationMode");
        FmiInstance::exit_initialization_mode(&mut self.0).expect("fmi2ExitInitializationMode");
    }

    fn serialized_state(&mut self) -> Vec<u8> {
        let state = self.0.get_fmu_state().expect("fmi2GetFMUstate");
        self.0
            .serialize_fmu_state(&state)
            .expect("fmi2SerializeFMUstate")
    }
}

/// The loop through rust-fmi on the packed FMUs (computed once per process).
fn packed_run() -> &'static (Run, [f64; 4]) {
    static RUN: OnceLock<(Run, [f64; 4])> = OnceLock::new();
    RUN.get_or_init(|| {
        let (plant_fmu, controller_fmu) = (import(PLANT_FMU), import(CONTROLLER_FMU));
        let refs = LoopRefs {
            plant_x: STATE.map(|s| vr(&plant_fmu, s)),
            plant_u: vr(&plant_fmu, "u"),
            controller_x: STATE.map(|s| vr(&controller_fmu, s)),
            controller_u: vr(&controller_fmu, "u"),
        };
        assert_eq!(
            refs,
            in_process().refs,
            "value references of dist/*.fmu differ from the sources': run ./scripts/build first"
        );
        let mut plant = Packed::new(&plant_fmu, "plant");
        let mut controller = Packed::new(&controller_fmu, "controller");
        let x0_vrs = STATE.map(|s| vr(&plant_fmu, &format!("{s}_0")));
        Common::set_real(&mut plant.0, &x0_vrs, &X0).expect("fmi2SetReal(x0)");
        plant.initialize();
        controller.initialize();
        let k_vrs = ["K1", "K2", "K3", "K4"].map(|k| vr(&controller_fmu, k));
        let mut k = [0.0; 4];
        Common::get_real(&mut controller.0, &k_vrs, &mut k).expect("fmi2GetReal(K)");
        let trajectory = closed_loop(&mut plant, &mut controller, &refs, H, STEPS);
        let run = Run {
            trajectory,
            plant_state: plant.serialized_state(),
            controller_state: controller.serialized_state(),
        };
        FmiInstance::terminate(&mut plant.0).expect("fmi2Terminate(plant)");
        FmiInstance::terminate(&mut controller.0).expect("fmi2Terminate(controller)");
        (run, k)
    })
}

#[test]
fn rust_fmi_reads_the_model_descriptions() {
    for (name, info) in [(PLANT_FMU, &PLANT_INFO), (CONTROLLER_FMU, &CONTROLLER_INFO)] {
        let fmu = import(name);
        let md = fmu.model_description();
        assert_eq!(md.fmi_version, "2.0");
        assert_eq!(md.model_name, info.model_name);
        assert_eq!(
            md.guid,
            info.guid(),
            "dist/{name} was built from another variable table: run ./scripts/build first"
        );
        let cs = md.co_simulation.as_ref().expect("a CoSimulation element");
        assert_eq!(cs.model_identifier, info.model_identifier);
        assert_eq!(md.num_variables(), info.variables.len());
        for (vr, v) in info.variables.iter().enumerate() {
            let found = md.model_variable_by_name(v.name).expect("every variable");
            assert_eq!(found.value_reference as usize, vr, "{}", v.name);
        }
        assert_eq!(
            md.model_exchange.is_some(),
            info.capabilities.model_exchange
        );
    }
}

#[test]
fn the_packed_fmus_reproduce_the_sources_bit_for_bit() {
    let (packed, k) = packed_run();
    for (k, paper) in k.iter().zip(K_DLQR_Q3) {
        assert!(
            ((k - paper) / paper).abs() < 1e-4,
            "K = {k:?}: the default design is dlqr Q3"
        );
    }
    let reference = in_process().run(X0, H, STEPS);
    let hint = "(if the sources changed since dist/ was built, run ./scripts/build first)";
    assert_bit_identical(
        packed,
        &reference,
        &format!("rust-fmi on dist/ against the models in process {hint}"),
    );
    let x = packed.trajectory.x[STEPS];
    assert!(x.iter().all(|v| v.abs() < 1e-6), "balanced at 10 s: {x:?}");
    println!(
        "rust-fmi on dist/ = models in process, bit for bit: {} samples of x and u, final \
         serialized states ({} + {} bytes); K = {k:?}",
        STEPS + 1,
        packed.plant_state.len(),
        packed.controller_state.len()
    );
}

/// fmpy's side of the comparison, with the same loop as [`closed_loop`].
const FMPY_LOOP: &str = r#"
import shutil, sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

plant_path, controller_path, out_path = sys.argv[1:4]
h, n = float(sys.argv[4]), int(sys.argv[5])
x0 = [float(v) for v in sys.argv[6].split(",")]
STATE = ["theta1", "theta2", "omega1", "omega2"]

def open_fmu(path, name):
    md = read_model_description(path)
    unzipdir = extract(path)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    fmu.instantiate()
    return fmu, {v.name: v.valueReference for v in md.modelVariables}, unzipdir

plant, pvr, plant_dir = open_fmu(plant_path, "plant")
controller, cvr, controller_dir = open_fmu(controller_path, "controller")
plant.setReal([pvr[s + "_0"] for s in STATE], x0)
for fmu in (plant, controller):
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
px, cx = [pvr[s] for s in STATE], [cvr[s] for s in STATE]
pu, cu = [pvr["u"]], [cvr["u"]]
with open(out_path, "w") as out:
    out.write("t,theta1,theta2,omega1,omega2,u\n")
    for k in range(n + 1):
        t = k * h
        x = plant.getReal(px)
        controller.setReal(cx, x)
        u = controller.getReal(cu)
        plant.setReal(pu, u)
        # repr of a float is the shortest string that reads back to the same bits
        out.write(",".join(repr(float(v)) for v in [t, *x, *u]) + "\n")
        if k < n:
            plant.doStep(t, h)
            controller.doStep(t, h)
for fmu in (plant, controller):
    fmu.terminate()
    fmu.freeInstance()
shutil.rmtree(plant_dir, ignore_errors=True)
shutil.rmtree(controller_dir, ignore_errors=True)
"#;

fn venv_python() -> PathBuf {
    let venv = workspace_root().join(".venv");
    if cfg!(windows) {
        venv.join("Scripts").join("python.exe")
    } else {
        venv.join("bin").join("python")
    }
}

fn read_csv(path: &Path) -> Trajectory {
    let text = std::fs::read_to_string(path).expect("the CSV written by fmpy");
    let mut run = Trajectory::default();
    for (i, line) in text.lines().enumerate().skip(1) {
        let v: Vec<f64> = line
            .split(',')
            .map(|s| {
                s.parse()
                    .unwrap_or_else(|e| panic!("line {}: {s}: {e}", i + 1))
            })
            .collect();
        assert_eq!(v.len(), 6, "line {}", i + 1);
        run.t.push(v[0]);
        run.x.push([v[1], v[2], v[3], v[4]]);
        run.u.push(v[5]);
    }
    run
}

#[test]
fn fmpy_gives_the_same_trajectory_bit_for_bit() {
    let (plant, controller) = (dist_fmu(PLANT_FMU), dist_fmu(CONTROLLER_FMU));
    let python = venv_python();
    if !python.is_file() {
        println!(
            "skipped: {} is missing (the Python environment: `source scripts/python-env.sh`)",
            python.display()
        );
        return;
    }
    let csv = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("fmpy_closed_loop_{}.csv", std::process::id()));
    let x0 = X0.map(|v| format!("{v:?}")).join(",");
    let output = Command::new(&python)
        .arg("-c")
        .arg(FMPY_LOOP)
        .args([&plant, &controller, &csv])
        .args([format!("{H:?}"), STEPS.to_string(), x0])
        .output()
        .expect("run the venv's python");
    assert!(
        output.status.success(),
        "the fmpy loop failed ({}):\n{}",
        output.status,
        String::from_utf8_lossy(&output.stderr)
    );
    let fmpy = read_csv(&csv);
    let (packed, _) = packed_run();
    assert_eq!(fmpy.t.len(), STEPS + 1);
    if let Some(i) = fmpy.first_bit_difference(&packed.trajectory) {
        panic!(
            "fmpy ({}) and rust-fmi differ first at sample {i} (max |difference| {:e})",
            csv.display(),
            fmpy.max_abs_difference(&packed.trajectory)
        );
    }
    std::fs::remove_file(&csv).ok();
    println!(
        "fmpy = rust-fmi, bit for bit: {} samples of t, x and u",
        STEPS + 1
    );
}
