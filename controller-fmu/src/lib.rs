//! `StateFeedbackController`: sampled full state feedback `u = -K (x - x_ref)`.
//!
//! The gain is designed at fmi2ExitInitializationMode from the design
//! parameters ([`design`]), on the linearization of the same physics the plant
//! integrates. u is recomputed at the sample instants `t0 + k Ts` from the
//! inputs the master has set, and held in between (zero-order hold). Sample
//! instants are counted in the time elapsed since the start `t0`, which the
//! FMU core accumulates exactly, so they do not depend on the size of `t0`.

pub mod design;
pub mod estimator;
pub mod mpc;
pub mod swing_up;

mod law;
mod parameters;
#[cfg(test)]
mod tests;
mod variables;

pub use parameters::{design_input, swing_up_input};
use parameters::{swing_up_strategy, with_the_cause};
pub use variables::*;

pub use design::DESIGN_METHOD;
use design::{Design, DesignInput, Method, g, g_list};
pub use estimator::ESTIMATOR_KIND;
use estimator::{
    ANGLE_VARIANCE, EstimatorState, INTEGRAL_GAIN, Kind, OutputFeedback, VOLTAGE_VARIANCE,
};
use fmu_core::{Experiment, Logger, Model, ModelError, Partials, StepError, Values};
use model_description::{
    Capabilities,
    Causality::{CalculatedParameter, Input, Output, Parameter},
    DefaultExperiment, ModelInfo, Terminal,
    Variability::{Continuous, Discrete, Fixed},
    Variable, declare_enumeration, declare_variables,
    units::*,
};
use mpc::SampleMove;
use nalgebra::Complex;
use pendulum::Params;
use pendulum_variables::{self as physics, ParamRefs};
use predictive_control::Mpc;
use serde::{Deserialize, Serialize};
use std::sync::OnceLock;
use swing_up::{Mode, SwingUp, wrap_angle};

/// The controller instance's internal state.
#[derive(Clone, Debug, PartialEq)]
pub struct Controller {
    k: [f64; 4],
    q: [f64; 4],
    r: f64,
    u_max: f64,
    sample_period: f64,
    start_time: f64,
    /// Current communication point, as the time elapsed since `start_time`.
    time: f64,
    /// Index of the next sample instant `start_time + k Ts` not yet taken.
    next_sample: u64,
    /// Set once a communication step has stepped over a sample instant: from
    /// then on every communication point is a sample instant.
    sample_at_communication_points: bool,
    held_u: f64,
    effort: f64,
    cost: f64,
    initialized: bool,
    /// strategy = swing_up.
    swing_up: bool,
    /// The swing-up law (also reports the energy error for strategy balance).
    law: SwingUp,
    /// The mode in effect since the last sample (committed at each step).
    mode: Mode,
    switch_time: f64,
    /// Estimator and integral action, when asked for (else plain state feedback).
    output_feedback: Option<OutputFeedback>,
    estimator_state: EstimatorState,
    /// Running integral of the arm error, `z[k+1] = z[k] + Ts (theta1_hat - theta1_ref)`.
    integral: f64,
    /// The estimate of the last sample (the outputs theta1_hat..omega2_hat between samples).
    held_estimate: [f64; 4],
    /// design = mpc: the prepared QP (from the fixed parameters).
    mpc: Option<Mpc>,
    /// The last MPC move computed, for the state it is for.
    last_move: Option<SampleMove>,
    /// qp_status, qp_iterations, qp_solve_time of the last sample (held between samples).
    held_qp: (i32, i32, f64),
}

/// What an FMU state keeps of the controller: everything that evolves (the
/// strategy and the swing-up law follow from the fixed parameters).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SavedController {
    pub k: [f64; 4],
    pub q: [f64; 4],
    pub r: f64,
    pub u_max: f64,
    pub sample_period: f64,
    pub start_time: f64,
    pub time: f64,
    pub next_sample: u64,
    pub sample_at_communication_points: bool,
    pub held_u: f64,
    pub effort: f64,
    pub cost: f64,
    pub initialized: bool,
    /// [`Mode`] as its value.
    pub mode: i32,
    pub switch_time: f64,
    /// The estimator's state, as `EstimatorState::save` writes it.
    pub estimator: Vec<f64>,
    pub integral: f64,
    pub held_estimate: [f64; 4],
    pub last_move: Option<SampleMove>,
    pub held_qp: (i32, i32, f64),
}

