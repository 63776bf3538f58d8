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

use design::{Design, DesignInput, Method, g, g_list};
use estimator::{
    ANGLE_VARIANCE, EstimatorState, INTEGRAL_GAIN, Kind, OutputFeedback, VOLTAGE_VARIANCE,
};
use fmu_core::{Experiment, Logger, Model, ModelError, StepError, Values};
use model_description::{
    Capabilities,
    Causality::{CalculatedParameter, Input, Output, Parameter},
    DefaultExperiment, EnumItem, EnumType, ModelInfo, Terminal,
    Variability::{Continuous, Discrete, Fixed},
    Variable, declare_variables,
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

pub const DESIGN_METHOD: EnumType = EnumType {
    name: "DesignMethod",
    description: "How the state-feedback gain K is chosen",
    items: &[
        EnumItem {
            name: "pole_placement",
            value: Method::PolePlacement as i32,
            description: "place the closed-loop poles at p1..p4 (Ackermann)",
        },
        EnumItem {
            name: "lqr",
            value: Method::Lqr as i32,
            description: "continuous-time LQR with Q = diag(q1..q4), R = r",
        },
        EnumItem {
            name: "dlqr",
            value: Method::Dlqr as i32,
            description: "discrete-time LQR of the zero-order-hold model sampled at sample_period",
        },
        EnumItem {
            name: "manual",
            value: Method::Manual as i32,
            description: "use manual_K1..manual_K4",
        },
        EnumItem {
            name: "mpc",
            value: Method::Mpc as i32,
            description: "model predictive control: a QP over horizon steps at every sample, |u| <= u_max, soft |theta1 - theta1_ref| <= theta1_max",
        },
    ],
};

pub const STRATEGY: EnumType = EnumType {
    name: "Strategy",
    description: "What the controller does with u",
    items: &[
        EnumItem {
            name: "balance",
            value: 0,
            description: "state feedback about upright only (u = -K (x - x_ref))",
        },
        EnumItem {
            name: "swing_up",
            value: 1,
            description: "energy-based swing-up, switching to the state feedback in the catch region",
        },
    ],
};

pub const ESTIMATOR_KIND: EnumType = EnumType {
    name: "Estimator",
    description: "Which state the control law is fed",
    items: &[
        EnumItem {
            name: "none",
            value: Kind::None as i32,
            description: "the four state inputs as given",
        },
        EnumItem {
            name: "derivative_filter",
            value: Kind::DerivativeFilter as i32,
            description: "measured angles, velocities by the filtered differentiator wc s/(s + wc)",
        },
        EnumItem {
            name: "observer",
            value: Kind::Observer as i32,
            description: "discrete Luenberger observer (current form) on the ZOH model",
        },
        EnumItem {
            name: "kalman",
            value: Kind::Kalman as i32,
            description: "steady-state discrete Kalman filter (current form): LQG",
        },
    ],
};

const fn estimate(ty: &'static model_description::RealType) -> Variable {
    Variable::real(ty, Output, Discrete).depends_on(&["theta1", "theta2", "omega1", "omega2"])
}

const fn parameter(ty: &'static model_description::RealType, start: f64) -> Variable {
    Variable::real(ty, Parameter, Fixed).start(start)
}

const fn state_input(ty: &'static model_description::RealType) -> Variable {
    Variable::real(ty, Input, Continuous).start(0.0)
}

const fn calculated(ty: &'static model_description::RealType) -> Variable {
    Variable::real(ty, CalculatedParameter, Fixed)
}

declare_variables! {
    /// Value references of the controller (= indices into [`VARIABLES`]).
    pub enum Var;
    theta1 = state_input(&ANGLE).describe("measured arm angle");
    theta2 = state_input(&ANGLE).describe("measured pendulum angle, 0 = upright");
    omega1 = state_input(&ANGULAR_VELOCITY).describe("measured arm angular velocity");
    omega2 = state_input(&ANGULAR_VELOCITY).describe("measured pendulum angular velocity");
    theta1_ref = state_input(&ANGLE).describe("arm angle set-point");
    u = Variable::real(&VOLTAGE, Output, Discrete)
        .depends_on(&["theta1", "theta2", "omega1", "omega2", "theta1_ref"])
        .describe("motor voltage -K (x - x_ref) (design = mpc: the MPC's first move), limited to +-u_max, held between samples");
    effort = Variable::real(&VOLTAGE_SQUARED_TIME, Output, Continuous)
        .describe("integral of u^2 dt since the start");
    cost = Variable::real(&DIMENSIONLESS, Output, Continuous)
        .describe("integral of (x - x_ref)' Q (x - x_ref) + r u^2 dt since the start (paper Eq. 20)");
    design = Variable::enumeration(&DESIGN_METHOD, Parameter, Fixed)
        .start_integer(Method::Dlqr as i32)
        .describe("design method of K");
    p1_re = parameter(&FREQUENCY, -2.0).describe("desired pole 1, real part");
    p2_re = parameter(&FREQUENCY, -2.0).describe("desired pole 2, real part");
    p3_re = parameter(&FREQUENCY, -5.0).describe("desired pole 3, real part");
    p4_re = parameter(&FREQUENCY, -5.0).describe("desired pole 4, real part");
    p1_im = parameter(&FREQUENCY, 1.0).describe("desired pole 1, imaginary part");
    p2_im = parameter(&FREQUENCY, -1.0).describe("desired pole 2, imaginary part");
    p3_im = parameter(&FREQUENCY, 3.0).describe("desired pole 3, imaginary part");
    p4_im = parameter(&FREQUENCY, -3.0).describe("desired pole 4, imaginary part");
    q1 = parameter(&DIMENSIONLESS, 100.0).describe("Q[1,1], weight of theta1");
    q2 = parameter(&DIMENSIONLESS, 20.0).describe("Q[2,2], weight of theta2");
    q3 = parameter(&DIMENSIONLESS, 10.0).describe("Q[3,3], weight of omega1");
    q4 = parameter(&DIMENSIONLESS, 1.0).describe("Q[4,4], weight of omega2");
    r = parameter(&DIMENSIONLESS, 1.0).describe("R, weight of u");
    sample_period = parameter(&TIME, 1e-3).describe("sample period Ts of the controller");
    m2 = physics::M2.design_variable();
    l1 = physics::L1.design_variable();
    c2 = physics::C2.design_variable();
    J1 = physics::J1.design_variable();
    J2 = physics::J2.design_variable();
    Rm = physics::RM.design_variable();
    Kb = physics::KB.design_variable();
    Kt = physics::KT.design_variable();
    g = physics::G.design_variable();
    b1 = physics::B1.design_variable();
    b2 = physics::B2.design_variable();
    manual_K1 = parameter(&ANGLE_GAIN, 0.0).describe("K[1] for design = manual");
    manual_K2 = parameter(&ANGLE_GAIN, 0.0).describe("K[2] for design = manual");
    manual_K3 = parameter(&ANGULAR_VELOCITY_GAIN, 0.0).describe("K[3] for design = manual");
    manual_K4 = parameter(&ANGULAR_VELOCITY_GAIN, 0.0).describe("K[4] for design = manual");
    u_max = parameter(&VOLTAGE, f64::INFINITY)
        .describe("symmetric voltage limit |u| <= u_max; INF (the default) means no limit");
    K1 = calculated(&ANGLE_GAIN).describe("gain in use, K[1], on theta1");
    K2 = calculated(&ANGLE_GAIN).describe("gain in use, K[2], on theta2");
    K3 = calculated(&ANGULAR_VELOCITY_GAIN).describe("gain in use, K[3], on omega1");
    K4 = calculated(&ANGULAR_VELOCITY_GAIN).describe("gain in use, K[4], on omega2");
    cl_re_1 = calculated(&FREQUENCY).describe("closed-loop pole 1 in the s-plane, real part");
    cl_re_2 = calculated(&FREQUENCY).describe("closed-loop pole 2, real part");
    cl_re_3 = calculated(&FREQUENCY).describe("closed-loop pole 3, real part");
    cl_re_4 = calculated(&FREQUENCY).describe("closed-loop pole 4, real part");
    cl_im_1 = calculated(&FREQUENCY).describe("closed-loop pole 1, imaginary part");
    cl_im_2 = calculated(&FREQUENCY).describe("closed-loop pole 2, imaginary part");
    cl_im_3 = calculated(&FREQUENCY).describe("closed-loop pole 3, imaginary part");
    cl_im_4 = calculated(&FREQUENCY).describe("closed-loop pole 4, imaginary part");
    ctrb_rank = Variable::integer(CalculatedParameter, Fixed)
        .describe("rank of the controllability matrix [B AB A^2B A^3B]");
    ctrb_cond = calculated(&DIMENSIONLESS)
        .describe("2-norm condition number of the controllability matrix");
    strategy = Variable::enumeration(&STRATEGY, Parameter, Fixed)
        .start_integer(0)
        .describe("balance (state feedback only) or swing_up (energy pumping, then the state feedback)");
    swing_energy_target = parameter(&ENERGY, 0.0)
        .describe("swing-up: pendulum energy to pump to, 1/2 (J2 + m2 c2^2) omega2^2 + m2 g c2 (cos theta2 - 1); 0 = upright rest");
    swing_gain = parameter(&ENERGY_GAIN, 20000.0)
        .describe("swing-up: arm acceleration per joule of energy error, k_E");
    swing_accel_max = parameter(&ANGULAR_ACCELERATION, 25.0)
        .describe("swing-up: limit of the pumping arm acceleration");
    swing_arm_stiffness = parameter(&RATE_SQUARED, 1.0)
        .describe("swing-up: arm acceleration per rad of theta1 (pulls the arm back to 0)");
    swing_arm_damping = parameter(&RATE, 3.0)
        .describe("swing-up: arm acceleration per rad/s of omega1 (limits the arm speed)");
    catch_angle = parameter(&ANGLE, 0.3490658503988659)
        .describe("swing-up: switch to balancing when |theta2 wrapped to (-pi, pi]| <= catch_angle (20 deg) ...");
    catch_rate = parameter(&ANGULAR_VELOCITY, 3.0)
        .describe("swing-up: ... and |omega2| <= catch_rate");
    release_angle = parameter(&ANGLE, 0.5235987755982988)
        .describe("swing-up: back to swing-up when |theta2 wrapped| > release_angle (30 deg, the hysteresis)");
    mode = Variable::integer(Output, Discrete)
        .depends_on(&["theta2", "omega2"])
        .describe("0 swing-up, 1 balancing (always 1 for strategy balance), held between samples");
    energy_error = Variable::real(&ENERGY, Output, Continuous)
        .depends_on(&["theta2", "omega2"])
        .describe("pendulum energy minus swing_energy_target");
    switch_time = Variable::real(&TIME, Output, Discrete)
        .depends_on(&["theta2", "omega2"])
        .describe("time of the last mode switch (the start time before any)");
    // Output feedback and integral action (module estimator); off at the start values.
    theta1_hat = estimate(&ANGLE).describe("arm angle the control law uses (estimate at the last sample)");
    theta2_hat = estimate(&ANGLE).describe("pendulum angle the control law uses");
    omega1_hat = estimate(&ANGULAR_VELOCITY).describe("arm angular velocity the control law uses");
    omega2_hat = estimate(&ANGULAR_VELOCITY).describe("pendulum angular velocity the control law uses");
    estimator = Variable::enumeration(&ESTIMATOR_KIND, Parameter, Fixed)
        .start_integer(Kind::None as i32)
        .describe("state estimator; with anything but none only the angle inputs are used");
    filter_cutoff = parameter(&FREQUENCY, 50.0)
        .describe("cutoff wc (rad/s) of the derivative filter wc s/(s + wc), pole exp(-wc Ts)");
    observer_speed = parameter(&DIMENSIONLESS, 5.0)
        .describe("observer poles: this factor times the controller's closed-loop poles (s-plane)");
    kalman_qw = parameter(&VOLTAGE_VARIANCE, 1.0)
        .describe("Kalman filter: variance per sample of the process noise entering like u");
    kalman_r1 = parameter(&ANGLE_VARIANCE, 1e-6)
        .describe("Kalman filter: variance of the theta1 measurement noise");
    kalman_r2 = parameter(&ANGLE_VARIANCE, 1e-6)
        .describe("Kalman filter: variance of the theta2 measurement noise");
    theta1_hat_0 = parameter(&ANGLE, 0.0).describe("observer/Kalman: predicted theta1 at the first sample");
    theta2_hat_0 = parameter(&ANGLE, 0.0).describe("observer/Kalman: predicted theta2 at the first sample");
    omega1_hat_0 = parameter(&ANGULAR_VELOCITY, 0.0)
        .describe("observer/Kalman: predicted omega1 at the first sample");
    omega2_hat_0 = parameter(&ANGULAR_VELOCITY, 0.0)
        .describe("observer/Kalman: predicted omega2 at the first sample");
    integral_action = Variable::boolean(Parameter, Fixed).start_boolean(false)
        .describe("integral action on the arm angle: LQI of the ZOH model with the arm error's integral (design = dlqr)");
    q_i = parameter(&DIMENSIONLESS, 10.0).describe("LQI weight of the arm error's integral");
    anti_windup = Variable::boolean(Parameter, Fixed).start_boolean(true)
        .describe("stop integrating while u is at +-u_max and integrating would push it further (conditional integration)");
    K_i = calculated(&INTEGRAL_GAIN).describe("integral gain in use, u = -K (x - x_ref) - K_i z");
    L_1_1 = calculated(&DIMENSIONLESS).describe("predictor gain Lp[1,1] of the observer/Kalman filter (eig(Ad - Lp C) are its poles)");
    L_1_2 = calculated(&DIMENSIONLESS).describe("Lp[1,2]");
    L_2_1 = calculated(&DIMENSIONLESS).describe("Lp[2,1]");
    L_2_2 = calculated(&DIMENSIONLESS).describe("Lp[2,2]");
    L_3_1 = calculated(&RATE).describe("Lp[3,1]");
    L_3_2 = calculated(&RATE).describe("Lp[3,2]");
    L_4_1 = calculated(&RATE).describe("Lp[4,1]");
    L_4_2 = calculated(&RATE).describe("Lp[4,2]");
    // The complete rigid-body model (appended, so the older value references stay).
    J2_long = physics::J2_LONG.design_variable();
    J2_cross = physics::J2_CROSS.design_variable();
    // Model predictive control, design = mpc (appended).
    horizon = Variable::integer(Parameter, Fixed).start_integer(20)
        .describe("MPC: prediction steps N of the horizon (1 to 1000)");
    mpc_block = Variable::integer(Parameter, Fixed).start_integer(1)
        .describe("MPC: controller samples per prediction step; the model is sampled at mpc_block * sample_period");
    theta1_max = parameter(&ANGLE, f64::INFINITY)
        .describe("MPC: soft bound |theta1 - theta1_ref| <= theta1_max on the predicted arm; INF (the default) for none");
    slack_penalty = parameter(&DIMENSIONLESS, 1e4)
        .describe("MPC: a predicted violation s (rad) of theta1_max costs slack_penalty (s + s^2) per step");
    qp_max_iterations = Variable::integer(Parameter, Fixed).start_integer(100)
        .describe("MPC: interior-point iterations per sample; a QP not solved in them falls back to the DLQR move limited to +-u_max");
    qp_status = Variable::integer(Output, Discrete)
        .depends_on(&["theta1", "theta2", "omega1", "omega2", "theta1_ref"])
        .describe("MPC: how the last sample's move was found: 0 no MPC move, 1 unconstrained (the DLQR move keeps every bound, no QP), 2 QP solved, 3 fallback (QP not solved: the DLQR move limited to +-u_max, warning logged); held between samples");
    qp_iterations = Variable::integer(Output, Discrete)
        .depends_on(&["theta1", "theta2", "omega1", "omega2", "theta1_ref"])
        .describe("MPC: interior-point iterations of the last sample's QP (0 without a QP)");
    qp_solve_time = Variable::real(&TIME, Output, Discrete)
        .depends_on(&["theta1", "theta2", "omega1", "omega2", "theta1_ref"])
        .describe("MPC: wall-clock time the last sample's move took, measured in the FMU");
}

impl From<Var> for usize {
    fn from(v: Var) -> usize {
        v.index()
    }
}

/// The connectors a tool shows (FMI 3.0 terminals): `state` joins the
/// plant's `state` and `reference` the ArmReference's by member name.
const TERMINALS: &[Terminal] = &[
    Terminal {
        name: "state",
        description: "the measured state [theta1, theta2, omega1, omega2]",
        members: &[
            ("theta1", "theta1"),
            ("theta2", "theta2"),
            ("omega1", "omega1"),
            ("omega2", "omega2"),
        ],
    },
    Terminal {
        name: "reference",
        description: "the arm angle set-point",
        members: &[("theta1_ref", "theta1_ref")],
    },
    Terminal {
        name: "motor",
        description: "motor voltage out",
        members: &[("u", "u")],
    },
    Terminal {
        name: "estimate",
        description: "the state the control law uses (the estimate with output feedback)",
        members: &[
            ("theta1_hat", "theta1"),
            ("theta2_hat", "theta2"),
            ("omega1_hat", "omega1"),
            ("omega2_hat", "omega2"),
        ],
    },
];

pub const INFO: ModelInfo = ModelInfo {
    model_name: "StateFeedbackController",
    model_identifier: "StateFeedbackController",
    description: "Sampled full state feedback u = -K (x - x_ref) for the rotary inverted pendulum, \
                  K by pole placement, continuous LQR or discrete LQR, computed at initialization, \
                  or model predictive control with the voltage limit as a constraint",
    version: env!("CARGO_PKG_VERSION"),
    variables: VARIABLES,
    default_experiment: DefaultExperiment {
        start_time: 0.0,
        stop_time: 10.0,
        tolerance: None,
        step_size: 1e-3,
    },
    capabilities: Capabilities {
        model_exchange: false,
        can_handle_variable_communication_step_size: true,
        can_get_and_set_fmu_state: true,
        can_serialize_fmu_state: true,
        provides_directional_derivative: true,
    },
    terminals: TERMINALS,
    documentation: include_str!("../documentation.html"),
};

const STATE: [Var; 4] = [Var::theta1, Var::theta2, Var::omega1, Var::omega2];
/// Never used: a controller with an MPC always has a move for its state.
const NO_MOVE: SampleMove = SampleMove {
    state: [0.0; 4],
    u: f64::NAN,
    status: 0,
    iterations: 0,
    solve_time: 0.0,
    failure: None,
};
const INPUTS: [Var; 5] = [
    Var::theta1,
    Var::theta2,
    Var::omega1,
    Var::omega2,
    Var::theta1_ref,
];
const K_VARS: [Var; 4] = [Var::K1, Var::K2, Var::K3, Var::K4];
const CL_RE: [Var; 4] = [Var::cl_re_1, Var::cl_re_2, Var::cl_re_3, Var::cl_re_4];
const CL_IM: [Var; 4] = [Var::cl_im_1, Var::cl_im_2, Var::cl_im_3, Var::cl_im_4];
const HAT: [Var; 4] = [
    Var::theta1_hat,
    Var::theta2_hat,
    Var::omega1_hat,
    Var::omega2_hat,
];
const L_VARS: [[Var; 2]; 4] = [
    [Var::L_1_1, Var::L_1_2],
    [Var::L_2_1, Var::L_2_2],
    [Var::L_3_1, Var::L_3_2],
    [Var::L_4_1, Var::L_4_2],
];

/// Where the design model's physical parameters sit in the table (checked at compile time).
const PARAMS: ParamRefs = ParamRefs::find(VARIABLES);

/// The design parameters as [`design::design`] takes them.
pub fn design_input(v: &Values) -> Result<DesignInput, String> {
    let method = Method::from_value(v.integer(Var::design)).ok_or_else(|| {
        format!(
            "parameter design = {} is not a design method",
            v.integer(Var::design)
        )
    })?;
    let pole = |re: Var, im: Var| Complex::new(v.real(re), v.real(im));
    Ok(DesignInput {
        method,
        poles: [
            pole(Var::p1_re, Var::p1_im),
            pole(Var::p2_re, Var::p2_im),
            pole(Var::p3_re, Var::p3_im),
            pole(Var::p4_re, Var::p4_im),
        ],
        q: [
            v.real(Var::q1),
            v.real(Var::q2),
            v.real(Var::q3),
            v.real(Var::q4),
        ],
        r: v.real(Var::r),
        sample_period: v.real(Var::sample_period),
        plant: PARAMS.params(v),
        manual_k: [
            v.real(Var::manual_K1),
            v.real(Var::manual_K2),
            v.real(Var::manual_K3),
            v.real(Var::manual_K4),
        ],
        mpc_block: v.integer(Var::mpc_block),
    })
}

/// The swing-up parameters (with the design model of [`design_input`]).
pub fn swing_up_input(v: &Values, plant: Params) -> SwingUp {
    SwingUp {
        energy_target: v.real(Var::swing_energy_target),
        gain: v.real(Var::swing_gain),
        accel_max: v.real(Var::swing_accel_max),
        arm_stiffness: v.real(Var::swing_arm_stiffness),
        arm_damping: v.real(Var::swing_arm_damping),
        catch_angle: v.real(Var::catch_angle),
        catch_rate: v.real(Var::catch_rate),
        release_angle: v.real(Var::release_angle),
        plant,
    }
}

/// Whether the parameter strategy is swing_up (anything but 0 and 1 is refused).
fn swing_up_strategy(v: &Values) -> Result<bool, String> {
    match v.integer(Var::strategy) {
        0 => Ok(false),
        1 => Ok(true),
        other => Err(format!("parameter strategy = {other} is not a strategy")),
    }
}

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
    fn is_sample_instant(&self) -> bool {
        self.sample_at_communication_points
            || (self.time - self.sample_time(self.next_sample)).abs() <= self.sample_slack()
    }

    /// Sample instant `k`, as the time since the start.
    fn sample_time(&self, k: u64) -> f64 {
        k as f64 * self.sample_period
    }

    /// How far a communication point may be from a sample instant and still
    /// count as one (masters compute time as sums or products of step sizes).
    fn sample_slack(&self) -> f64 {
        1e-6 * self.sample_period
    }

    /// The sample counter a run leaves: none before the run; while sampling on the grid, the
    /// next sample instant not in the past and the last one taken not in the future.
    fn check_sample_counter(&self) -> Result<(), String> {
        let (k, t, slack) = (self.next_sample, self.time, self.sample_slack());
        let wrong = |why: &str| {
            Err(format!(
                "the sample counter {k} does not fit the time {} since the start (sample_period                  {}): {why}",
                g(t),
                g(self.sample_period)
            ))
        };
        if !self.initialized {
            return if k == 0 && t == 0.0 {
                Ok(())
            } else {
                wrong("before the run both are 0")
            };
        }
        if self.sample_at_communication_points {
            return Ok(());
        }
        if self.sample_time(k) < t - slack {
            return wrong("the next sample instant is in the past");
        }
        if k > 0 && self.sample_time(k - 1) > t + slack {
            return wrong("the last sample taken is in the future");
        }
        Ok(())
    }

    /// The MPC's record in a restored state: a move the controller computes for its state,
    /// and held QP outputs a sample can leave.
    fn check_mpc_record(&mut self) -> Result<(), String> {
        let (status, iterations, time) = self.held_qp;
        if !(mpc::NONE..=mpc::FALLBACK).contains(&status)
            || iterations < 0
            || !(time.is_finite() && time >= 0.0)
            || (self.mpc.is_none() && (status, iterations, time) != (mpc::NONE, 0, 0.0))
        {
            return Err(format!(
                "qp_status, qp_iterations, qp_solve_time = {status}, {iterations}, {} in the \
                 state are not values a sample leaves{}",
                g(time),
                if self.mpc.is_none() {
                    " without MPC"
                } else {
                    ""
                }
            ));
        }
        match (&mut self.mpc, &self.last_move) {
            (Some(mpc), Some(stored)) => mpc::is_reproduced(mpc, stored),
            (None, Some(_)) => Err("an MPC move in the state, but design is not mpc".into()),
            _ => Ok(()),
        }
    }

    /// `(x - x_ref)` of the inputs; with swing-up, about the nearest upright.
    fn error(&self, v: &Values) -> [f64; 4] {
        let mut e = STATE.map(|s| v.real(s));
        e[0] -= v.real(Var::theta1_ref);
        if self.swing_up {
            e[1] = wrap_angle(e[1]);
        }
        e
    }

    /// The mode for the inputs at this sample instant.
    fn sampled_mode(&self, v: &Values) -> Mode {
        if self.swing_up {
            self.law
                .next_mode(self.mode, v.real(Var::theta2), v.real(Var::omega2))
        } else {
            Mode::Balance
        }
    }

    /// u at a sample instant: the swing-up law, the MPC or the state feedback, limited.
    fn sampled_u(&mut self, v: &Values, mode: Mode) -> f64 {
        if self.swing_up && mode == Mode::SwingUp {
            let u = self.law.voltage(STATE.map(|s| v.real(s)));
            u.clamp(-self.u_max, self.u_max)
        } else if self.mpc.is_some() && self.initialized {
            self.mpc_move(v).u
        } else {
            self.control_law(v)
        }
    }

    /// The state the control law acts on: `x_hat - x_ref` (or `x - x_ref`).
    fn law_error(&self, v: &Values) -> [f64; 4] {
        match (&self.output_feedback, self.initialized) {
            (Some(of), true) => {
                let mut e = of
                    .estimator
                    .estimate(&self.estimator_state, STATE.map(|s| v.real(s)));
                e[0] -= v.real(Var::theta1_ref);
                e
            }
            _ => self.error(v),
        }
    }

    /// The MPC move for the inputs at this sample, computed once per state.
    fn mpc_move(&mut self, v: &Values) -> &SampleMove {
        let e = self.law_error(v);
        let known = self.last_move.as_ref().is_some_and(|m| m.is_for(&e));
        if !known && let Some(mpc) = self.mpc.as_mut() {
            self.last_move = Some(mpc::solve(mpc, e));
        }
        self.last_move.as_ref().unwrap_or(&NO_MOVE)
    }

    fn initial_mode(&self) -> Mode {
        if self.swing_up {
            Mode::SwingUp
        } else {
            Mode::Balance
        }
    }

    /// The estimate and the unclipped and clipped voltage at a sample, with output feedback.
    fn output_feedback_law(&self, of: &OutputFeedback, v: &Values) -> ([f64; 4], f64, f64) {
        let x = of
            .estimator
            .estimate(&self.estimator_state, STATE.map(|s| v.real(s)));
        let mut e = x;
        e[0] -= v.real(Var::theta1_ref);
        let (k, ki) = of.integral.map_or((self.k, 0.0), |i| (i.k, i.ki));
        let raw = -k.iter().zip(e).map(|(k, e)| k * e).sum::<f64>() - ki * self.integral;
        (x, raw, raw.clamp(-self.u_max, self.u_max))
    }

    /// Takes the sample at the start of a step: the estimator and the integral advance.
    fn take_sample(&mut self, v: &Values, u: f64) {
        let Some(of) = self.output_feedback else {
            self.held_estimate = STATE.map(|s| v.real(s));
            return;
        };
        let (x, raw, _) = self.output_feedback_law(&of, v);
        if let Some(integral) = of.integral {
            let error = x[0] - v.real(Var::theta1_ref);
            // Conditional integration: not while u is clipped and the integral would
            // push it further into the limit.
            let winding = raw.abs() > self.u_max && raw * (-integral.ki * error) > 0.0;
            if !(integral.anti_windup && winding) {
                self.integral += self.sample_period * error;
            }
        }
        of.estimator.advance(&mut self.estimator_state, x, u);
        self.held_estimate = x;
    }

    fn control_law(&self, v: &Values) -> f64 {
        if let (Some(of), true) = (&self.output_feedback, self.initialized) {
            return self.output_feedback_law(of, v).2;
        }
        let e = self.error(v);
        let u: f64 = -self.k.iter().zip(e).map(|(k, e)| k * e).sum::<f64>();
        // An invalid limit (<= 0) is only possible before initialization, which rejects it.
        if self.u_max > 0.0 {
            u.clamp(-self.u_max, self.u_max)
        } else {
            u
        }
    }

    /// Designs the output feedback for the parameters and shows its gains.
    fn apply_output_feedback(
        &mut self,
        input: &DesignInput,
        d: &Design,
        v: &mut Values,
    ) -> Result<(), String> {
        self.output_feedback = estimator::design_from(v, input, d)?;
        let of = self.output_feedback;
        let lp = of.map(|o| o.estimator.lp);
        for (i, row) in L_VARS.iter().enumerate() {
            for (j, var) in row.iter().enumerate() {
                v.set_real(*var, lp.map_or(0.0, |l| l[(i, j)]));
            }
        }
        let integral = of.and_then(|o| o.integral);
        v.set_real(Var::K_i, integral.map_or(0.0, |i| i.ki));
        if let Some(i) = integral {
            for (var, k) in K_VARS.iter().zip(i.k) {
                v.set_real(*var, k);
            }
        }
        Ok(())
    }

    fn apply(&mut self, d: &Design, v: &mut Values) {
        self.k = d.k;
        for i in 0..4 {
            v.set_real(K_VARS[i], d.k[i]);
            v.set_real(CL_RE[i], d.closed_loop_poles[i].re);
            v.set_real(CL_IM[i], d.closed_loop_poles[i].im);
        }
        v.set_integer(Var::ctrb_rank, d.controllability_rank as i32);
        v.set_real(Var::ctrb_cond, d.controllability_condition);
    }
}

