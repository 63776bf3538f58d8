//! The plant's lifecycle through the FMI 2.0 C functions, in process:
//!
//! - 1000 instantiate / setup / initialize / simulate / terminate / free
//!   cycles, with FMU state get / serialize / deserialize / set / free in
//!   each, leak no memory (a counting global allocator checks that the live
//!   bytes and blocks of the test thread are back at their baseline after
//!   every cycle);
//! - a deserialized state keeps the run's parameters.
//!
//! (That 8 threads, each with its own plant and controller, reproduce a
//! single-threaded closed loop bit for bit is the controller's lifecycle test.)
//!
//! The functions are called through `test_kit::Api::of`,
//! which calls `fmi2_export::c_api` exactly as the exported functions of the
//! FMU binary do (the exports themselves live in the cdylib crate).

use rotary_inverted_pendulum::{INFO, Plant, Var};
use test_kit::{Api, CountingAllocator, Slave, counts, fmi2Status, lifecycles_leak_nothing, ok};

#[global_allocator]
static ALLOCATOR: CountingAllocator = CountingAllocator;

const H: f64 = 1e-3;
const STATE: [u32; 4] = [
    Var::theta1 as u32,
    Var::theta2 as u32,
    Var::omega1 as u32,
    Var::omega2 as u32,
];
/// A stabilizing gain (the paper's discrete LQR, Q3), so each cycle stays near upright.
const K: [f64; 4] = [-9.8671, -137.635, -6.84259, -18.7242];

const CYCLES: usize = 1000;
const STEPS: usize = 100;
/// The step at which each cycle takes its snapshot, to come back to it.
const SNAPSHOT: usize = 90;

/// Steps `from..to` under u = -K x; returns the final state.
fn steps(plant: &mut Slave, from: usize, to: usize) -> [f64; 4] {
    let mut x = [0.0; 4];
    for k in from..to {
        ok(plant.try_get_real(&STATE, &mut x), "fmi2GetReal");
        let u = -K.iter().zip(x).map(|(k, x)| k * x).sum::<f64>();
        ok(plant.try_set_real(&[Var::u as u32], &[u]), "fmi2SetReal(u)");
        let status = plant.try_do_step(k as f64 * H, H);
        ok(status, "fmi2DoStep");
    }
    ok(plant.try_get_real(&STATE, &mut x), "fmi2GetReal");
    x
}

/// One full lifecycle; returns the final state, reached once directly and once
/// again from a deserialized copy of the snapshot taken at step SNAPSHOT.
fn cycle(api: &Api, guid: &str, buffer: &mut Vec<u8>) -> [[f64; 4]; 2] {
    let mut plant = Slave::initialized(api, "plant", guid);
    steps(&mut plant, 0, SNAPSHOT);
    let runs = plant.run_twice_from_here(buffer, |s| steps(s, SNAPSHOT, STEPS));
    ok(plant.terminate(), "fmi2Terminate");
    runs
}

#[test]
fn a_thousand_lifecycles_leak_nothing() {
    let api = Api::of::<Plant>();
    let guid = INFO.guid();
    let mut buffer = Vec::new();
    let mut warm_up = [0.0; 4];
    let leaks = lifecycles_leak_nothing(
        CYCLES,
        &api,
        &guid,
        |i| format!("cycle {i}"),
        |i| {
            let runs = cycle(&api, &guid, &mut buffer);
            if i == 0 {
                warm_up = runs[0];
            }
            runs
        },
    );
    assert!(
        warm_up[1].abs() < 0.1,
        "u = -K x keeps the pendulum up: {warm_up:?}"
    );
    let (min, max) = (
        leaks.allocations.iter().min().unwrap(),
        leaks.allocations.iter().max().unwrap(),
    );
    let steps = STEPS + STEPS - SNAPSHOT;
    let allocations = format!("{min}..={max}");
    println!(
        "{}",
        leaks.summary("plant", CYCLES, steps, &buffer, &allocations)
    );
}

