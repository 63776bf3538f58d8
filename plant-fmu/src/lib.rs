//! `RotaryInvertedPendulum`: the nonlinear Furuta pendulum driven by a DC motor.
//!
//! The equations are those of the `pendulum` crate; this crate holds only the
//! variable table and the glue between the table and the physics: the
//! FMI functions themselves come from the FMU core (`fmu-core`) and its front
//! ends (`fmi2-export`); the rig's imperfections (friction, amplifier limit,
//! encoders, noise) are in [`realism`].

pub mod realism;
#[cfg(test)]
mod tests;
mod variables;

pub use variables::*;

use fmu_core::{Experiment, Logger, Model, ModelError, Partials, StepError, Values};
use model_description::{
    Capabilities,
    Causality::{CalculatedParameter, Input, Local, Output, Parameter},
    DefaultExperiment, Kind, ModelInfo, Terminal,
    Variability::{Continuous, Fixed},
    Variable, declare_variables,
    units::*,
};
use nalgebra::SMatrix;
use ode_solver::DormandPrince;
use pendulum::{Matrix4, Params, State, Vector4};
use pendulum_variables::{self as physics, ParamRefs};
use realism::Realism;
use serde::{Deserialize, Serialize};
use std::sync::OnceLock;

/// Default relative and absolute tolerance of the internal solver.
pub const DEFAULT_TOLERANCE: f64 = 1e-12;

/// Default velocity scale of the Coulomb friction's regularization (rad/s).
pub const DEFAULT_OMEGA_C: f64 = 1e-4;

/// The physical parameters as the `pendulum` crate takes them.
pub fn params(v: &Values) -> Params {
    PARAMS.params(v)
}

/// The first calculated parameter, output or local Real value that is not finite.
fn first_non_finite(v: &Values) -> Option<(&'static str, f64)> {
    VARIABLES
        .iter()
        .enumerate()
        .filter(|(_, var)| matches!(var.kind, Kind::Real { .. }))
        .filter(|(_, var)| matches!(var.causality, CalculatedParameter | Output | Local))
        .map(|(index, var)| (var.name, v.real(index)))
        .find(|(_, value)| !value.is_finite())
}

/// A number in messages: shortest round-trip digits, exponent form when very small or
/// large (`5e-324`, `0.5`, `INF`), never hundreds of digits; the form of every FMI glue message.
fn g(x: f64) -> String {
    model_description::format_real(x)
}

fn initial_state(v: &Values) -> State {
    State::new(
        v.real(Var::theta1_0),
        v.real(Var::theta2_0),
        v.real(Var::omega1_0),
        v.real(Var::omega2_0),
    )
}

/// The plant instance's internal state.
#[derive(Clone, Debug)]
pub struct Plant {
    /// Continuous state `[theta1, theta2, omega1, omega2]`.
    x: State,
    /// Parameters frozen at the end of initialization (they are all fixed).
    params: Params,
    /// The linear model in use when `linear` is set.
    linear_model: Option<(Matrix4, Vector4)>,
    solver: DormandPrince<4>,
    /// Friction, amplifier limit, encoders and noise, frozen with the parameters.
    realism: Realism,
    /// The experiment's start time (for messages) and the time elapsed since, reached
    /// by the last step: the model integrates in the elapsed time, as does the noise grid.
    start_time: f64,
    elapsed: f64,
    initialized: bool,
}

/// What an FMU state keeps of the plant: the continuous state, the solver's
/// next step size, whether the run has started, its start time and the time
/// elapsed since (the rest follows from the values).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SavedPlant {
    x: [f64; 4],
    h_next: f64,
    initialized: bool,
    start_time: f64,
    elapsed: f64,
}

/// The instantiation token once computed ([`Model::token`]).
static TOKEN: OnceLock<String> = OnceLock::new();

impl Model for Plant {
    const INFO: &'static ModelInfo = &INFO;
    const TOKEN: &'static OnceLock<String> = &TOKEN;
    // A step integrates from the state with the inputs as set: the outputs are
    // computed when a master reads them, not before each step as well.
    const STEP_USES_CALCULATED: bool = false;
    type Saved = SavedPlant;

