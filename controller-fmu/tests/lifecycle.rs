//! The controller's lifecycle through the FMI 2.0 C functions, in process:
//!
//! - 1000 instantiate / setup / initialize / simulate / terminate / free
//!   cycles, with FMU state get / serialize / deserialize / set / free in
//!   each, leak no memory (a counting global allocator checks that the live
//!   bytes and blocks of the test thread are back at their baseline after
//!   every cycle); the cycles go through all four design methods;
//! - 8 threads, each with its own plant and controller, reproduce a
//!   single-threaded closed loop bit for bit;
//! - a crafted serialized state whose sample counter would overflow is refused.
//!
//! The functions are called through `test_kit::Api::of`,
//! which calls `fmi2_export::c_api` exactly as the exported functions of the
//! FMU binary do (the exports themselves live in the cdylib crate).

use fmu_core::snapshot::{self, Body};
use rotary_inverted_pendulum::Plant;
use state_feedback_controller::design::Method;
use state_feedback_controller::{Controller, INFO, SavedController, Var};
use test_kit::{
    Api, CountingAllocator, Pair, Slave, assert_bit_identical, fmi2Status, lifecycles_leak_nothing,
    ok,
};

#[global_allocator]
static ALLOCATOR: CountingAllocator = CountingAllocator;

const H: f64 = 1e-3;
const X0: [f64; 4] = [0.0, 0.1, 0.0, 0.0];
const INPUTS: [u32; 4] = [
    Var::theta1 as u32,
    Var::theta2 as u32,
    Var::omega1 as u32,
    Var::omega2 as u32,
];
const OUTPUTS: [u32; 3] = [Var::u as u32, Var::effort as u32, Var::cost as u32];
/// The paper's discrete LQR gain (Q3), for design = manual.
const K: [f64; 4] = [-9.8671, -137.635, -6.84259, -18.7242];

const CYCLES: usize = 1000;
const STEPS: usize = 100;
/// The step at which each cycle takes its snapshot, to come back to it.
const SNAPSHOT: usize = 90;

/// A measured state that decays like a regulated pendulum.
fn measurement(k: usize) -> [f64; 4] {
    let t = k as f64 * H;
    let decay = (-3.0 * t).exp();
    [
        0.02 * (7.0 * t).sin() * decay,
        0.1 * decay,
        0.14 * (7.0 * t).cos() * decay,
        -0.3 * decay,
    ]
}

/// Steps `from..to` with the inputs of [`measurement`]; returns u, effort, cost at the end.
fn steps(controller: &mut Slave, from: usize, to: usize) -> [f64; 3] {
    let mut y = [0.0; 3];
    for k in from..to {
        ok(
            controller.try_set_real(&INPUTS, &measurement(k)),
            "fmi2SetReal",
        );
        ok(controller.try_get_real(&OUTPUTS, &mut y), "fmi2GetReal");
        ok(controller.try_do_step(k as f64 * H, H), "fmi2DoStep");
    }
    ok(controller.try_get_real(&OUTPUTS, &mut y), "fmi2GetReal");
    y
}

/// The design of cycle `i`: mostly the cheap ones (a debug build needs ~20 ms
/// for a Riccati design), every design at least 10 times.
fn design_of(i: usize) -> Method {
    match i % 100 {
        0 => Method::Dlqr,
        50 => Method::Lqr,
        i if i % 2 == 1 => Method::PolePlacement,
        _ => Method::Manual,
    }
}

/// One full lifecycle; returns the final outputs, reached once directly and
/// once again from a deserialized copy of the snapshot taken at step SNAPSHOT.
fn cycle(api: &Api, guid: &str, design: Method, buffer: &mut Vec<u8>) -> [[f64; 3]; 2] {
    let mut controller = Slave::instantiate(api, "controller", guid).expect("fmi2Instantiate");
    controller.set_integer(&[Var::design as u32], &[design as i32]);
    if design == Method::Manual {
        let manual = [
            Var::manual_K1,
            Var::manual_K2,
            Var::manual_K3,
            Var::manual_K4,
        ];
        ok(
            controller.try_set_real(&manual.map(|v| v as u32), &K),
            "fmi2SetReal(manual_K)",
        );
    }
    controller.setup_and_enter_initialization(0.0);
    ok(
        controller.exit_initialization(),
        "fmi2ExitInitializationMode",
    );
    steps(&mut controller, 0, SNAPSHOT);
    let runs = controller.run_twice_from_here(buffer, |s| steps(s, SNAPSHOT, STEPS));
    ok(controller.terminate(), "fmi2Terminate");
    runs
}

