//! Physics of the rotary inverted pendulum (Furuta pendulum).
//!
//! This crate is the one implementation of the equations of motion: the plant FMU integrates
//! [`Params::derivatives`] and the controller FMU linearizes it with
//! [`Params::linearize_upright`] (and [`Params::jacobian`] for directional derivatives).
//! It knows nothing about FMI and never allocates.
//!
//! # Conventions
//!
//! State `x = [theta1, theta2, omega1, omega2]` (SI units throughout):
//!
//! - `theta1`: arm angle (rad);
//! - `theta2`: pendulum angle (rad), `0` = upright, `pi` = hanging down. Angles are never
//!   wrapped: `theta2` runs on through `2 pi` when the pendulum swings over;
//! - `omega1 = d(theta1)/dt`, `omega2 = d(theta2)/dt` (rad/s).
//!
//! The input `u` is the motor voltage (V). Matrices are indexed from 0 in code
//! (`a[(2, 1)]`); docs/model.md (and the FMU variable names such as `A_3_2`) count
//! from 1, so its `A[3,2]` is `a[(2, 1)]` here.
//!
//! # Equations
//!
//! Euler-Lagrange with kinetic energy `T = 1/2 qdot' M(q) qdot`, `q = [theta1, theta2]`,
//! and potential energy `V = m2 g c2 cos(theta2)`. The pendulum is a rigid body with
//! principal moments of inertia about its centre of mass `J2` (about the swing axis),
//! `J2_long` (about its long axis) and `J2_cross` (about the axis perpendicular to both);
//! the arm's rotation `omega1` spins it by `omega1 cos(theta2)` about the long axis and by
//! `omega1 sin(theta2)` about the cross axis (Cazzolato and Prime, 2011). With
//! `a = m2 c2^2 + J2_cross - J2_long`:
//!
//! ```text
//! M(q) = [ J1 + m2 l1^2 + J2_long + a sin^2(theta2)    m2 l1 c2 cos(theta2) ]
//!        [ m2 l1 c2 cos(theta2)                        J2 + m2 c2^2         ]
//! ```
//!
//! `J2_long = J2_cross = 0` (the defaults) is the paper's model, which treats the pendulum
//! as having no inertia about the vertical when it tilts.
//!
//! Motor (armature inductance neglected):
//!
//! ```text
//! current i = (u - Kb omega1) / Rm
//! tau1      = Kt i = (Kt/Rm) u - (Kb Kt/Rm) omega1
//! ```
//!
//! With `s = sin(theta2)`, `c = cos(theta2)`:
//!
//! ```text
//! r1 = tau1 - b1 omega1 - 2 a s c omega1 omega2 + m2 l1 c2 s omega2^2
//! r2 = a s c omega1^2 + m2 g c2 s - b2 omega2
//! D  = M11 M22 - M12^2          (> 0 for every theta2)
//! d(omega1)/dt = ( M22 r1 - M12 r2) / D
//! d(omega2)/dt = (-M12 r1 + M11 r2) / D
//! ```
//!
//! `D` is evaluated in the algebraically identical, cancellation-free form
//! `D = J1 J2 + J1 m2 c2^2 + m2 l1^2 J2 + J2_long (J2 + m2 c2^2) + s^2 (a (J2 + m2 c2^2) + (m2 l1 c2)^2)`.
//! `D` is linear in `s^2`, positive at `s^2 = 0` and equal to
//! `(J1 + m2 l1^2 + m2 c2^2 + J2_cross) (J2 + m2 c2^2)` at `s^2 = 1`, so `D > 0` for every
//! `theta2` whenever `J1, J2 > 0` (even where `a < 0`).
//!
//! The mechanical energy `E = T + V` obeys `dE/dt = tau1 omega1 - b1 omega1^2 - b2 omega2^2`;
//! with `Kb = 0`, `b1 = b2 = 0` and `u = 0` it is conserved exactly.
//!
//! # Linearization about upright rest
//!
//! With `P1 = J1 + m2 l1^2 + J2_long`, `P3 = m2 l1 c2`, `P4 = J2 + m2 c2^2`, `P6 = m2 g c2`,
//! `P7 = Kb Kt / Rm`, `P8 = Kt / Rm`, `Delta = P1 P4 - P3^2`:
//!
//! ```text
//! A = [ 0   0              1                      0              ]   B = [ 0            ]
//!     [ 0   0              0                      1              ]       [ 0            ]
//!     [ 0  -P3 P6/Delta   -P4 (P7 + b1)/Delta     P3 b2/Delta    ]       [  P4 P8/Delta ]
//!     [ 0   P1 P6/Delta    P3 (P7 + b1)/Delta    -P1 b2/Delta    ]       [ -P3 P8/Delta ]
//! ```
//!
//! (the friction terms enter "through M^-1", as the Jacobian gives; with `b1 = b2 = 0`
//! this is exactly docs/model.md section 4). `J2_cross` does not enter it (it multiplies
//! `sin^2(theta2)`); `J2_long` does, through `P1`: upright, the arm spins the pendulum about
//! its long axis.