    fn new(values: &Values) -> Self {
        Plant {
            x: initial_state(values),
            params: params(values),
            linear_model: None,
            solver: DormandPrince::new(DEFAULT_TOLERANCE, DEFAULT_TOLERANCE),
            realism: Realism::from_values(values).unwrap_or(Realism::IDEAL),
            start_time: 0.0,
            elapsed: 0.0,
            initialized: false,
        }
    }

    fn check_real(&self, vr: usize, value: f64) -> Result<(), String> {
        // No amplifier limit is expressed as u_sat = INF.
        if vr == Var::u_sat.index() && value == f64::INFINITY || value.is_finite() {
            Ok(())
        } else {
            Err(format!("{value} is not a finite number"))
        }
    }

    fn calculate(&mut self, v: &mut Values) -> Result<(), String> {
        self.update(v, Costly::ALL).map(|_| ())
    }

    fn calculate_some(&mut self, v: &mut Values, vrs: &[u32]) -> Result<bool, String> {
        self.update(v, Costly::among(vrs))
    }

    fn exit_initialization(
        &mut self,
        v: &mut Values,
        // The solver's accuracy is the plant's own `tolerance` parameter: a
        // master's tolerance is not used.
        experiment: &Experiment,
        log: &Logger,
    ) -> Result<(), ModelError> {
        self.start_run(v)?;
        self.start_time = experiment.start_time;
        self.elapsed = 0.0;
        self.write_linearization(v);
        self.check_finite_at_start(v)?;
        log.event(&format!(
            "initialized: x0 = [{}, {}, {}, {}], {} model, solver tolerance {}",
            self.x[0],
            self.x[1],
            self.x[2],
            self.x[3],
            if self.linear_model.is_some() {
                "linear"
            } else {
                "nonlinear"
            },
            self.solver.rtol,
        ));
        Ok(())
    }

    /// `t` is the time since the start: the plant is autonomous, and integrating
    /// from `t` rather than the absolute time keeps the solver's steps (and so the
    /// trajectory) the same at every start time.
    fn do_step(&mut self, v: &mut Values, t: f64, h: f64, _log: &Logger) -> Result<(), StepError> {
        let u = self.realism.applied_voltage(v.real(Var::u));
        let mut x = self.x;
        let rhs = self.rhs(u, v.real(Var::tau_dist));
        let result = self.solver.integrate(|_, x| rhs(x), t, t + h, &mut x);
        match result {
            Ok(_) => {
                self.x = x;
                self.elapsed = t + h;
                Ok(())
            }
            // The state stays that of the step's start, which the glue reports
            // as the last successful time.
            Err(e) => Err(StepError::Discard(format!(
                "{}; the state is kept at the start of the step",
                e.at_time_offset(self.start_time)
            ))),
        }
    }

    fn set_continuous_states(&mut self, x: &[f64]) {
        self.x = State::from_column_slice(x);
    }

    fn partials(&mut self, v: &Values, partials: &mut Partials<'_>) -> Result<(), String> {
        let rhs_jacobian = self.jacobian(v.real(Var::u), v.real(Var::tau_dist));
        let columns = partials
            .knowns
            .iter()
            .map(|&known| known_column(known))
            .collect::<Result<Vec<_>, _>>()?;
        for (i, &unknown) in partials.unknowns.iter().enumerate() {
            let derivatives = self.jacobian_row(unknown, &rhs_jacobian)?;
            for (slot, &column) in partials.row(i).iter_mut().zip(&columns) {
                *slot = derivatives[column];
            }
        }
        Ok(())
    }

    fn save(&self) -> SavedPlant {
        SavedPlant {
            x: [self.x[0], self.x[1], self.x[2], self.x[3]],
            h_next: self.solver.h_next(),
            initialized: self.initialized,
            start_time: self.start_time,
            elapsed: self.elapsed,
        }
    }

    fn run_started(&self) -> Option<bool> {
        Some(self.initialized)
    }