#[test]
fn a_thousand_lifecycles_leak_nothing() {
    let api = Api::of::<Controller>();
    let guid = INFO.guid();
    let mut buffer = Vec::new();
    let label = |i| format!("cycle {i} ({:?})", design_of(i));
    let leaks = lifecycles_leak_nothing(CYCLES, &api, &guid, label, |i| {
        let runs = cycle(&api, &guid, design_of(i), &mut buffer);
        assert!(runs[0].iter().all(|y| y.is_finite()), "{:?}", runs[0]);
        runs
    });
    let per_design: Vec<String> = [
        Method::PolePlacement,
        Method::Lqr,
        Method::Dlqr,
        Method::Manual,
    ]
    .iter()
    .map(|&m| {
        let n: Vec<u64> = (1..CYCLES)
            .zip(&leaks.allocations)
            .filter(|(i, _)| design_of(*i) == m)
            .map(|(_, n)| *n)
            .collect();
        format!(
            "{m:?} {}x {}..={}",
            n.len(),
            n.iter().min().unwrap(),
            n.iter().max().unwrap()
        )
    })
    .collect();
    let steps = STEPS + STEPS - SNAPSHOT;
    let allocations = per_design.join(", ");
    println!(
        "{}",
        leaks.summary("controller", CYCLES, steps, &buffer, &allocations)
    );
}

#[test]
fn eight_threads_reproduce_one_thread_bit_for_bit() {
    let pair = Pair::of::<Plant, Controller>();
    let n = 2000;
    let single = pair.run(X0, H, n);
    let runs = pair.run_in_threads(8, X0, H, n);
    for (i, run) in runs.iter().enumerate() {
        assert_bit_identical(&single, run, &format!("thread {i}"));
    }
    let x = single.trajectory.x[n];
    assert!(
        x.iter().all(|v| v.abs() < 1e-2),
        "balanced after 2 s: {x:?}"
    );
    println!(
        "plant + controller, 2 s: 8 threads bit-identical to one thread (u(2 s) = {:e})",
        single.trajectory.u[n]
    );
}

// ---------------------------------------------------------------------------
// Panic safety

/// A deserialized controller state whose next-sample counter is 2^64 (the
/// words are f64; `as u64` would saturate) would make the next fmi2DoStep
/// overflow `next_sample += 1`: fmi2DeSerializeFMUstate must refuse it, and
/// any counter beyond the integers f64 holds exactly. (That a panic in model code is
/// caught at the boundary is tested in fmi2-export/tests/panic.rs with a model
/// that panics on purpose.)
#[test]
fn a_sample_counter_beyond_exact_integers_is_refused() {
    let api = Api::of::<Controller>();
    let guid = INFO.guid();
    let mut controller = Slave::initialized(&api, "controller", &guid);
    steps(&mut controller, 0, 10);

    // Craft: next_sample = u64::MAX, at the time since the start that is its
    // sample instant u64::MAX Ts (sample instants count from the start).
    let snapshot = controller.get_state();
    let mut bytes = Vec::new();
    controller.serialize(&snapshot, &mut bytes);
    controller.free_state(snapshot);
    let mut state: Body<SavedController> =
        snapshot::read_body(&bytes, &guid).expect("the format of fmu_core::snapshot");
    let ts = state.model.sample_period;
    assert_eq!(ts, 1e-3, "the sample_period field");
    state.model.sample_at_communication_points = false;
    // The same buffer with a valid counter (the largest exact one, at its sample instant) is
    // accepted, so the refusal below is about the counter.
    state.model.time = (1u64 << 52) as f64 * ts;
    state.model.next_sample = 1 << 52;
    let write = |state: &Body<SavedController>| snapshot::write_body(state, &guid).unwrap();
    let accepted = controller
        .try_deserialize(&write(&state))
        .expect("a valid crafted state is accepted");
    controller.free_state(accepted);
    for bad in [u64::MAX, 1 << 60, (1 << 53) + 1] {
        state.model.next_sample = bad;
        assert!(
            controller.try_deserialize(&write(&state)).is_err(),
            "next_sample = {bad} must be refused"
        );
    }
    ok(controller.terminate(), "fmi2Terminate");
}

/// The design model's physical parameters carry the plant's bounds (one shared
/// declaration, `pendulum-variables`): a negative value is refused by the
/// setter and changes nothing; zero where the physics needs a positive value is
/// refused at the end of initialization, naming the parameter.
#[test]
fn design_model_parameters_are_bounded_as_the_plants() {
    let api = Api::of::<Controller>();
    let guid = INFO.guid();
    for (var, name) in [
        (Var::Rm, "Rm"),
        (Var::m2, "m2"),
        (Var::g, "g"),
        (Var::b2, "b2"),
    ] {
        let mut controller = Slave::instantiate(&api, "controller", &guid).expect("instantiate");
        controller.setup_and_enter_initialization(0.0);
        let vr = [var as u32];
        let mut before = [0.0];
        ok(controller.try_get_real(&vr, &mut before), "fmi2GetReal");
        assert_eq!(
            controller.try_set_real(&vr, &[-1.0]),
            fmi2Status::fmi2Error,
            "{name} = -1 must be refused"
        );
        let mut after = [0.0];
        ok(controller.try_get_real(&vr, &mut after), "fmi2GetReal");
        assert_eq!(after, before, "{name}: the refused set changed nothing");
    }
    let mut controller = Slave::instantiate(&api, "controller", &guid).expect("instantiate");
    ok(
        controller.try_set_real(&[Var::Rm as u32], &[0.0]),
        "Rm = 0 passes min = 0",
    );
    controller.setup_and_enter_initialization(0.0);
    assert_eq!(controller.exit_initialization(), fmi2Status::fmi2Error);
}