impl Controller {
    /// The checks and designs of the exit of initialization, and the state they give.
    fn initialize(
        &mut self,
        v: &mut Values,
        experiment: &Experiment,
        log: &Logger,
    ) -> Result<(), ModelError> {
        let start_time = experiment.start_time;
        let input = design_input(v)?;
        let u_max = v.real(Var::u_max);
        if u_max.is_nan() || u_max <= 0.0 {
            return Err(ModelError(format!(
                "parameter u_max = {} is invalid: must be positive (INF for no limit)",
                g(u_max)
            )));
        }
        let swing_up = swing_up_strategy(v)?;
        let law = swing_up_input(v, input.plant);
        if swing_up {
            law.validate(u_max)?;
        }
        let d = design::design(&input)?;
        for warning in &d.warnings {
            log.warning(warning);
        }
        self.apply(&d, v);
        self.u_max = u_max;
        self.apply_output_feedback(&input, &d, v)?;
        if swing_up && self.output_feedback.is_some() {
            self.output_feedback = None;
            return Err(ModelError(
                "parameters estimator and integral_action: only with strategy = balance \
                 (the swing-up law reads the velocity inputs)"
                    .into(),
            ));
        }
        self.mpc = mpc::prepare(v, &input, u_max)?;
        self.last_move = None;
        self.held_qp = (mpc::NONE, 0, 0.0);
        self.estimator_state = EstimatorState::new(
            self.output_feedback
                .map_or([0.0; 4], |o| o.estimator.initial_estimate),
        );
        self.integral = 0.0;
        self.swing_up = swing_up;
        self.law = law;
        self.mode = self.initial_mode();
        self.switch_time = start_time;
        self.q = input.q;
        self.r = input.r;
        self.u_max = u_max;
        self.sample_period = input.sample_period;
        self.start_time = start_time;
        self.time = 0.0;
        self.next_sample = 0;
        self.initialized = true;
        log.event(&format!(
            "design {:?}: K = {:?}, closed-loop poles {:?}, controllability rank {} (condition {:.3e})",
            input.method, d.k, d.closed_loop_poles, d.controllability_rank, d.controllability_condition
        ));
        Ok(())
    }
}

/// The instantiation token once computed ([`Model::token`]).
static TOKEN: OnceLock<String> = OnceLock::new();

impl Model for Controller {
    const INFO: &'static ModelInfo = &INFO;
    const TOKEN: &'static OnceLock<String> = &TOKEN;
    type Saved = SavedController;

    fn new(values: &Values) -> Self {
        Controller {
            k: [0.0; 4],
            q: [0.0; 4],
            r: 0.0,
            u_max: f64::INFINITY,
            sample_period: 1.0,
            start_time: 0.0,
            time: 0.0,
            next_sample: 0,
            sample_at_communication_points: false,
            held_u: 0.0,
            effort: 0.0,
            cost: 0.0,
            initialized: false,
            swing_up: false,
            law: swing_up_input(values, Params::PAPER),
            mode: Mode::Balance,
            switch_time: 0.0,
            output_feedback: None,
            estimator_state: EstimatorState::new([0.0; 4]),
            integral: 0.0,
            held_estimate: [0.0; 4],
            mpc: None,
            last_move: None,
            held_qp: (mpc::NONE, 0, 0.0),
        }
    }

    fn check_real(&self, vr: usize, value: f64) -> Result<(), String> {
        // No voltage limit (no arm bound) is expressed as u_max = INF (theta1_max = INF).
        if (vr == Var::u_max.index() || vr == Var::theta1_max.index()) && value == f64::INFINITY {
            return Ok(());
        }
        if value.is_finite() {
            Ok(())
        } else {
            Err(format!("{value} is not a finite number"))
        }
    }