    fn restore(&mut self, saved: SavedPlant, values: &Values) -> Result<(), String> {
        let x = State::from(saved.x);
        let h_next = saved.h_next;
        if !(x.iter().all(|x| x.is_finite()) && h_next.is_finite() && h_next >= 0.0) {
            return Err("non-finite state".into());
        }
        let (start_time, elapsed) = (saved.start_time, saved.elapsed);
        if !(start_time.is_finite() && elapsed.is_finite() && elapsed >= 0.0) {
            return Err("invalid start time or elapsed time".into());
        }
        self.start_time = start_time;
        self.elapsed = elapsed;
        if saved.initialized {
            self.start_run(values)?;
        }
        if saved.initialized && !self.params.energy(&x).is_finite() {
            // finite numbers, yet beyond double precision: no run reaches such a state
            return Err(format!(
                "the state [{}] has an energy that is not a finite number",
                x.iter().map(|x| g(*x)).collect::<Vec<_>>().join(", ")
            ));
        }
        self.x = x;
        self.solver.set_h_next(h_next);
        Ok(())
    }
}

/// Column of a known in the Jacobian rows: the four states, then the inputs u and tau_dist.
fn known_column(known: usize) -> Result<usize, String> {
    if known == Var::u.index() {
        return Ok(4);
    }
    if known == Var::tau_dist.index() {
        return Ok(5);
    }
    STATE_VARS
        .iter()
        .position(|s| s.index() == known)
        .ok_or_else(|| format!("{} is neither the input nor a state", VARIABLES[known].name))
}

impl Plant {
    /// Freezes the parameters for the run: validated physics, the model in use
    /// and the solver tolerance, all taken from the values.
    fn start_run(&mut self, v: &Values) -> Result<(), String> {
        let params = params(v);
        params.validate().map_err(|e| e.to_string())?;
        let tolerance = v.real(Var::tolerance);
        self.params = params;
        self.x = initial_state(v);
        self.solver = DormandPrince::new(tolerance, tolerance);
        self.linear_model = v.boolean(Var::linear).then(|| params.linearize_upright());
        self.realism = Realism::from_values(v)?;
        self.initialized = true;
        Ok(())
    }

    /// Refuses a parameter set for which a calculated value (the linearization, an output or
    /// a derivative at the initial state) is not finite, naming the parameter(s) that cause
    /// it: those whose start value alone makes every value finite again.
    fn check_finite_at_start(&mut self, v: &mut Values) -> Result<(), String> {
        self.calculate(v)?;
        let Some((name, value)) = first_non_finite(v) else {
            return Ok(());
        };
        let mut culprits = Vec::new();
        for (index, variable) in VARIABLES.iter().enumerate() {
            let Kind::Real {
                start: Some(start), ..
            } = variable.kind
            else {
                continue;
            };
            if variable.causality != Parameter || v.real(index) == start {
                continue;
            }
            let mut trial_values = v.clone();
            trial_values.set_real(index, start);
            let mut trial = self.clone();
            let fixed = trial.start_run(&trial_values).is_ok() && {
                trial.write_linearization(&mut trial_values);
                trial.calculate(&mut trial_values).is_ok()
                    && first_non_finite(&trial_values).is_none()
            };
            if fixed {
                culprits.push(format!("{} = {}", variable.name, g(v.real(index))));
            }
        }
        let cause = if culprits.is_empty() {
            "the combination of the parameters".to_string()
        } else {
            format!("parameter {}", culprits.join(" or "))
        };
        self.initialized = false;
        Err(format!(
            "{cause} makes {name} = {} not a finite number (the values overflow); choose \
             values of a physically meaningful size",
            g(value)
        ))
    }

    /// Brings the outputs up to date: the state always (a copy), the motor's, the
    /// energy, the encoder readings and the accelerations (one evaluation of the
    /// right-hand side) when `wanted` has them, and every one before the run
    /// starts. Says whether all of them are now current.
    #[inline]
    fn update(&mut self, v: &mut Values, wanted: Costly) -> Result<bool, String> {
        let wanted = if self.initialized {
            wanted
        } else {
            self.show_start(v)?;
            Costly::ALL
        };
        for (var, x) in STATE_VARS.iter().zip(self.x.iter()) {
            v.set_real(*var, *x);
        }
        // Out of line: a master that reads only the state (the closed loop
        // does, after every step) does not pay for the rest.
        if wanted == Costly::NONE {
            Ok(false)
        } else {
            Ok(self.update_costly(v, wanted))
        }
    }

