//! `RotaryInvertedPendulum`: the nonlinear Furuta pendulum driven by a DC motor.
//!
//! The equations are those of the `pendulum` crate; this crate holds only the
//! variable table and the glue between the table and the physics: the
//! FMI functions themselves come from the FMU core (`fmu-core`) and its front
//! ends (`fmi2-export`); the rig's imperfections (friction, amplifier limit,
//! encoders, noise) are in [`realism`].

pub mod realism;

use fmu_core::{Experiment, Logger, Model, ModelError, StepError, Values};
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

const fn parameter(ty: &'static model_description::RealType, start: f64) -> Variable {
    Variable::real(ty, Parameter, Fixed).start(start)
}

/// A_i_j has the unit of x_i per (x_j s), B_i that of x_i per (V s), x = [rad, rad, rad/s, rad/s].
const fn linearization(
    ty: &'static model_description::RealType,
    description: &'static str,
) -> Variable {
    Variable::real(ty, CalculatedParameter, Fixed).describe(description)
}

declare_variables! {
    /// Value references of the plant (= indices into [`VARIABLES`]).
    pub enum Var;
    u = Variable::real(&VOLTAGE, Input, Continuous).start(0.0)
        .describe("motor voltage (the paper's e)");
    // The four states are outputs; for Model Exchange each declares itself its
    // only dependency, and omega1, omega2 are also the derivatives of the angles.
    theta1 = Variable::real(&ANGLE, Output, Continuous).depends_on(&["theta1"])
        .describe("arm angle");
    theta2 = Variable::real(&ANGLE, Output, Continuous).depends_on(&["theta2"])
        .describe("pendulum angle, 0 = upright, pi = hanging down, not wrapped");
    omega1 = Variable::real(&ANGULAR_VELOCITY, Output, Continuous).derivative_of("theta1")
        .depends_on(&["omega1"]).describe("arm angular velocity");
    omega2 = Variable::real(&ANGULAR_VELOCITY, Output, Continuous).derivative_of("theta2")
        .depends_on(&["omega2"]).describe("pendulum angular velocity");
    // In Co-Simulation only the input counts as a known; omega1 matters for Model Exchange.
    tau1 = Variable::real(&TORQUE, Output, Continuous).depends_on(&["u", "omega1"])
        .describe("motor torque Kt (u - Kb omega1) / Rm");
    current = Variable::real(&CURRENT, Output, Continuous).depends_on(&["u", "omega1"])
        .describe("armature current (u - Kb omega1) / Rm");
    energy = Variable::real(&ENERGY, Output, Continuous)
        .depends_on(&["theta2", "omega1", "omega2"])
        .describe("mechanical energy T + V, V = m2 g c2 cos(theta2)");
    m1 = parameter(&MASS, 0.056).min(0.0).describe("arm mass (does not enter the model)");
    l1 = physics::L1.variable();
    c1 = parameter(&LENGTH, 0.08).min(0.0)
        .describe("arm centre of mass distance (does not enter the model)");
    J1 = physics::J1.variable();
    m2 = physics::M2.variable();
    l2 = parameter(&LENGTH, 0.16).min(0.0).describe("pendulum length (does not enter the model)");
    c2 = physics::C2.variable();
    J2 = physics::J2.variable();
    Rm = physics::RM.variable();
    Kb = physics::KB.variable();
    Kt = physics::KT.variable();
    g = physics::G.variable();
    b1 = physics::B1.variable();
    b2 = physics::B2.variable();
    theta1_0 = parameter(&ANGLE, 0.0).describe("initial arm angle");
    theta2_0 = parameter(&ANGLE, 0.1).describe("initial pendulum angle (0 = upright)");
    omega1_0 = parameter(&ANGULAR_VELOCITY, 0.0).describe("initial arm angular velocity");
    omega2_0 = parameter(&ANGULAR_VELOCITY, 0.0).describe("initial pendulum angular velocity");
    linear = Variable::boolean(Parameter, Fixed).start_boolean(false)
        .describe("integrate the model linearized at upright rest (A x + B u) instead");
    tolerance = parameter(&DIMENSIONLESS, DEFAULT_TOLERANCE).min(1e-14).max(1e-3)
        .describe("relative and absolute tolerance of the internal Dormand-Prince 5(4) solver");
    A_1_1 = linearization(&RATE, "A[1,1] of the linearization at upright rest");
    A_1_2 = linearization(&RATE, "A[1,2]");
    A_1_3 = linearization(&DIMENSIONLESS, "A[1,3]");
    A_1_4 = linearization(&DIMENSIONLESS, "A[1,4]");
    A_2_1 = linearization(&RATE, "A[2,1]");
    A_2_2 = linearization(&RATE, "A[2,2]");
    A_2_3 = linearization(&DIMENSIONLESS, "A[2,3]");
    A_2_4 = linearization(&DIMENSIONLESS, "A[2,4]");
    A_3_1 = linearization(&RATE_SQUARED, "A[3,1]");
    A_3_2 = linearization(&RATE_SQUARED, "A[3,2] (paper Eq. 16: -5.9796)");
    A_3_3 = linearization(&RATE, "A[3,3] (paper Eq. 16: -0.0527)");
    A_3_4 = linearization(&RATE, "A[3,4]");
    A_4_1 = linearization(&RATE_SQUARED, "A[4,1]");
    A_4_2 = linearization(&RATE_SQUARED, "A[4,2] (paper Eq. 16: 57.6254)");
    A_4_3 = linearization(&RATE, "A[4,3] (paper Eq. 16: 0.0451)");
    A_4_4 = linearization(&RATE, "A[4,4]");
    B_1 = linearization(&INPUT_GAIN_VELOCITY, "B[1] of the linearization at upright rest");
    B_2 = linearization(&INPUT_GAIN_VELOCITY, "B[2]");
    B_3 = linearization(&INPUT_GAIN_ACCELERATION, "B[3] (paper Eq. 16: 2.8844)");
    B_4 = linearization(&INPUT_GAIN_ACCELERATION, "B[4] (paper Eq. 16: -2.4724)");
    alpha1 = Variable::real(&ANGULAR_ACCELERATION, Local, Continuous).derivative_of("omega1")
        .describe("arm angular acceleration, der(omega1)");
    alpha2 = Variable::real(&ANGULAR_ACCELERATION, Local, Continuous).derivative_of("omega2")
        .describe("pendulum angular acceleration, der(omega2)");
    // The rig's imperfections (module realism); all off at their start values.
    tau_dist = Variable::real(&TORQUE, Input, Continuous).start(0.0)
        .describe("disturbance torque on the pendulum joint (a tap)");
    u_applied = Variable::real(&VOLTAGE, Output, Continuous).depends_on(&["u"])
        .describe("voltage the amplifier applies: u limited to +-u_sat");
    theta1_meas = Variable::real(&ANGLE, Output, Continuous).depends_on(&["theta1"])
        .describe("arm encoder: theta1 plus noise, rounded to a multiple of 2 pi / encoder_counts");
    theta2_meas = Variable::real(&ANGLE, Output, Continuous).depends_on(&["theta2"])
        .describe("pendulum encoder: theta2 plus noise, rounded to a multiple of 2 pi / encoder_counts");
    tau_c1 = parameter(&TORQUE, 0.0).min(0.0)
        .describe("Coulomb friction of the arm joint, -tau_c1 tanh(omega1 / omega_c)");
    tau_c2 = parameter(&TORQUE, 0.0).min(0.0)
        .describe("Coulomb friction of the pendulum joint, -tau_c2 tanh(omega2 / omega_c)");
    omega_c = parameter(&ANGULAR_VELOCITY, DEFAULT_OMEGA_C)
        .describe("velocity scale of the Coulomb friction's regularization (stiction creep <= 0.55 omega_c at half the breakaway torque)");
    u_sat = parameter(&VOLTAGE, f64::INFINITY)
        .describe("amplifier limit: the applied voltage is u clipped to +-u_sat; INF (the default) means no limit");
    encoder_counts = Variable::integer(Parameter, Fixed).start_integer(0)
        .describe("encoder counts per revolution of both encoders; 0 (the default) means no quantization");
    noise_std_1 = parameter(&ANGLE, 0.0).min(0.0)
        .describe("standard deviation of the normal noise added to theta1_meas");
    noise_std_2 = parameter(&ANGLE, 0.0).min(0.0)
        .describe("standard deviation of the normal noise added to theta2_meas");
    noise_seed = Variable::integer(Parameter, Fixed).start_integer(0)
        .describe("seed of the measurement noise: the same seed gives the same noise");
    noise_period = parameter(&TIME, 1e-3)
        .describe("the noise is a new sample every noise_period from the start time, held in between, whatever the communication step");
    // The complete rigid-body model (appended, so the older value references stay).
    J2_long = physics::J2_LONG.variable();
    J2_cross = physics::J2_CROSS.variable();
}