    fn calculate(&mut self, v: &mut Values) -> Result<(), String> {
        if !self.initialized {
            // Before the run starts, show the design for the current parameters.
            self.u_max = v.real(Var::u_max);
            let input = design_input(v)?;
            let d = design::design(&input)?;
            self.apply(&d, v);
            self.swing_up = swing_up_strategy(v)?;
            self.law = swing_up_input(v, input.plant);
            self.mode = self.initial_mode();
        }
        let (u, mode) = if !self.initialized || self.is_sample_instant() {
            let mode = self.sampled_mode(v);
            (self.sampled_u(v, mode), mode)
        } else {
            (self.held_u, self.mode)
        };
        if !u.is_finite() {
            if let (Some(of), true) = (&self.output_feedback, self.initialized) {
                // the estimate, not the measured inputs, is what overflows
                let (estimate, _, _) = self.output_feedback_law(of, v);
                // The initial estimates by name: the one set huge is the likely cause.
                let initial = [
                    Var::theta1_hat_0,
                    Var::theta2_hat_0,
                    Var::omega1_hat_0,
                    Var::omega2_hat_0,
                ]
                .map(|i| format!("{} = {}", VARIABLES[i as usize].name, g(v.real(i))))
                .join(", ");
                return Err(format!(
                    "u = -K (x_hat - x_ref) = {} is not a finite number: the estimate x_hat = \
                     {} of the estimator (which starts from {}) with K = {} overflows; the \
                     inputs theta1, theta2, omega1, omega2, theta1_ref are {}",
                    g(u),
                    design::g_list(&estimate),
                    initial,
                    design::g_list(&self.k),
                    design::g_list(&INPUTS.map(|i| v.real(i)))
                ));
            }
            return Err(format!(
                "u = -K (x - x_ref) = {} is not a finite number: the inputs theta1, theta2, \
                 omega1, omega2, theta1_ref = {:?} with K = {:?} overflow",
                g(u),
                INPUTS.map(|i| v.real(i)),
                self.k
            ));
        }
        v.set_real(Var::u, u);
        let sample = !self.initialized || self.is_sample_instant();
        let estimate = match (&self.output_feedback, sample && self.initialized) {
            (Some(of), true) => self.output_feedback_law(of, v).0,
            (None, _) if sample => STATE.map(|s| v.real(s)),
            _ => self.held_estimate,
        };
        for (var, x) in HAT.iter().zip(estimate) {
            v.set_real(*var, x);
        }
        v.set_integer(Var::mode, mode as i32);
        let switched = mode != self.mode;
        v.set_real(
            Var::switch_time,
            if switched {
                self.start_time + self.time
            } else {
                self.switch_time
            },
        );
        v.set_real(
            Var::energy_error,
            self.law
                .energy_error(v.real(Var::theta2), v.real(Var::omega2)),
        );
        let qp = match (&self.mpc, sample && self.initialized, mode) {
            (Some(_), true, Mode::Balance) => {
                let m = self.mpc_move(v);
                (m.status, m.iterations as i32, m.solve_time)
            }
            (_, true, _) => (mpc::NONE, 0, 0.0),
            _ => self.held_qp,
        };
        v.set_integer(Var::qp_status, qp.0);
        v.set_integer(Var::qp_iterations, qp.1);
        v.set_real(Var::qp_solve_time, qp.2);
        v.set_real(Var::effort, self.effort);
        v.set_real(Var::cost, self.cost);
        Ok(())
    }

    fn exit_initialization(
        &mut self,
        v: &mut Values,
        experiment: &Experiment,
        log: &Logger,
    ) -> Result<(), ModelError> {
        let given = v.clone();
        self.initialize(v, experiment, log)
            .map_err(|ModelError(message)| ModelError(with_the_cause(message, &given, experiment)))
    }