pub mod realism;

use core::fmt;

use nalgebra::{SMatrix, SVector};

pub use realism::Coulomb;

/// State `[theta1, theta2, omega1, omega2]` (rad, rad, rad/s, rad/s).
pub type State = SVector<f64, 4>;
/// A 4-vector (the input matrix `B` of the linearization, a column of the Jacobian).
pub type Vector4 = SVector<f64, 4>;
/// A 4x4 matrix (the state matrix `A` of the linearization, the Jacobian `df/dx`).
pub type Matrix4 = SMatrix<f64, 4, 4>;
/// The 2x2 mass matrix `M(theta2)`.
pub type Matrix2 = SMatrix<f64, 2, 2>;

/// The physical parameters that enter the equations of motion.
///
/// The field names are lower case; the FMU variable names, [`Params::NAMES`] (as used in
/// [`ParamError::name`]), are `l1`, `J1`, `m2`, `c2`, `J2`, `Rm`, `Kb`, `Kt`, `g`, `b1`,
/// `b2`, `J2_long`, `J2_cross`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Params {
    /// Arm length, from the motor axis to the pendulum joint (m). FMU name `l1`.
    pub l1: f64,
    /// Arm moment of inertia about the motor axis (kg.m^2). FMU name `J1`.
    pub j1: f64,
    /// Pendulum mass (kg). FMU name `m2`.
    pub m2: f64,
    /// Distance from the pendulum joint to the pendulum's centre of mass (m). FMU name `c2`.
    pub c2: f64,
    /// Pendulum moment of inertia about its centre of mass (kg.m^2). FMU name `J2`.
    pub j2: f64,
    /// Motor armature resistance (Ohm). FMU name `Rm`.
    pub rm: f64,
    /// Motor back-emf constant (V.s/rad). FMU name `Kb`.
    pub kb: f64,
    /// Motor torque constant (N.m/A). FMU name `Kt`.
    pub kt: f64,
    /// Gravitational acceleration (m/s^2). FMU name `g`.
    pub g: f64,
    /// Viscous friction of the arm joint (N.m.s/rad). FMU name `b1`.
    pub b1: f64,
    /// Viscous friction of the pendulum joint (N.m.s/rad). FMU name `b2`.
    pub b2: f64,
    /// Pendulum moment of inertia about its centre of mass, about its own long axis
    /// (kg.m^2). FMU name `J2_long`; 0 in the paper's model.
    pub j2_long: f64,
    /// Pendulum moment of inertia about its centre of mass, about the axis perpendicular to
    /// its long axis and to the swing axis (kg.m^2). FMU name `J2_cross`; 0 in the paper's
    /// model.
    pub j2_cross: f64,
}

/// A parameter that [`Params::validate`] rejected.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamError {
    /// The FMU variable name of the parameter: one of `l1`, `J1`, `m2`, `c2`, `J2`, `Rm`,
    /// `Kb`, `Kt`, `g`, `b1`, `b2`, `J2_long`, `J2_cross`.
    pub name: &'static str,
    /// The rejected value.
    pub value: f64,
    /// Why it was rejected, in words (e.g. "must be positive").
    pub reason: String,
}

impl fmt::Display for ParamError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "parameter {} = {} is invalid: {}",
            self.name, self.value, self.reason
        )
    }
}

impl std::error::Error for ParamError {}

/// The combinations of parameters that appear in the equations (see the crate docs).
#[derive(Clone, Copy)]
struct Coeffs {
    /// `J1 + m2 l1^2 + J2_long`
    p1: f64,
    /// `m2 l1 c2`
    p3: f64,
    /// `J2 + m2 c2^2`
    p4: f64,
    /// `m2 g c2`
    p6: f64,
    /// `Kb Kt / Rm`
    p7: f64,
    /// `Kt / Rm`
    p8: f64,
    /// `m2 c2^2 + J2_cross - J2_long`: the coefficient of `sin^2(theta2)` in `M11`.
    a: f64,
    /// `D(0) = P1 P4 - P3^2`, computed without cancellation.
    delta: f64,
    /// `D(theta2) = delta + q sin^2(theta2)` with `q = a P4 + P3^2`.
    q: f64,
}

