//! The controller model's unit tests, on its Rust API (the FMI tests are the
//! crate's tests/ and the Python suite).

use super::*;

fmu_core::model_table_tests!(Controller, include_str!("../../docs/reference.md"));

#[test]
fn default_design_is_the_papers_dlqr_q3() {
    let v = Values::start(VARIABLES);
    let input = design_input(&v).unwrap();
    assert_eq!(input.method, Method::Dlqr);
    assert_eq!(input.q, [100.0, 20.0, 10.0, 1.0]);
    assert_eq!(input.plant, Params::PAPER);
}

#[test]
fn state_round_trips_through_save_and_restore() {
    let v = Values::start(VARIABLES);
    let mut c = Controller::new(&v);
    c.k = [1.0, 2.0, 3.0, 4.0];
    c.effort = 0.5;
    let mut other = Controller::new(&v);
    other.restore(c.save(), &v).unwrap();
    assert_eq!(other, c);
    let mut bad = c.save();
    bad.sample_period = 0.0;
    assert!(other.restore(bad, &v).is_err());
    // before the run no sample has been taken
    let mut early = c.save();
    early.next_sample = 17;
    assert!(
        other
            .restore(early, &v)
            .unwrap_err()
            .contains("before the run")
    );
}

type Forge = Box<dyn FnOnce(&mut fmu_core::snapshot::Body<SavedController>)>;

/// Each forged state is refused with its reason in the message.
fn assert_refused(inst: &mut fmu_core::Instance<Controller>, cases: Vec<(&str, Forge)>) {
    let mut unexplained = Vec::new();
    for (reason, forge) in cases {
        let why = fmu_core::fmu_states::forgery_refusal(inst, forge);
        if !why.contains(reason) {
            unexplained.push(format!("expected \"{reason}\" in: {why}"));
        }
    }
    assert!(unexplained.is_empty(), "{unexplained:#?}");
}

/// Forged FMU states (checksum recomputed) that a run cannot
/// produce are refused, naming what is wrong, and change nothing.
#[test]
fn forged_fmu_states_are_refused() {
    use fmu_core::{MachineState, Value};
    let mut inst = fmu_core::fmu_states::instance_for_tests::<Controller>(true);
    let cases: Vec<(&str, Forge)> = vec![
        (
            "effort = -1 is negative",
            Box::new(|b| b.model.effort = -1.0),
        ),
        (
            "the next sample instant is in the past",
            Box::new(|b| b.model.next_sample = 0),
        ),
        (
            "the last sample taken is in the future",
            Box::new(|b| b.model.next_sample = 5),
        ),
        (
            "value of design in the buffer: 99 is not an item",
            Box::new(|b| b.values.set(Var::design.index(), Value::Int32(99))),
        ),
        ("u_max", Box::new(|b| b.values.set_real(Var::u_max, -1.0))),
        (
            "of r in the buffer",
            Box::new(|b| b.values.set_real(Var::r, f64::NAN)),
        ),
        (
            "K = nan is not a finite number",
            Box::new(|b| b.model.k[1] = f64::NAN),
        ),
        ("K = [", Box::new(|b| b.model.k[0] *= 2.0)),
        (
            "u_max = [-1] in the state",
            Box::new(|b| b.model.u_max = -1.0),
        ),
        (
            "startTime NaN",
            Box::new(|b| b.experiment.start_time = f64::NAN),
        ),
        (
            "a time that is not a finite number",
            Box::new(|b| b.clock = fmu_core::Clock::starting_at(f64::NAN)),
        ),
        (
            "state machine is in Instantiated",
            Box::new(|b| {
                b.machine = MachineState::Instantiated;
                b.clock = fmu_core::Clock::starting_at(0.0);
                b.last_successful_time = 0.0;
            }),
        ),
    ];
    assert_refused(&mut inst, cases);
    assert!(inst.fmu_states.is_empty());
}

/// An MPC instance at a sample with an active QP: forged records of its move are refused.
#[test]
fn forged_mpc_records_are_refused() {
    use fmu_core::fmu_states::instance_for_tests;
    use fmu_core::{Status, Value};
    use model_description::ValueType;
    let mut inst = instance_for_tests::<Controller>(false);
    let vr = |v: Var| [v.index() as u32];
    let int = |x| move |_| Value::Int32(x);
    let real = |x| move |_| Value::Float64(x);
    assert_eq!(
        inst.set("s", ValueType::Integer, &vr(Var::design), int(5)),
        Status::Ok
    );
    assert_eq!(
        inst.set("s", ValueType::Real, &vr(Var::u_max), real(6.0)),
        Status::Ok
    );
    assert_eq!(
        inst.set("s", ValueType::Real, &vr(Var::theta2), real(0.2)),
        Status::Ok
    );
    assert_eq!(inst.exit_initialization("exit"), Status::Ok);
    let mut u = [0.0];
    assert_eq!(
        inst.get("g", ValueType::Real, &vr(Var::u), &mut u, |v| match v {
            Value::Float64(x) => x,
            _ => f64::NAN,
        }),
        Status::Ok
    );
    assert_eq!(
        inst.state.model.last_move.as_ref().map(|m| m.status),
        Some(2)
    );
    let cases: Vec<(&str, Forge)> = vec![
        (
            "is not the one the controller computes",
            Box::new(|b| b.model.last_move.as_mut().unwrap().u *= 0.5),
        ),
        (
            "is not the one the controller computes",
            Box::new(|b| b.model.last_move.as_mut().unwrap().iterations += 1),
        ),
        (
            "is not a duration",
            Box::new(|b| b.model.last_move.as_mut().unwrap().solve_time = -1.0),
        ),
        (
            "not values a sample leaves",
            Box::new(|b| b.model.held_qp.0 = 7),
        ),
        (
            "not values a sample leaves",
            Box::new(|b| b.model.held_qp.2 = f64::NAN),
        ),
    ];
    assert_refused(&mut inst, cases);
}