    /// `t` is the time since the start (the sample grid is counted in it).
    fn do_step(&mut self, v: &mut Values, t: f64, h: f64, log: &Logger) -> Result<(), StepError> {
        // The glue has brought u up to date for the inputs at t.
        let start_time = self.start_time;
        let absolute = |t: f64| start_time + t;
        let u = v.real(Var::u);
        if self.is_sample_instant() {
            if v.integer(Var::qp_status) == mpc::FALLBACK
                && let Some(m) = &self.last_move
            {
                log.warning(&format!(
                    "sample {} at t = {}: the MPC's QP was not solved ({}); the DLQR move \
                     limited to +-u_max, u = {}, is applied",
                    self.next_sample,
                    g(absolute(t)),
                    m.failure.as_deref().unwrap_or("no reason given"),
                    g(m.u)
                ));
            }
            self.take_sample(v, u);
        }
        let e = self.error(v);
        let weighted: f64 = self.q.iter().zip(e).map(|(q, e)| q * e * e).sum();
        let effort = self.effort + u * u * h;
        let cost = self.cost + (weighted + self.r * u * u) * h;
        if !(u.is_finite() && effort.is_finite() && cost.is_finite()) {
            return Err(StepError::Discard(format!(
                "the step from t = {} overflows: u = {}, effort = {}, cost = {} for the inputs \
                 theta1, theta2, omega1, omega2, theta1_ref = {:?} with the gain K = {} (K1..K4; \
                 for design = manual, manual_K1..manual_K4); the controller stays there",
                g(absolute(t)),
                g(u),
                g(effort),
                g(cost),
                INPUTS.map(|i| v.real(i)),
                design::g_list(&self.k)
            )));
        }
        self.effort = effort;
        self.cost = cost;
        if !self.sample_at_communication_points {
            if self.is_sample_instant() {
                self.next_sample += 1;
            }
            let end = t + h;
            if self.sample_time(self.next_sample) < end - self.sample_slack() {
                self.sample_at_communication_points = true;
                log.warning(&format!(
                    "communication step from t = {} with h = {h} steps over the sample instant \
                     t = {} (sample_period = {}): sampling at the communication points from now on",
                    absolute(t),
                    absolute(self.sample_time(self.next_sample)),
                    self.sample_period
                ));
            }
        }
        self.held_u = u;
        self.held_qp = (
            v.integer(Var::qp_status),
            v.integer(Var::qp_iterations),
            v.real(Var::qp_solve_time),
        );
        // The mode u was computed in, and when it began (set with u).
        self.mode = Mode::from_value(v.integer(Var::mode)).unwrap_or(self.mode);
        self.switch_time = v.real(Var::switch_time);
        self.time = t + h;
        Ok(())
    }