/// `M(theta2)`, `D(theta2)`, `r1`, `r2` at one state and input.
#[derive(Clone, Copy)]
struct Terms {
    s: f64,
    c: f64,
    m11: f64,
    m12: f64,
    m22: f64,
    d: f64,
    r1: f64,
    r2: f64,
}

impl Terms {
    /// dx/dt: the velocities, and the accelerations from M(theta2) alpha = r.
    fn state_derivative(&self, x: &State) -> State {
        let inv_d = 1.0 / self.d;
        State::new(
            x[2],
            x[3],
            (self.m22 * self.r1 - self.m12 * self.r2) * inv_d,
            (self.m11 * self.r2 - self.m12 * self.r1) * inv_d,
        )
    }
}

/// How a parameter must be bounded.
#[derive(Clone, Copy)]
enum Rule {
    Positive,
    NonNegative,
}

/// How [`Params::validate`] bounds each parameter, in field order.
const RULES: [Rule; 13] = {
    use Rule::{NonNegative as N, Positive as P};
    // l1 J1 m2 c2 J2 Rm Kb Kt g  b1 b2 J2_long J2_cross
    [P, P, P, N, P, P, N, N, N, N, N, N, N]
};

impl Params {
    /// The FMU variable names of the parameters, in field order (that of
    /// [`Params::to_array`]).
    pub const NAMES: [&'static str; 13] = [
        "l1", "J1", "m2", "c2", "J2", "Rm", "Kb", "Kt", "g", "b1", "b2", "J2_long", "J2_cross",
    ];

    /// The values in field order, as named by [`Params::NAMES`].
    pub const fn to_array(&self) -> [f64; 13] {
        [
            self.l1,
            self.j1,
            self.m2,
            self.c2,
            self.j2,
            self.rm,
            self.kb,
            self.kt,
            self.g,
            self.b1,
            self.b2,
            self.j2_long,
            self.j2_cross,
        ]
    }

    /// The parameters from their values in field order ([`Params::to_array`]'s inverse).
    pub const fn from_array(values: [f64; 13]) -> Params {
        let [l1, j1, m2, c2, j2, rm, kb, kt, g, b1, b2, j2_long, j2_cross] = values;
        Params {
            l1,
            j1,
            m2,
            c2,
            j2,
            rm,
            kb,
            kt,
            g,
            b1,
            b2,
            j2_long,
            j2_cross,
        }
    }

    /// The values of the paper's Table 2 (with `g = 9.8` and no friction).
    pub const PAPER: Params = Params {
        l1: 0.16,
        j1: 0.00215058,
        m2: 0.022,
        c2: 0.08,
        j2: 0.00018773,
        rm: 2.5604,
        kb: 0.01826,
        kt: 0.01826,
        g: 9.8,
        b1: 0.0,
        b2: 0.0,
        j2_long: 0.0,
        j2_cross: 0.0,
    };

    /// Checks that the parameters describe a physical pendulum.
    ///
    /// All must be finite; `l1`, `J1`, `J2`, `m2`, `Rm` must be positive; `c2`, `Kb`, `Kt`,
    /// `g`, `b1`, `b2`, `J2_long`, `J2_cross` must not be negative (`Kt = 0`, a dead motor, is accepted here; a
    /// controller design rejects it as uncontrollable). The first offending parameter, in
    /// field order, is reported.
    pub fn validate(&self) -> Result<(), ParamError> {
        for ((name, value), rule) in Self::NAMES.into_iter().zip(self.to_array()).zip(RULES) {
            let reason = if value.is_nan() {
                Some("must be a number (it is NaN)")
            } else if value.is_infinite() {
                Some("must be finite")
            } else {
                match rule {
                    Rule::Positive if value <= 0.0 => Some("must be positive"),
                    Rule::NonNegative if value < 0.0 => Some("must not be negative"),
                    _ => None,
                }
            };
            if let Some(reason) = reason {
                return Err(ParamError {
                    name,
                    value,
                    reason: reason.to_string(),
                });
            }
        }
        Ok(())
    }

    #[inline(always)]
    fn coeffs(&self) -> Coeffs {
        let mc2 = self.m2 * self.c2 * self.c2;
        let ml2 = self.m2 * self.l1 * self.l1;
        // With J2_long = J2_cross = 0 every sum below adds an exact 0: the paper's model to
        // the bit.
        let p1 = self.j1 + ml2 + self.j2_long;
        let p3 = self.m2 * self.l1 * self.c2;
        let p4 = self.j2 + mc2;
        let p8 = self.kt / self.rm;
        let a = mc2 + self.j2_cross - self.j2_long;
        Coeffs {
            p1,
            p3,
            p4,
            p6: self.m2 * self.g * self.c2,
            p7: self.kb * p8,
            p8,
            a,
            delta: self.j1 * self.j2 + self.j1 * mc2 + ml2 * self.j2 + self.j2_long * p4,
            q: a * p4 + p3 * p3,
        }
    }