    /// The outputs of `wanted` besides the state; whether all of them are now current.
    #[inline(never)]
    fn update_costly(&mut self, v: &mut Values, wanted: Costly) -> bool {
        let p = &self.params;
        if wanted.motor || wanted.accelerations {
            let u = self.realism.applied_voltage(v.real(Var::u));
            if wanted.motor {
                v.set_real(Var::current, p.motor_current(self.x[2], u));
                v.set_real(Var::tau1, p.motor_torque(self.x[2], u));
                v.set_real(Var::u_applied, u);
            }
            if wanted.accelerations {
                let dx = self.rhs(u, v.real(Var::tau_dist))(&self.x);
                v.set_real(Var::alpha1, dx[2]);
                v.set_real(Var::alpha2, dx[3]);
            }
        }
        if wanted.energy {
            v.set_real(Var::energy, p.energy(&self.x));
        }
        if wanted.measured {
            let sample = self.realism.noise_index(self.elapsed);
            v.set_real(Var::theta1_meas, self.realism.measure(self.x[0], 0, sample));
            v.set_real(Var::theta2_meas, self.realism.measure(self.x[1], 1, sample));
        }
        wanted == Costly::ALL
    }

    /// Before the run starts, the outputs show the initial state for the current
    /// parameters. Out of line: a step never comes here.
    #[cold]
    fn show_start(&mut self, v: &mut Values) -> Result<(), String> {
        self.params = params(v);
        self.params.validate().map_err(|e| e.to_string())?;
        self.x = initial_state(v);
        self.linear_model = v
            .boolean(Var::linear)
            .then(|| self.params.linearize_upright());
        self.realism = Realism::from_values(v)?;
        self.write_linearization(v);
        Ok(())
    }

    /// The calculated parameters A_i_j, B_i for the current parameters.
    fn write_linearization(&self, v: &mut Values) {
        let (a, b) = self.params.linearize_upright();
        for i in 0..4 {
            for j in 0..4 {
                v.set_real(A_VARS[i][j], a[(i, j)]);
            }
            v.set_real(B_VARS[i], b[i]);
        }
    }

    /// The right-hand side in use (nonlinear, or the linearization when `linear` is set)
    /// at the applied voltage `u` and disturbance `tau_dist`. Without friction and
    /// disturbance it is the ideal model's code, bit for bit.
    fn rhs(&self, u: f64, tau_dist: f64) -> impl Fn(&State) -> State + use<> {
        let (p, linear, friction) = (self.params, self.linear_model, self.realism.friction);
        let ideal = friction.is_none() && tau_dist == 0.0;
        move |x: &State| match (linear, ideal) {
            (Some((a, b)), true) => a * x + b * u,
            (None, true) => p.derivatives(x, u),
            // The linear model with friction and disturbance: their torques through M(0)^-1.
            (Some((a, b)), false) => {
                let [f1, f2] = friction.torques(x[2], x[3]);
                let [e1, e2] = p.acceleration_of_torques(0.0, [f1, f2 + tau_dist]);
                let mut dx = a * x + b * u;
                dx[2] += e1;
                dx[3] += e2;
                dx
            }
            (None, false) => p.derivatives_with(x, u, &friction, tau_dist),
        }
    }

    /// The Jacobian of the right-hand side in use at the command `u`.
    fn jacobian(&self, u_command: f64, tau_dist: f64) -> Jacobian {
        let p = &self.params;
        let friction = &self.realism.friction;
        let u = self.realism.applied_voltage(u_command);
        let (a, b, d_tau_dist) = match self.linear_model {
            Some((a, b)) => {
                let mut a = a;
                let [s1, s2] = friction.slopes(self.x[2], self.x[3]);
                let [a32, a42] = p.acceleration_of_torques(0.0, [s1, 0.0]);
                let [a33, a43] = p.acceleration_of_torques(0.0, [0.0, s2]);
                a[(2, 2)] += a32;
                a[(3, 2)] += a42;
                a[(2, 3)] += a33;
                a[(3, 3)] += a43;
                let [d3, d4] = p.acceleration_of_torques(0.0, [0.0, 1.0]);
                (a, b, Vector4::new(0.0, 0.0, d3, d4))
            }
            None => p.jacobian_with(&self.x, u, friction, tau_dist),
        };
        let u_slope = self.realism.applied_voltage_slope(u_command);
        Jacobian {
            a,
            b: b * u_slope,
            d_tau_dist,
            u_slope,
        }
    }