    /// u is linear in the inputs: -K (x - x_ref) at a sample instant unless it is
    /// limited by u_max, and held (no dependence) in between. effort and cost do
    /// not depend on the inputs at the same instant.
    fn partials(&mut self, v: &Values, partials: &mut Partials<'_>) -> Result<(), String> {
        let mut gradient = [0.0; 5];
        let sampled = !self.initialized || self.is_sample_instant();
        let x = STATE.map(|s| v.real(s));
        if sampled && self.swing_up && self.sampled_mode(v) == Mode::SwingUp {
            if self.law.voltage(x).abs() < self.u_max {
                gradient[..4].copy_from_slice(&self.law.voltage_gradient(x));
            }
        } else if let (Some(_), true) = (&self.mpc, self.initialized && sampled) {
            // u = mpc(e), e = x_hat - x_ref (x_hat affine in the angle inputs) or x - x_ref.
            let e = self.law_error(v);
            let m = self.mpc_move(v).clone();
            let slope = self
                .mpc
                .as_ref()
                .and_then(|mpc| mpc.move_gradient(&e, &mpc::as_move(&m)))
                .ok_or_else(|| {
                    format!(
                        "the MPC's move u = {} at the state {} lies on a degenerate set of \
                         active constraints: its derivative is not defined there",
                        g(m.u),
                        g_list(&e)
                    )
                })?;
            match (&self.output_feedback, self.initialized) {
                (Some(of), true) => {
                    let d = of.estimator.angle_jacobian(&self.estimator_state);
                    for (input, g) in gradient.iter_mut().take(2).enumerate() {
                        *g = (0..4).map(|i| slope[i] * d[i][input]).sum::<f64>();
                    }
                }
                _ => gradient[..4].copy_from_slice(&slope),
            }
            gradient[4] = -slope[0];
        } else if let (Some(of), true) = (&self.output_feedback, self.initialized) {
            // u = -K_used (x_hat - x_ref) - K_i z, x_hat affine in the angle inputs.
            let (_, raw, _) = self.output_feedback_law(of, v);
            if sampled && raw.abs() < self.u_max {
                let k = of.integral.map_or(self.k, |i| i.k);
                let d = of.estimator.angle_jacobian(&self.estimator_state);
                for (input, g) in gradient.iter_mut().take(2).enumerate() {
                    *g = -(0..4).map(|i| k[i] * d[i][input]).sum::<f64>();
                }
                gradient[4] = k[0];
            }
        } else {
            let unsaturated = (-self
                .k
                .iter()
                .zip(self.error(v))
                .map(|(k, e)| k * e)
                .sum::<f64>())
            .abs()
                < self.u_max;
            if sampled && unsaturated {
                for (g, k) in gradient.iter_mut().zip(self.k) {
                    *g = -k;
                }
                gradient[4] = self.k[0];
            }
        }
        let [d_theta2, d_omega2] = self.law.energy_gradient(x[1], x[3]);
        let energy_gradient = [0.0, d_theta2, 0.0, d_omega2, 0.0];
        let column = |known: usize| {
            INPUTS
                .iter()
                .position(|i| i.index() == known)
                .ok_or_else(|| format!("{} is not an input", VARIABLES[known].name))
        };
        let columns = partials
            .knowns
            .iter()
            .map(|&known| column(known))
            .collect::<Result<Vec<_>, _>>()?;
        for (i, &unknown) in partials.unknowns.iter().enumerate() {
            let row = partials.row(i);
            if unknown == Var::u.index() {
                for (slot, &column) in row.iter_mut().zip(&columns) {
                    *slot = gradient[column];
                }
            } else if unknown == Var::energy_error.index() {
                for (slot, &column) in row.iter_mut().zip(&columns) {
                    *slot = energy_gradient[column];
                }
            } else if let Some(row_index) = HAT.iter().position(|h| h.index() == unknown) {
                // The estimate at a sample: the inputs themselves, or affine in the angles.
                let d = match (&self.output_feedback, self.initialized) {
                    (Some(of), true) => {
                        let a = of.estimator.angle_jacobian(&self.estimator_state)[row_index];
                        [a[0], a[1], 0.0, 0.0, 0.0]
                    }
                    _ => std::array::from_fn(|j| f64::from(u8::from(j == row_index))),
                };
                for (slot, &column) in row.iter_mut().zip(&columns) {
                    *slot = if sampled { d[column] } else { 0.0 };
                }
            } else if [Var::effort, Var::cost, Var::switch_time]
                .iter()
                .any(|o| o.index() == unknown)
            {
                row.fill(0.0);
            } else {
                return Err(format!("{} is not an output", VARIABLES[unknown].name));
            }
        }
        Ok(())
    }

    fn save(&self) -> SavedController {
        SavedController {
            k: self.k,
            q: self.q,
            r: self.r,
            u_max: self.u_max,
            sample_period: self.sample_period,
            start_time: self.start_time,
            time: self.time,
            next_sample: self.next_sample,
            sample_at_communication_points: self.sample_at_communication_points,
            held_u: self.held_u,
            effort: self.effort,
            cost: self.cost,
            initialized: self.initialized,
            mode: self.mode as i32,
            switch_time: self.switch_time,
            estimator: {
                let mut words = Vec::new();
                self.estimator_state.save(&mut words);
                words
            },
            integral: self.integral,
            held_estimate: self.held_estimate,
            last_move: self.last_move.clone(),
            held_qp: self.held_qp,
        }
    }