/// Regression test: a state restored by fmi2DeSerializeFMUstate continues
/// exactly as the same state restored by fmi2SetFMUstate, also with
/// non-default parameters. (Up to commit c8d7618, `Plant::restore_state` kept
/// the parameters, solver tolerance and `linear` switch of
/// `Plant::new(start values)`, so a deserialized state ran on with the default
/// ones while fmi2GetReal still reported the run's values.)
#[test]
fn a_deserialized_state_keeps_the_parameters() {
    let api = Api::of::<Plant>();
    let mut plant = Slave::instantiate(&api, "plant", &INFO.guid()).unwrap();
    ok(
        plant.try_set_real(&[Var::m2 as u32, Var::tolerance as u32], &[0.03, 1e-6]),
        "fmi2SetReal(m2, tolerance)",
    );
    plant.setup_and_enter_initialization(0.0);
    ok(plant.exit_initialization(), "fmi2ExitInitializationMode");
    let mut x = [0.0; 4];
    for k in 0..100 {
        ok(plant.try_do_step(k as f64 * H, H), "fmi2DoStep");
    }
    let snapshot = plant.get_state();
    let mut bytes = Vec::new();
    plant.serialize(&snapshot, &mut bytes);
    let restored = plant.try_deserialize(&bytes).unwrap();
    let mut end = [[0.0; 4]; 2];
    for (i, state) in [&snapshot, &restored].into_iter().enumerate() {
        ok(plant.set_state(state), "fmi2SetFMUstate");
        for k in 100..200 {
            ok(plant.try_do_step(k as f64 * H, H), "fmi2DoStep");
        }
        ok(plant.try_get_real(&STATE, &mut x), "fmi2GetReal");
        end[i] = x;
    }
    plant.free_state(snapshot);
    plant.free_state(restored);
    assert_eq!(
        end[0].map(f64::to_bits),
        end[1].map(f64::to_bits),
        "resumed from fmi2GetFMUstate ({:?}) vs from fmi2DeSerializeFMUstate ({:?})",
        end[0],
        end[1]
    );
}

/// fmi2DoStep (with the fmi2SetReal / fmi2GetReal around it) allocates
/// nothing, at 1 ms and at 10 ms communication steps.
#[test]
fn do_step_does_not_allocate() {
    let api = Api::of::<Plant>();
    let guid = INFO.guid();
    for h in [1e-3, 1e-2] {
        let mut plant = Slave::initialized(&api, "plant", &guid);
        let mut x = [0.0; 4];
        let before = counts();
        for k in 0..200 {
            ok(plant.try_get_real(&STATE, &mut x), "fmi2GetReal");
            let u = -K.iter().zip(x).map(|(k, x)| k * x).sum::<f64>();
            ok(plant.try_set_real(&[Var::u as u32], &[u]), "fmi2SetReal(u)");
            ok(plant.try_do_step(k as f64 * h, h), "fmi2DoStep");
        }
        let after = counts();
        assert_eq!(
            after.allocations, before.allocations,
            "allocations in 200 steps of h = {h}"
        );
        ok(plant.terminate(), "fmi2Terminate");
    }
}

/// FMU states the host never frees are freed by fmi2FreeInstance (each
/// forgotten state used to leak), and an FMU state is only
/// accepted by the instance that holds it.
#[test]
fn fmu_states_left_unfreed_are_freed_with_the_instance() {
    let api = Api::of::<Plant>();
    let guid = INFO.guid();
    let run = |forget: usize| {
        let mut plant = Slave::initialized(&api, "plant", &guid);
        let mut buffer = Vec::new();
        for _ in 0..forget {
            let state = plant.get_state();
            plant.serialize(&state, &mut buffer);
            let restored = plant.try_deserialize(&buffer).expect("deserialize");
            // Neither is given back with fmi2FreeFMUstate.
            let _forgotten = (state, restored);
        }
        let held = counts();
        drop(plant); // fmi2FreeInstance
        held
    };
    run(1); // warm-up (lazily made statics)
    let baseline = counts();
    let held = run(5);
    assert!(
        held.live_bytes > baseline.live_bytes + 5 * 2 * 256,
        "the states were held: {held:?} vs {baseline:?}"
    );
    let after = counts();
    assert_eq!(
        (after.live_bytes, after.live_blocks),
        (baseline.live_bytes, baseline.live_blocks),
        "fmi2FreeInstance left forgotten FMU states behind"
    );

    let mut a = Slave::instantiate(&api, "a", &guid).expect("fmi2Instantiate");
    let mut b = Slave::instantiate(&api, "b", &guid).expect("fmi2Instantiate");
    let of_a = a.get_state();
    assert_eq!(
        b.set_state(&of_a),
        fmi2Status::fmi2Error,
        "a state of another instance"
    );
    assert_eq!(a.set_state(&of_a), fmi2Status::fmi2OK);
    a.free_state(of_a);
}