impl From<Var> for usize {
    fn from(v: Var) -> usize {
        v.index()
    }
}

/// The connectors a tool shows (FMI 3.0 terminals): `state` joins the
/// controller's `state` by member name.
const TERMINALS: &[Terminal] = &[
    Terminal {
        name: "motor",
        description: "motor voltage in (the paper's e)",
        members: &[("u", "u")],
    },
    Terminal {
        name: "disturbance",
        description: "disturbance torque on the pendulum joint (a tap)",
        members: &[("tau_dist", "tau_dist")],
    },
    Terminal {
        name: "state",
        description: "angles and angular velocities [theta1, theta2, omega1, omega2]",
        members: &[
            ("theta1", "theta1"),
            ("theta2", "theta2"),
            ("omega1", "omega1"),
            ("omega2", "omega2"),
        ],
    },
    Terminal {
        name: "encoders",
        description: "the measured angles: what the encoders read",
        members: &[("theta1_meas", "theta1"), ("theta2_meas", "theta2")],
    },
    Terminal {
        name: "drive",
        description: "what the motor does: the applied voltage, the current, the torque",
        members: &[
            ("u_applied", "u_applied"),
            ("current", "current"),
            ("tau1", "tau1"),
        ],
    },
];

pub const INFO: ModelInfo = ModelInfo {
    model_name: "RotaryInvertedPendulum",
    model_identifier: "RotaryInvertedPendulum",
    description: "Rotary inverted pendulum (Furuta pendulum) driven by a DC motor, \
                  nonlinear Euler-Lagrange model (Kamarudin et al., IJIE 16(5), 2024)",
    version: env!("CARGO_PKG_VERSION"),
    variables: VARIABLES,
    default_experiment: DefaultExperiment {
        start_time: 0.0,
        stop_time: 10.0,
        tolerance: None,
        step_size: 1e-3,
    },
    capabilities: Capabilities {
        model_exchange: true,
        can_handle_variable_communication_step_size: true,
        can_get_and_set_fmu_state: true,
        can_serialize_fmu_state: true,
        provides_directional_derivative: true,
    },
    terminals: TERMINALS,
    documentation: include_str!("../documentation.html"),
};