    #[inline(always)]
    fn terms(&self, k: &Coeffs, x: &State, u: f64) -> Terms {
        let (s, c) = x[1].sin_cos();
        let (w1, w2) = (x[2], x[3]);
        let sc = s * c;
        let tau1 = k.p8 * u - k.p7 * w1;
        Terms {
            s,
            c,
            m11: k.p1 + k.a * s * s,
            m12: k.p3 * c,
            m22: k.p4,
            d: k.delta + k.q * s * s,
            r1: tau1 - self.b1 * w1 - 2.0 * k.a * sc * w1 * w2 + k.p3 * s * w2 * w2,
            r2: k.a * sc * w1 * w1 + k.p6 * s - self.b2 * w2,
        }
    }

    /// The mass matrix `M(theta2)` (kg.m^2).
    #[inline]
    pub fn mass_matrix(&self, theta2: f64) -> Matrix2 {
        let (s, c) = theta2.sin_cos();
        let k = self.coeffs();
        let m11 = k.p1 + k.a * s * s;
        let m12 = k.p3 * c;
        Matrix2::new(m11, m12, m12, k.p4)
    }

    /// Motor current `(u - Kb omega1) / Rm` (A) at arm speed `omega1` (rad/s) and voltage
    /// `u` (V).
    #[inline]
    pub fn motor_current(&self, omega1: f64, u: f64) -> f64 {
        (u - self.kb * omega1) / self.rm
    }

    /// Motor torque `tau1 = Kt (u - Kb omega1) / Rm` (N.m).
    #[inline]
    pub fn motor_torque(&self, omega1: f64, u: f64) -> f64 {
        self.kt * self.motor_current(omega1, u)
    }

    /// The partial derivatives of the motor current with respect to `omega1` and `u`:
    /// `(-Kb / Rm, 1 / Rm)` (the current is linear in both).
    #[inline]
    pub fn motor_current_partials(&self) -> (f64, f64) {
        (-self.kb / self.rm, 1.0 / self.rm)
    }

    /// The partial derivatives of the motor torque with respect to `omega1` and `u`:
    /// `(-Kt Kb / Rm, Kt / Rm)`.
    #[inline]
    pub fn motor_torque_partials(&self) -> (f64, f64) {
        (-self.kt * self.kb / self.rm, self.kt / self.rm)
    }

    /// The gradient of the mechanical energy [`Params::energy`] with respect to the
    /// state `[theta1, theta2, omega1, omega2]` (the energy does not depend on theta1).
    pub fn energy_gradient(&self, x: &State) -> [f64; 4] {
        // E = 1/2 w' M(theta2) w + m2 g c2 cos(theta2), w = [omega1, omega2].
        let (s, c) = x[1].sin_cos();
        let (w1, w2) = (x[2], x[3]);
        let m = self.mass_matrix(x[1]);
        let k = self.coeffs();
        [
            0.0,
            k.a * s * c * w1 * w1
                - self.m2 * self.l1 * self.c2 * s * w1 * w2
                - self.m2 * self.g * self.c2 * s,
            m[(0, 0)] * w1 + m[(0, 1)] * w2,
            m[(1, 0)] * w1 + m[(1, 1)] * w2,
        ]
    }

    /// Kinetic energy `T = 1/2 qdot' M qdot` (J).
    #[inline]
    pub fn kinetic_energy(&self, x: &State) -> f64 {
        let m = self.mass_matrix(x[1]);
        let (w1, w2) = (x[2], x[3]);
        0.5 * (m[(0, 0)] * w1 * w1 + 2.0 * m[(0, 1)] * w1 * w2 + m[(1, 1)] * w2 * w2)
    }

    /// Potential energy `V = m2 g c2 cos(theta2)` (J), zero with the pendulum horizontal.
    #[inline]
    pub fn potential_energy(&self, x: &State) -> f64 {
        self.m2 * self.g * self.c2 * x[1].cos()
    }

    /// Mechanical energy `E = T + V` (J).
    #[inline]
    pub fn energy(&self, x: &State) -> f64 {
        self.kinetic_energy(x) + self.potential_energy(x)
    }