    fn run_started(&self) -> Option<bool> {
        Some(self.initialized)
    }

    fn restore(&mut self, saved: SavedController, values: &Values) -> Result<(), String> {
        let mode = Mode::from_value(saved.mode).ok_or("invalid mode")?;
        if !(saved.estimator.iter().all(|x| x.is_finite())
            && saved.integral.is_finite()
            && saved.held_estimate.iter().all(|x| x.is_finite()))
        {
            return Err("non-finite estimator state".into());
        }
        let estimator_state = EstimatorState::restore(&saved.estimator)?;
        // The strategy and the law's parameters are fixed parameters, restored with the values.
        let plant = design_input(values)?.plant;
        // A sample index is a non-negative integer that f64 holds exactly
        // (sample instants are computed as k Ts in f64, from the start).
        let valid_index = saved.next_sample <= 1 << f64::MANTISSA_DIGITS;
        let ts = saved.sample_period;
        let valid_time = saved.time.is_finite() && saved.time >= 0.0;
        if ts.is_nan() || ts <= 0.0 || !valid_index || !valid_time || !saved.start_time.is_finite()
        {
            return Err("invalid sampling state".into());
        }
        *self = Controller {
            k: saved.k,
            q: saved.q,
            r: saved.r,
            u_max: saved.u_max,
            sample_period: ts,
            start_time: saved.start_time,
            time: saved.time,
            next_sample: saved.next_sample,
            sample_at_communication_points: saved.sample_at_communication_points,
            held_u: saved.held_u,
            effort: saved.effort,
            cost: saved.cost,
            initialized: saved.initialized,
            swing_up: swing_up_strategy(values)?,
            law: swing_up_input(values, plant),
            mode,
            switch_time: saved.switch_time,
            output_feedback: None,
            estimator_state,
            integral: saved.integral,
            held_estimate: saved.held_estimate,
            mpc: None,
            last_move: saved.last_move.clone(),
            held_qp: saved.held_qp,
        };
        let numbers = [
            ("K", &saved.k[..]),
            ("Q", &saved.q[..]),
            ("r", &[saved.r][..]),
            ("the start time", &[saved.start_time][..]),
            ("the held u", &[saved.held_u][..]),
            ("effort", &[saved.effort][..]),
            ("cost", &[saved.cost][..]),
            ("switch_time", &[saved.switch_time][..]),
        ];
        for (name, x) in numbers {
            if let Some(x) = x.iter().find(|x| !x.is_finite()) {
                return Err(format!("{name} = {} is not a finite number", g(*x)));
            }
        }
        // Integrals of squares (with Q >= 0 and r > 0): a run never makes them negative.
        for (name, x) in [("effort", saved.effort), ("cost", saved.cost)] {
            if x < 0.0 {
                return Err(format!(
                    "{name} = {} is negative: it integrates squares and no run makes it so",
                    g(x)
                ));
            }
        }
        self.check_sample_counter()?;
        if self.initialized {
            // The gains are a function of the (fixed) parameters: designed again,
            // and the stored ones must be those (as the exit of initialization set them).
            let input = design_input(values)?;
            let d = design::design(&input)?;
            self.output_feedback = estimator::design_from(values, &input, &d)?;
            self.mpc = mpc::prepare(values, &input, saved.u_max)?;
            let designed = [
                ("K", &d.k[..], &saved.k[..]),
                ("Q", &input.q[..], &saved.q[..]),
                ("r", &[input.r][..], &[saved.r][..]),
                ("sample_period", &[input.sample_period][..], &[ts][..]),
                ("u_max", &[values.real(Var::u_max)][..], &[saved.u_max][..]),
            ];
            for (name, expected, stored) in designed {
                if expected
                    .iter()
                    .map(|x| x.to_bits())
                    .ne(stored.iter().map(|x| x.to_bits()))
                {
                    return Err(format!(
                        "{name} = {} in the state, but the parameters give {}",
                        g_list(stored),
                        g_list(expected)
                    ));
                }
            }
        }
        self.check_mpc_record()
    }
}
