//! The controller's variable table, declared once: its enumeration types, its
//! variables, its terminals and its model info, and the groups of variables the
//! model reads and writes together.

use super::*;

declare_enumeration! {
    /// What the controller does with u.
    pub enum Strategy;
    pub const STRATEGY = "Strategy", "What the controller does with u";
    Balance = 0, "balance", "state feedback about upright only (u = -K (x - x_ref))";
    SwingUp = 1, "swing_up", "energy-based swing-up, switching to the state feedback in the catch region";
}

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

/// The connectors a tool shows (FMI 3.0 terminals): `state` joins the
/// plant's `state` and `reference` the ArmReference's by member name.
pub(crate) const TERMINALS: &[Terminal] = &[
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
    // The paper's experiment: 10 s, sampled at 1 kHz.
    default_experiment: DefaultExperiment::to(10.0, 1e-3),
    capabilities: Capabilities {
        provides_directional_derivative: true,
        ..Capabilities::CO_SIMULATION
    },
    terminals: TERMINALS,
    documentation: include_str!("../documentation.html"),
};

pub(crate) const STATE: [Var; 4] = [Var::theta1, Var::theta2, Var::omega1, Var::omega2];
/// Never used: a controller with an MPC always has a move for its state.
pub(crate) const NO_MOVE: SampleMove = SampleMove {
    state: [0.0; 4],
    u: f64::NAN,
    status: 0,
    iterations: 0,
    solve_time: 0.0,
    failure: None,
};
pub(crate) const INPUTS: [Var; 5] = [
    Var::theta1,
    Var::theta2,
    Var::omega1,
    Var::omega2,
    Var::theta1_ref,
];
pub(crate) const K_VARS: [Var; 4] = [Var::K1, Var::K2, Var::K3, Var::K4];
pub(crate) const CL_RE: [Var; 4] = [Var::cl_re_1, Var::cl_re_2, Var::cl_re_3, Var::cl_re_4];
pub(crate) const CL_IM: [Var; 4] = [Var::cl_im_1, Var::cl_im_2, Var::cl_im_3, Var::cl_im_4];
pub(crate) const HAT: [Var; 4] = [
    Var::theta1_hat,
    Var::theta2_hat,
    Var::omega1_hat,
    Var::omega2_hat,
];
pub(crate) const L_VARS: [[Var; 2]; 4] = [
    [Var::L_1_1, Var::L_1_2],
    [Var::L_2_1, Var::L_2_2],
    [Var::L_3_1, Var::L_3_2],
    [Var::L_4_1, Var::L_4_2],
];

/// Where the design model's physical parameters sit in the table (checked at compile time).
pub(crate) const PARAMS: ParamRefs = ParamRefs::find(VARIABLES);
