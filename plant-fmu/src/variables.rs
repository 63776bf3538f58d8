//! The plant's variable table, declared once: its variables, its terminals and
//! its model info, and the groups of variables the model reads and writes
//! together.

use super::*;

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

/// The connectors a tool shows (FMI 3.0 terminals): `state` joins the
/// controller's `state` by member name.
pub(crate) const TERMINALS: &[Terminal] = &[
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
    // The paper's experiment: 10 s, sampled at 1 kHz.
    default_experiment: DefaultExperiment::to(10.0, 1e-3),
    capabilities: Capabilities {
        model_exchange: true,
        provides_directional_derivative: true,
        ..Capabilities::CO_SIMULATION
    },
    terminals: TERMINALS,
    documentation: include_str!("../documentation.html"),
};

/// Where the physical parameters sit in the table (checked at compile time).
pub(crate) const PARAMS: ParamRefs = ParamRefs::find(VARIABLES);

pub(crate) const A_VARS: [[Var; 4]; 4] = {
    use Var::*;
    [
        [A_1_1, A_1_2, A_1_3, A_1_4],
        [A_2_1, A_2_2, A_2_3, A_2_4],
        [A_3_1, A_3_2, A_3_3, A_3_4],
        [A_4_1, A_4_2, A_4_3, A_4_4],
    ]
};
pub(crate) const B_VARS: [Var; 4] = [Var::B_1, Var::B_2, Var::B_3, Var::B_4];
pub(crate) const STATE_VARS: [Var; 4] = [Var::theta1, Var::theta2, Var::omega1, Var::omega2];
