//! What a real rig adds to the ideal equations: Coulomb friction on the joints and
//! generalized torques from outside (a disturbance "tap" on the pendulum).
//!
//! Every effect enters the equations of motion as a generalized torque `f = [f1, f2]`
//! added to `r1` and `r2` (arm and pendulum joint), so the accelerations gain
//! `M(theta2)^-1 f`:
//!
//! ```text
//! d(omega1)/dt += ( M22 f1 - M12 f2) / D,   d(omega2)/dt += (-M12 f1 + M11 f2) / D
//! ```
//!
//! and the power balance gains `f1 omega1 + f2 omega2`:
//! `dE/dt = tau1 omega1 - b1 omega1^2 - b2 omega2^2 + f1 omega1 + f2 omega2`.
//!
//! # Coulomb friction
//!
//! The friction torque of joint `i` is regularized,
//!
//! ```text
//! f_i = -tau_ci tanh(omega_i / omega_c)
//! ```
//!
//! a smooth, odd, strictly dissipative (`f_i omega_i <= 0`) approximation of
//! `-tau_ci sign(omega_i)` with stiction: a joint loaded by a torque `tau` below `tau_ci`
//! does not stop exactly but creeps at `omega_c atanh(tau / tau_ci)`, which is below
//! `0.55 omega_c` for `tau <= tau_ci / 2`. The scale `omega_c` is the one
//! accuracy-relevant choice; the FMU's tests measure its effect against an exact
//! stick/slip reference. Its stiffness `tau_ci / omega_c` (N.m.s/rad) sets the step an
//! explicit solver needs, so a smaller `omega_c` is more exact and slower.

use crate::{Matrix4, Params, State, Vector4};

/// Regularized Coulomb friction of both joints.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Coulomb {
    /// Coulomb (and breakaway) torque of the arm joint, N.m, not negative.
    pub tau_c1: f64,
    /// Coulomb (and breakaway) torque of the pendulum joint, N.m, not negative.
    pub tau_c2: f64,
    /// Velocity scale of the regularization, rad/s, positive.
    pub omega_c: f64,
}

impl Coulomb {
    /// No Coulomb friction.
    pub const NONE: Coulomb = Coulomb {
        tau_c1: 0.0,
        tau_c2: 0.0,
        omega_c: 1.0,
    };

    /// Whether there is any Coulomb friction at all.
    pub fn is_none(&self) -> bool {
        self.tau_c1 == 0.0 && self.tau_c2 == 0.0
    }

    /// The friction torques `[f1, f2]` (N.m) at the joint speeds `omega1`, `omega2`.
    #[inline]
    pub fn torques(&self, omega1: f64, omega2: f64) -> [f64; 2] {
        [
            -self.tau_c1 * (omega1 / self.omega_c).tanh(),
            -self.tau_c2 * (omega2 / self.omega_c).tanh(),
        ]
    }

    /// `[d f1 / d omega1, d f2 / d omega2]` (N.m.s/rad), both not positive.
    #[inline]
    pub fn slopes(&self, omega1: f64, omega2: f64) -> [f64; 2] {
        let slope = |tau_c: f64, w: f64| {
            let t = (w / self.omega_c).tanh();
            -tau_c * (1.0 - t * t) / self.omega_c
        };
        [slope(self.tau_c1, omega1), slope(self.tau_c2, omega2)]
    }
}

impl Params {
    /// `M(theta2)^-1 f`: the accelerations `[d omega1, d omega2]` that generalized torques
    /// `f = [f1, f2]` (N.m) add.
    #[inline]
    pub fn acceleration_of_torques(&self, theta2: f64, f: [f64; 2]) -> [f64; 2] {
        let k = self.coeffs();
        let s = theta2.sin();
        let m = self.mass_matrix(theta2);
        let inv_d = 1.0 / (k.delta + k.q * s * s);
        [
            (m[(1, 1)] * f[0] - m[(0, 1)] * f[1]) * inv_d,
            (m[(0, 0)] * f[1] - m[(0, 1)] * f[0]) * inv_d,
        ]
    }

    /// `dx/dt` with Coulomb friction and a disturbance torque `tau_dist` (N.m) on the
    /// pendulum joint, at motor voltage `u` (V).
    #[inline]
    pub fn derivatives_with(&self, x: &State, u: f64, friction: &Coulomb, tau_dist: f64) -> State {
        let k = self.coeffs();
        let mut t = self.terms(&k, x, u);
        let [f1, f2] = friction.torques(x[2], x[3]);
        t.r1 += f1;
        t.r2 += f2 + tau_dist;
        t.state_derivative(x)
    }

