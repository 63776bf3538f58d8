//! design = mpc: the controller's parameters as a [`predictive_control::Problem`], and the
//! move of a sample with what the solve took.
//!
//! The prediction model is the zero-order-hold model of the linearization at the prediction
//! period `mpc_block * sample_period`, the stage weights are `q1..q4` and `r`, the terminal
//! weight is the discrete Riccati solution of the same weights (so that with no active
//! constraint the move is the DLQR move, `K1..K4`), the input bound is `u_max` and the soft
//! bound on the arm is `|theta1 - theta1_ref| <= theta1_max`.

use crate::Var;
use crate::design::{DesignInput, Method, g};
use fmu_core::Values;
use nalgebra::DMatrix;
use predictive_control::{Mpc, Problem, Status};
use serde::{Deserialize, Serialize};
use state_feedback as sf;

/// Largest horizon: the condensed QP is dense, its set-up grows as N^3.
pub const MAX_HORIZON: i32 = 1000;

/// Values of the output `qp_status` (an Integer, as `mode`: an Enumeration output is more
/// than some co-simulation engines read, libcosim's SSP parser among them).
pub const NONE: i32 = 0;
/// The DLQR sequence keeps every bound over the horizon: it is the optimum, no QP solved.
pub const UNCONSTRAINED: i32 = 1;
pub const SOLVED: i32 = 2;
/// The QP was not solved: the DLQR move limited to +-u_max was applied (warning logged).
pub const FALLBACK: i32 = 3;

/// The move of a sample and its solve, kept so that a state is computed once and an FMU
/// state restores exactly the values the run had.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SampleMove {
    /// The state the move is for (`x_hat - x_ref`), bit for bit.
    pub state: [f64; 4],
    pub u: f64,
    /// `qp_status`: [`UNCONSTRAINED`], [`SOLVED`] or [`FALLBACK`].
    pub status: i32,
    pub iterations: u32,
    /// Wall-clock seconds the move took (the rollout check and the QP).
    pub solve_time: f64,
    /// Why the QP failed, for status fallback.
    pub failure: Option<String>,
}

impl SampleMove {
    pub fn is_for(&self, state: &[f64; 4]) -> bool {
        self.state
            .iter()
            .zip(state)
            .all(|(a, b)| a.to_bits() == b.to_bits())
    }
}

/// Computes the move for `state`, timing it.
pub fn solve(mpc: &mut Mpc, state: [f64; 4]) -> SampleMove {
    let start = std::time::Instant::now();
    let m = mpc.first_move(&state);
    let solve_time = start.elapsed().as_secs_f64();
    let (status, failure) = match m.status {
        Status::Unconstrained => (UNCONSTRAINED, None),
        Status::Solved => (SOLVED, None),
        Status::Failed(why) => (FALLBACK, Some(why)),
    };
    SampleMove {
        state,
        u: m.u,
        status,
        iterations: m.iterations,
        solve_time,
        failure,
    }
}

/// A move as the solver crate reports it (for its gradient).
pub fn as_move(m: &SampleMove) -> predictive_control::Move {
    predictive_control::Move {
        u: m.u,
        status: match m.status {
            UNCONSTRAINED => Status::Unconstrained,
            SOLVED => Status::Solved,
            _ => Status::Failed(m.failure.clone().unwrap_or_default()),
        },
        iterations: m.iterations,
    }
}

/// Whether a stored move is one the controller computes for its state (the timing apart).
pub fn is_reproduced(mpc: &mut Mpc, stored: &SampleMove) -> Result<(), String> {
    let again = solve(mpc, stored.state);
    let same = again.u.to_bits() == stored.u.to_bits()
        && again.status == stored.status
        && again.iterations == stored.iterations
        && again.failure == stored.failure;
    if !same {
        return Err(format!(
            "the MPC move u = {} (status {}, {} iterations) in the state is not the one the \
             controller computes for its state {}: u = {} (status {}, {} iterations)",
            g(stored.u),
            stored.status,
            stored.iterations,
            crate::design::g_list(&stored.state),
            g(again.u),
            again.status,
            again.iterations
        ));
    }
    if !(stored.solve_time.is_finite() && stored.solve_time >= 0.0) {
        return Err(format!(
            "qp_solve_time = {} in the state is not a duration",
            g(stored.solve_time)
        ));
    }
    Ok(())
}

/// The MPC of the parameters for design = mpc (`None` for the other designs), or the
/// refusal naming the parameter at fault.
pub fn prepare(v: &Values, input: &DesignInput, u_max: f64) -> Result<Option<Mpc>, String> {
    if input.method != Method::Mpc {
        return Ok(None);
    }
    let horizon = v.integer(Var::horizon);
    if !(1..=MAX_HORIZON).contains(&horizon) {
        return Err(format!(
            "parameter horizon = {horizon} is invalid: the MPC predicts 1 to {MAX_HORIZON} steps"
        ));
    }
    let theta1_max = v.real(Var::theta1_max);
    if theta1_max.is_nan() || theta1_max <= 0.0 {
        return Err(format!(
            "parameter theta1_max = {} is invalid: the bound on |theta1 - theta1_ref| must be \
             positive (INF for none)",
            g(theta1_max)
        ));
    }
    let slack_penalty = v.real(Var::slack_penalty);
    if !(slack_penalty.is_finite() && slack_penalty > 0.0) {
        return Err(format!(
            "parameter slack_penalty = {} is invalid: must be positive",
            g(slack_penalty)
        ));
    }
    let max_iterations = v.integer(Var::qp_max_iterations);
    if max_iterations < 1 {
        return Err(format!(
            "parameter qp_max_iterations = {max_iterations} is invalid: the QP needs at least \
             1 iteration"
        ));
    }
    let tp = input.model_period()?;
    let (a4, b4) = input.plant.linearize_upright();
    let a = DMatrix::from_column_slice(4, 4, a4.as_slice());
    let b = DMatrix::from_column_slice(4, 1, b4.as_slice());
    // The design has succeeded on the same data, so these do too; errors are passed on.
    let (ad, bd) = sf::c2d_zoh(&a, &b, tp).map_err(|e| e.to_string())?;
    let q = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&input.q));
    let r = DMatrix::from_element(1, 1, input.r);
    let riccati = sf::dare(&ad, &bd, &q, &r).map_err(|e| e.to_string())?;
    let problem = Problem {
        a: ad,
        b: bd,
        q: input.q.to_vec(),
        r: input.r,
        terminal: riccati.x,
        gain: riccati.k.iter().copied().collect(),
        horizon: horizon as usize,
        u_max,
        bounded_state: 0,
        state_max: theta1_max,
        slack_penalty,
        max_iterations: max_iterations as u32,
    };
    Mpc::new(problem).map(Some).map_err(|e| {
        format!(
            "MPC with horizon = {horizon}, mpc_block = {}: {e}",
            input.mpc_block
        )
    })
}