    /// d(unknown)/d[theta1, theta2, omega1, omega2, u, tau_dist], given the Jacobian of the rhs.
    fn jacobian_row(&self, unknown: usize, jacobian: &Jacobian) -> Result<[f64; 6], String> {
        let p = &self.params;
        let (a, b) = (&jacobian.a, &jacobian.b);
        let mut row = [0.0; 6];
        if let Some(i) = STATE_VARS.iter().position(|s| s.index() == unknown) {
            row[i] = 1.0;
        } else if unknown == Var::alpha1.index() || unknown == Var::alpha2.index() {
            let i = if unknown == Var::alpha1.index() { 2 } else { 3 };
            for (j, slot) in row.iter_mut().take(4).enumerate() {
                *slot = a[(i, j)];
            }
            row[4] = b[i];
            row[5] = jacobian.d_tau_dist[i];
        } else if unknown == Var::tau1.index() {
            let (d_omega1, d_u) = p.motor_torque_partials();
            (row[2], row[4]) = (d_omega1, d_u * jacobian.u_slope);
        } else if unknown == Var::current.index() {
            let (d_omega1, d_u) = p.motor_current_partials();
            (row[2], row[4]) = (d_omega1, d_u * jacobian.u_slope);
        } else if unknown == Var::u_applied.index() {
            row[4] = jacobian.u_slope;
        } else if unknown == Var::theta1_meas.index() {
            row[0] = self.realism.measurement_slope();
        } else if unknown == Var::theta2_meas.index() {
            row[1] = self.realism.measurement_slope();
        } else if unknown == Var::energy.index() {
            row[..4].copy_from_slice(&p.energy_gradient(&self.x));
        } else {
            return Err(format!(
                "{} is neither an output nor a state derivative",
                VARIABLES[unknown].name
            ));
        }
        Ok(row)
    }
}

/// The outputs that cost more than a copy, each computed only when read.
#[derive(Clone, Copy, PartialEq)]
struct Costly {
    /// current, tau1, u_applied: the amplifier limit and a division.
    motor: bool,
    energy: bool,
    /// theta1_meas, theta2_meas: noise and quantization.
    measured: bool,
    /// alpha1, alpha2: an evaluation of the right-hand side.
    accelerations: bool,
}

impl Costly {
    const ALL: Costly = Costly {
        motor: true,
        energy: true,
        measured: true,
        accelerations: true,
    };
    const NONE: Costly = Costly {
        motor: false,
        energy: false,
        measured: false,
        accelerations: false,
    };

    /// Those among the value references `vrs`.
    fn among(vrs: &[u32]) -> Costly {
        const CURRENT: u32 = Var::current as u32;
        const TAU1: u32 = Var::tau1 as u32;
        const U_APPLIED: u32 = Var::u_applied as u32;
        const ENERGY: u32 = Var::energy as u32;
        const THETA1_MEAS: u32 = Var::theta1_meas as u32;
        const THETA2_MEAS: u32 = Var::theta2_meas as u32;
        const ALPHA1: u32 = Var::alpha1 as u32;
        const ALPHA2: u32 = Var::alpha2 as u32;
        let mut costly = Costly::NONE;
        for &vr in vrs {
            match vr {
                CURRENT | TAU1 | U_APPLIED => costly.motor = true,
                ENERGY => costly.energy = true,
                THETA1_MEAS | THETA2_MEAS => costly.measured = true,
                ALPHA1 | ALPHA2 => costly.accelerations = true,
                _ => {}
            }
        }
        costly
    }
}

/// The Jacobian of the right-hand side in use, with respect to the states, the
/// commanded voltage (through the amplifier limit) and the disturbance torque.
struct Jacobian {
    a: Matrix4,
    b: Vector4,
    d_tau_dist: Vector4,
    /// d(applied voltage)/d(command).
    u_slope: f64,
}

/// The 4x4 matrix of the calculated parameters `A_i_j` (for tests and the controller's checks).
pub fn linearization_of(v: &Values) -> (SMatrix<f64, 4, 4>, Vector4) {
    let a = SMatrix::<f64, 4, 4>::from_fn(|i, j| v.real(A_VARS[i][j]));
    let b = Vector4::from_fn(|i, _| v.real(B_VARS[i]));
    (a, b)
}