    /// The right-hand side `dx/dt = f(x, u)` of the equations of motion (crate docs).
    #[inline]
    pub fn derivatives(&self, x: &State, u: f64) -> State {
        let k = self.coeffs();
        let t = self.terms(&k, x, u);
        t.state_derivative(x)
    }

    /// The analytic linearization `(A, B)` about upright rest `x = 0`, `u = 0`
    /// (crate docs; docs/model.md section 4, friction included).
    pub fn linearize_upright(&self) -> (Matrix4, Vector4) {
        let k = self.coeffs();
        let inv = 1.0 / k.delta;
        let d1 = k.p7 + self.b1;
        let mut a = Matrix4::zeros();
        a[(0, 2)] = 1.0;
        a[(1, 3)] = 1.0;
        a[(2, 1)] = -k.p3 * k.p6 * inv;
        a[(2, 2)] = -k.p4 * d1 * inv;
        a[(2, 3)] = k.p3 * self.b2 * inv;
        a[(3, 1)] = k.p1 * k.p6 * inv;
        a[(3, 2)] = k.p3 * d1 * inv;
        a[(3, 3)] = -k.p1 * self.b2 * inv;
        let b = Vector4::new(0.0, 0.0, k.p4 * k.p8 * inv, -k.p3 * k.p8 * inv);
        (a, b)
    }

    /// The analytic Jacobian `(df/dx, df/du)` of [`derivatives`](Self::derivatives) at any
    /// state `x` and input `u`.
    ///
    /// With `N1 = M22 r1 - M12 r2`, `N2 = M11 r2 - M12 r1`, `f3 = N1/D`, `f4 = N2/D`, for each
    /// variable `v`: `df3/dv = (dN1/dv - f3 dD/dv)/D` and likewise for `f4`, where only
    /// `theta2` moves `M` and `D` (`dM11 = 2 a s c`, `dM12 = -m2 l1 c2 s`,
    /// `dD = 2 s c (a M22 + (m2 l1 c2)^2)`).
    pub fn jacobian(&self, x: &State, u: f64) -> (Matrix4, Vector4) {
        let k = self.coeffs();
        let t = self.terms(&k, x, u);
        let (s, c) = (t.s, t.c);
        let (w1, w2) = (x[2], x[3]);
        let sc = s * c;
        let c2s2 = c * c - s * s; // cos(2 theta2)
        let inv_d = 1.0 / t.d;
        let f3 = (t.m22 * t.r1 - t.m12 * t.r2) * inv_d;
        let f4 = (t.m11 * t.r2 - t.m12 * t.r1) * inv_d;

        // d/d theta2: M, D, r1 and r2 all move.
        let dm11 = 2.0 * k.a * sc;
        let dm12 = -k.p3 * s;
        let dd = 2.0 * sc * k.q;
        let dr1 = -2.0 * k.a * c2s2 * w1 * w2 + k.p3 * c * w2 * w2;
        let dr2 = k.a * c2s2 * w1 * w1 + k.p6 * c;
        let dn1 = t.m22 * dr1 - dm12 * t.r2 - t.m12 * dr2;
        let dn2 = dm11 * t.r2 + t.m11 * dr2 - dm12 * t.r1 - t.m12 * dr1;

        // d/d omega1, d/d omega2, d/du: only r1 and r2 move.
        let r1_w1 = -k.p7 - self.b1 - 2.0 * k.a * sc * w2;
        let r2_w1 = 2.0 * k.a * sc * w1;
        let r1_w2 = -2.0 * k.a * sc * w1 + 2.0 * k.p3 * s * w2;
        let r2_w2 = -self.b2;
        let r1_u = k.p8;

        let mut a = Matrix4::zeros();
        a[(0, 2)] = 1.0;
        a[(1, 3)] = 1.0;
        a[(2, 1)] = (dn1 - f3 * dd) * inv_d;
        a[(3, 1)] = (dn2 - f4 * dd) * inv_d;
        a[(2, 2)] = (t.m22 * r1_w1 - t.m12 * r2_w1) * inv_d;
        a[(3, 2)] = (t.m11 * r2_w1 - t.m12 * r1_w1) * inv_d;
        a[(2, 3)] = (t.m22 * r1_w2 - t.m12 * r2_w2) * inv_d;
        a[(3, 3)] = (t.m11 * r2_w2 - t.m12 * r1_w2) * inv_d;
        let b = Vector4::new(0.0, 0.0, t.m22 * r1_u * inv_d, -t.m12 * r1_u * inv_d);
        (a, b)
    }
}

impl Default for Params {
    /// [`Params::PAPER`].
    fn default() -> Self {
        Params::PAPER
    }
}