/// Where the physical parameters sit in the table (checked at compile time).
const PARAMS: ParamRefs = ParamRefs::find(VARIABLES);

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

const A_VARS: [[Var; 4]; 4] = {
    use Var::*;
    [
        [A_1_1, A_1_2, A_1_3, A_1_4],
        [A_2_1, A_2_2, A_2_3, A_2_4],
        [A_3_1, A_3_2, A_3_3, A_3_4],
        [A_4_1, A_4_2, A_4_3, A_4_4],
    ]
};
const B_VARS: [Var; 4] = [Var::B_1, Var::B_2, Var::B_3, Var::B_4];
const STATE_VARS: [Var; 4] = [Var::theta1, Var::theta2, Var::omega1, Var::omega2];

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
        self.update(v, |_| true).map(|_| ())
    }

    fn calculate_some(&mut self, v: &mut Values, vrs: &[u32]) -> Result<bool, String> {
        self.update(v, |var| vrs.contains(&(var.index() as u32)))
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

    fn partials(
        &mut self,
        v: &Values,
        unknowns: &[usize],
        knowns: &[usize],
        jacobian: &mut [f64],
    ) -> Result<(), String> {
        let rhs_jacobian = self.jacobian(v.real(Var::u), v.real(Var::tau_dist));
        let columns = knowns
            .iter()
            .map(|&known| known_column(known))
            .collect::<Result<Vec<_>, _>>()?;
        for (i, &unknown) in unknowns.iter().enumerate() {
            let row = self.jacobian_row(unknown, &rhs_jacobian)?;
            for (j, &column) in columns.iter().enumerate() {
                jacobian[i * knowns.len() + j] = row[column];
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

    /// The calculated parameters A_i_j, B_i for the current parameters.
    /// Brings the outputs up to date: the state and the motor's always (they cost
    /// next to nothing), the energy, the encoder readings and the accelerations
    /// (one evaluation of the right-hand side) when `wanted` names one of them, or
    /// before the run starts. Says whether all of them are now current.
    fn update(&mut self, v: &mut Values, wanted: impl Fn(Var) -> bool) -> Result<bool, String> {
        if !self.initialized {
            // Before the run starts, outputs show the initial state for the current parameters.
            self.params = params(v);
            self.params.validate().map_err(|e| e.to_string())?;
            self.x = initial_state(v);
            self.linear_model = v
                .boolean(Var::linear)
                .then(|| self.params.linearize_upright());
            self.realism = Realism::from_values(v)?;
            self.write_linearization(v);
        }
        let every = !self.initialized;
        let u = self.realism.applied_voltage(v.real(Var::u));
        let p = &self.params;
        for (var, x) in STATE_VARS.iter().zip(self.x.iter()) {
            v.set_real(*var, *x);
        }
        v.set_real(Var::current, p.motor_current(self.x[2], u));
        v.set_real(Var::tau1, p.motor_torque(self.x[2], u));
        v.set_real(Var::u_applied, u);
        let mut all = true;
        if every || wanted(Var::energy) {
            v.set_real(Var::energy, p.energy(&self.x));
        } else {
            all = false;
        }
        if every || wanted(Var::theta1_meas) || wanted(Var::theta2_meas) {
            let sample = self.realism.noise_index(self.elapsed);
            v.set_real(Var::theta1_meas, self.realism.measure(self.x[0], 0, sample));
            v.set_real(Var::theta2_meas, self.realism.measure(self.x[1], 1, sample));
        } else {
            all = false;
        }
        if every || wanted(Var::alpha1) || wanted(Var::alpha2) {
            let dx = self.rhs(u, v.real(Var::tau_dist))(&self.x);
            v.set_real(Var::alpha1, dx[2]);
            v.set_real(Var::alpha2, dx[3]);
        } else {
            all = false;
        }
        Ok(all)
    }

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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_obeys_the_fmi_rules() {
        INFO.check().unwrap();
    }

    #[test]
    fn the_reference_shows_the_current_variable_table() {
        let reference = include_str!("../../docs/reference.md");
        model_description::doc::reference_table_is_current(reference, &INFO).unwrap();
    }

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
}