/// The parameters whose value alone makes the exit of initialization fail, as `name = value`:
/// each numeric parameter set away from its start value for which that start value makes it
/// pass. (The enumerations and Booleans that choose the design, the estimator and the strategy
/// are not blamed: they choose what is computed.)
fn blamed_parameters(given: &Values, experiment: &Experiment) -> Vec<String> {
    let start = Values::start(VARIABLES);
    VARIABLES
        .iter()
        .enumerate()
        .filter(|(i, var)| {
            var.causality == Parameter
                && matches!(
                    var.kind,
                    model_description::Kind::Real { .. } | model_description::Kind::Integer { .. }
                )
                && given.get(*i) != start.get(*i)
        })
        .filter(|(i, _)| {
            let mut trial = given.clone();
            trial.set(*i, start.get(*i));
            let log = Logger::new(Box::new(fmu_core::NoSink), false);
            Controller::new(&trial)
                .initialize(&mut trial, experiment, &log)
                .is_ok()
        })
        .map(|(i, var)| match given.get(i) {
            fmu_core::Value::Float64(x) => format!("{} = {}", var.name, g(x)),
            fmu_core::Value::Int32(n) => format!("{} = {n}", var.name),
            other => format!("{} = {other:?}", var.name),
        })
        .collect()
}

/// A refusal of the exit of initialization, with the parameter(s) at fault named where the
/// message does not name them already.
fn with_the_cause(message: String, given: &Values, experiment: &Experiment) -> String {
    let blamed = blamed_parameters(given, experiment);
    let named = blamed.iter().any(|b| {
        let name = b.split(" = ").next().unwrap_or(b);
        message.contains(&format!("{name} = "))
    });
    match blamed.len() {
        0 => message,
        _ if named => message,
        1 => format!(
            "{message}; the cause is parameter {} (with its start value the initialization \
             succeeds)",
            blamed[0]
        ),
        _ => format!(
            "{message}; the cause is one of the parameters {} (with the start value of any one \
             of them the initialization succeeds)",
            blamed.join(", ")
        ),
    }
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
    fn partials(
        &mut self,
        v: &Values,
        unknowns: &[usize],
        knowns: &[usize],
        jacobian: &mut [f64],
    ) -> Result<(), String> {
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
        let columns = knowns
            .iter()
            .map(|&known| column(known))
            .collect::<Result<Vec<_>, _>>()?;
        for (i, &unknown) in unknowns.iter().enumerate() {
            let row = &mut jacobian[i * knowns.len()..(i + 1) * knowns.len()];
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
}