    /// The Jacobian of [`derivatives_with`](Self::derivatives_with): `(df/dx, df/du,
    /// df/d tau_dist)`.
    ///
    /// The extra accelerations `e = M^-1 f` add to the ideal Jacobian: only `theta2` moves
    /// `M` and `D` (`de3 = (-dM12 f2 - e3 dD) / D`, `de4 = (dM11 f2 - dM12 f1 - e4 dD) / D`),
    /// only the friction slopes move `f` with the speeds.
    pub fn jacobian_with(
        &self,
        x: &State,
        u: f64,
        friction: &Coulomb,
        tau_dist: f64,
    ) -> (Matrix4, Vector4, Vector4) {
        let (mut a, b) = self.jacobian(x, u);
        let k = self.coeffs();
        let (s, c) = x[1].sin_cos();
        let m = self.mass_matrix(x[1]);
        let (m11, m12, m22) = (m[(0, 0)], m[(0, 1)], m[(1, 1)]);
        let inv_d = 1.0 / (k.delta + k.q * s * s);
        let [f1, friction2] = friction.torques(x[2], x[3]);
        let f2 = friction2 + tau_dist;
        let e3 = (m22 * f1 - m12 * f2) * inv_d;
        let e4 = (m11 * f2 - m12 * f1) * inv_d;
        let dm11 = 2.0 * k.a * s * c;
        let dm12 = -k.p3 * s;
        let dd = 2.0 * s * c * k.q;
        a[(2, 1)] += (-dm12 * f2 - e3 * dd) * inv_d;
        a[(3, 1)] += (dm11 * f2 - dm12 * f1 - e4 * dd) * inv_d;
        let [s1, s2] = friction.slopes(x[2], x[3]);
        a[(2, 2)] += m22 * s1 * inv_d;
        a[(3, 2)] -= m12 * s1 * inv_d;
        a[(2, 3)] -= m12 * s2 * inv_d;
        a[(3, 3)] += m11 * s2 * inv_d;
        let d_tau_dist = Vector4::new(0.0, 0.0, -m12 * inv_d, m11 * inv_d);
        (a, b, d_tau_dist)
    }

    /// `dE/dt` (W) of [`derivatives_with`](Self::derivatives_with): the motor's power
    /// minus the viscous and Coulomb losses plus the disturbance's power.
    pub fn power_with(&self, x: &State, u: f64, friction: &Coulomb, tau_dist: f64) -> f64 {
        let (w1, w2) = (x[2], x[3]);
        let [f1, f2] = friction.torques(w1, w2);
        self.motor_torque(w1, u) * w1 - self.b1 * w1 * w1 - self.b2 * w2 * w2
            + f1 * w1
            + (f2 + tau_dist) * w2
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const FRICTION: Coulomb = Coulomb {
        tau_c1: 3e-3,
        tau_c2: 2e-4,
        omega_c: 0.05,
    };

    fn states() -> [State; 3] {
        [
            State::new(0.1, 0.3, -0.7, 1.1),
            State::new(-1.0, 2.9, 0.02, -0.01),
            State::new(0.0, -0.4, 3.0, 0.0),
        ]
    }

    #[test]
    fn without_friction_or_disturbance_it_is_the_ideal_model_bit_for_bit() {
        for x in states() {
            let ideal = Params::PAPER.derivatives(&x, 0.7);
            assert_eq!(
                Params::PAPER.derivatives_with(&x, 0.7, &Coulomb::NONE, 0.0),
                ideal
            );
        }
    }

    #[test]
    fn extra_accelerations_are_the_inverse_mass_matrix_times_the_torques() {
        let p = Params::PAPER;
        for x in states() {
            let f = FRICTION.torques(x[2], x[3]);
            let tau = [f[0], f[1] + 0.01];
            let m = p.mass_matrix(x[1]);
            let e = m.try_inverse().unwrap() * nalgebra::Vector2::new(tau[0], tau[1]);
            let d = p.derivatives_with(&x, 0.7, &FRICTION, 0.01) - p.derivatives(&x, 0.7);
            assert!((d[2] - e[0]).abs() <= 1e-12 * e[0].abs().max(1.0));
            assert!((d[3] - e[1]).abs() <= 1e-12 * e[1].abs().max(1.0));
            let a = p.acceleration_of_torques(x[1], tau);
            assert!((a[0] - e[0]).abs() <= 1e-12 * e[0].abs().max(1.0));
        }
    }

    #[test]
    fn jacobian_matches_central_differences() {
        let p = Params {
            b1: 1e-4,
            b2: 2e-5,
            ..Params::PAPER
        };
        let (u, tau) = (0.7, 0.004);
        for x in states() {
            let (a, b, bd) = p.jacobian_with(&x, u, &FRICTION, tau);
            let f = |x: &State, u: f64, tau: f64| p.derivatives_with(x, u, &FRICTION, tau);
            for j in 0..6 {
                let h = 1e-6;
                let (mut xp, mut xm) = (x, x);
                let (mut up, mut um, mut tp, mut tm) = (u, u, tau, tau);
                match j {
                    0..4 => {
                        xp[j] += h;
                        xm[j] -= h;
                    }
                    4 => {
                        up += h;
                        um -= h;
                    }
                    _ => {
                        tp += h;
                        tm -= h;
                    }
                }
                let fd = (f(&xp, up, tp) - f(&xm, um, tm)) / (2.0 * h);
                let column = match j {
                    0..4 => a.column(j).into_owned(),
                    4 => b,
                    _ => bd,
                };
                for i in 0..4 {
                    let scale = fd[i].abs().max(1.0);
                    assert!(
                        (column[i] - fd[i]).abs() <= 1e-6 * scale,
                        "d f{i} / d x{j}: {} against {}",
                        column[i],
                        fd[i]
                    );
                }
            }
        }
    }

    #[test]
    fn friction_only_dissipates() {
        for w in [-3.0, -1e-3, 0.0, 1e-5, 0.2] {
            let [f1, f2] = FRICTION.torques(w, -w);
            assert!(f1 * w <= 0.0 && -f2 * w <= 0.0);
            assert!(f1.abs() <= FRICTION.tau_c1 && f2.abs() <= FRICTION.tau_c2);
        }
        let x = State::new(0.0, 0.5, 0.3, -2.0);
        let p = Params {
            kb: 0.0,
            ..Params::PAPER
        };
        let power = p.power_with(&x, 0.0, &FRICTION, 0.0);
        let [f1, f2] = FRICTION.torques(x[2], x[3]);
        assert_eq!(power, f1 * x[2] + f2 * x[3]);
        assert!(power < 0.0);
    }
}
