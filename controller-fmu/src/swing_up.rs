//! Energy-based swing-up and the switch to the balancing controller.
//!
//! The pendulum's own energy about its joint, zero at upright rest,
//!
//! ```text
//! E = 1/2 (J2 + m2 c2^2) omega2^2 + m2 g c2 (cos theta2 - 1)
//! ```
//!
//! changes with the arm's acceleration `alpha1` as
//! `dE/dt = -m2 l1 c2 omega2 cos(theta2) alpha1 + (terms in omega1^2 and friction)`.
//! Commanding `alpha1 = sat(k_E (E - E_target) sign(omega2 cos theta2))` therefore
//! drives `E` to `E_target` (Astrom and Furuta, 2000). On this rig the arm inertia is
//! large and the motor weak, so the arm also gets a spring and damper towards
//! `theta1 = 0` (it must arrive slow at the catch), and the acceleration is turned
//! into a voltage through the motor model:
//! `u = Rm / Kt (J1 + m2 l1^2) alpha1 + Kb omega1`, limited to `+-u_max`.
//!
//! The balancing controller takes over when the wrapped pendulum angle is within
//! `catch_angle` of upright and `|omega2| <= catch_rate`; swing-up resumes when the
//! wrapped angle leaves `release_angle` (> catch_angle: hysteresis).

use std::f64::consts::{PI, TAU};

use pendulum::Params;

use crate::design::g;

/// Which law produces u.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    SwingUp = 0,
    Balance = 1,
}

impl Mode {
    pub fn from_value(value: i32) -> Option<Mode> {
        match value {
            0 => Some(Mode::SwingUp),
            1 => Some(Mode::Balance),
            _ => None,
        }
    }
}

/// The swing-up law's parameters (the controller's `swing_*`, `catch_*`,
/// `release_angle` and the design model).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SwingUp {
    /// Pendulum energy to pump to (J); 0 is upright rest.
    pub energy_target: f64,
    /// k_E: arm acceleration per joule of energy error (rad/(J.s2)).
    pub gain: f64,
    /// Limit of the pumping acceleration (rad/s2).
    pub accel_max: f64,
    /// Arm spring towards theta1 = 0 during pumping (1/s2).
    pub arm_stiffness: f64,
    /// Arm damper during pumping (1/s).
    pub arm_damping: f64,
    pub catch_angle: f64,
    pub catch_rate: f64,
    pub release_angle: f64,
    pub plant: Params,
}

/// `angle` wrapped to (-pi, pi]; exact (unchanged) when already inside.
pub fn wrap_angle(angle: f64) -> f64 {
    let turns = (angle / TAU + 0.5).floor();
    let wrapped = angle - TAU * turns;
    if wrapped <= -PI {
        wrapped + TAU
    } else {
        wrapped
    }
}

/// +1 for x >= 0 (also for -0.0), else -1: a kick from rest, where omega2 = 0.
fn sign(x: f64) -> f64 {
    if x >= 0.0 { 1.0 } else { -1.0 }
}

impl SwingUp {
    /// The pendulum's energy about its joint (J), zero at upright rest.
    pub fn energy(&self, theta2: f64, omega2: f64) -> f64 {
        let p = &self.plant;
        let inertia = p.j2 + p.m2 * p.c2 * p.c2;
        0.5 * inertia * omega2 * omega2 + p.m2 * p.g * p.c2 * (theta2.cos() - 1.0)
    }

    /// E - E_target (J).
    pub fn energy_error(&self, theta2: f64, omega2: f64) -> f64 {
        self.energy(theta2, omega2) - self.energy_target
    }

    /// The mode for these inputs, coming from `mode` (the hysteresis).
    pub fn next_mode(&self, mode: Mode, theta2: f64, omega2: f64) -> Mode {
        let angle = wrap_angle(theta2).abs();
        match mode {
            Mode::SwingUp if angle <= self.catch_angle && omega2.abs() <= self.catch_rate => {
                Mode::Balance
            }
            Mode::Balance if angle > self.release_angle => Mode::SwingUp,
            unchanged => unchanged,
        }
    }

    /// The commanded arm acceleration (rad/s2) and the voltage that produces it (V,
    /// not yet limited) for x = [theta1, theta2, omega1, omega2].
    pub fn voltage(&self, x: [f64; 4]) -> f64 {
        let [theta1, theta2, omega1, omega2] = x;
        let pump = (self.gain * self.energy_error(theta2, omega2) * sign(omega2 * theta2.cos()))
            .clamp(-self.accel_max, self.accel_max);
        let alpha1 = pump - self.arm_stiffness * theta1 - self.arm_damping * omega1;
        let p = &self.plant;
        let arm_inertia = p.j1 + p.m2 * p.l1 * p.l1;
        p.rm / p.kt * (arm_inertia * alpha1 + p.b1 * omega1) + p.kb * omega1
    }

    /// d(voltage)/dx where the law is smooth (for directional derivatives): the
    /// pumping term is constant where it is saturated and piecewise smooth elsewhere.
    pub fn voltage_gradient(&self, x: [f64; 4]) -> [f64; 4] {
        let [_, theta2, _, omega2] = x;
        let p = &self.plant;
        let arm_inertia = p.j1 + p.m2 * p.l1 * p.l1;
        let to_volts = p.rm / p.kt * arm_inertia;
        let s = sign(omega2 * theta2.cos());
        let unsaturated = (self.gain * self.energy_error(theta2, omega2)).abs() < self.accel_max;
        let (d_theta2, d_omega2) = if unsaturated {
            let de = self.energy_gradient(theta2, omega2);
            (self.gain * s * de[0], self.gain * s * de[1])
        } else {
            (0.0, 0.0)
        };
        [
            -to_volts * self.arm_stiffness,
            to_volts * d_theta2,
            to_volts * (-self.arm_damping) + p.rm / p.kt * p.b1 + p.kb,
            to_volts * d_omega2,
        ]
    }

    /// dE/d(theta2, omega2).
    pub fn energy_gradient(&self, theta2: f64, omega2: f64) -> [f64; 2] {
        let p = &self.plant;
        let inertia = p.j2 + p.m2 * p.c2 * p.c2;
        [-p.m2 * p.g * p.c2 * theta2.sin(), inertia * omega2]
    }

    /// Why these parameters cannot run, naming the parameter.
    pub fn validate(&self, u_max: f64) -> Result<(), String> {
        let positive = [
            ("swing_gain", self.gain),
            ("swing_accel_max", self.accel_max),
            ("catch_angle", self.catch_angle),
            ("catch_rate", self.catch_rate),
        ];
        for (name, value) in positive {
            if value.is_nan() || value <= 0.0 {
                return Err(format!(
                    "parameter {name} = {} is invalid: must be positive",
                    g(value)
                ));
            }
        }
        for (name, value) in [
            ("swing_arm_stiffness", self.arm_stiffness),
            ("swing_arm_damping", self.arm_damping),
        ] {
            if value.is_nan() || value < 0.0 {
                return Err(format!(
                    "parameter {name} = {} is invalid: must be >= 0",
                    g(value)
                ));
            }
        }
        if self.catch_angle >= PI {
            return Err(format!(
                "parameter catch_angle = {} is invalid: must be below pi",
                g(self.catch_angle)
            ));
        }
        if !(self.release_angle >= self.catch_angle && self.release_angle < PI) {
            return Err(format!(
                "parameter release_angle = {} is invalid: must be at least catch_angle = {} and below pi",
                g(self.release_angle),
                g(self.catch_angle)
            ));
        }
        if !u_max.is_finite() {
            return Err(format!(
                "parameter u_max = {} is invalid: strategy swing_up needs a finite voltage limit",
                g(u_max)
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn law() -> SwingUp {
        SwingUp {
            energy_target: 0.0,
            gain: 20000.0,
            accel_max: 25.0,
            arm_stiffness: 1.0,
            arm_damping: 3.0,
            catch_angle: 20f64.to_radians(),
            catch_rate: 3.0,
            release_angle: 30f64.to_radians(),
            plant: Params::PAPER,
        }
    }

    #[test]
    fn wrapping_keeps_angles_inside_and_maps_turns_to_the_nearest_upright() {
        for a in [0.0, 0.1, -0.1, 3.0, -3.0, PI] {
            assert_eq!(wrap_angle(a), a);
        }
        assert_eq!(wrap_angle(-PI), PI);
        assert!((wrap_angle(TAU + 0.1) - 0.1).abs() < 1e-15);
        assert!((wrap_angle(-3.0 * TAU - 0.2) + 0.2).abs() < 1e-14);
        assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-15);
    }

    #[test]
    fn energy_is_zero_upright_and_minus_2_m2_g_c2_hanging() {
        let s = law();
        let p = Params::PAPER;
        assert_eq!(s.energy(0.0, 0.0), 0.0);
        assert!((s.energy(PI, 0.0) + 2.0 * p.m2 * p.g * p.c2).abs() < 1e-15);
    }

    #[test]
    fn pumping_adds_energy_below_the_target() {
        // dE/dt = -m2 l1 c2 omega2 cos(theta2) alpha1 must be positive.
        let s = law();
        for (theta2, omega2) in [(PI - 0.3, 1.0), (PI + 0.3, -1.0), (2.0, -2.0), (PI, 0.0)] {
            let u = s.voltage([0.0, theta2, 0.0, omega2]);
            let alpha1 = u * s.plant.kt / s.plant.rm;
            assert!(-omega2 * theta2.cos() * alpha1 >= 0.0, "{theta2} {omega2}");
            assert!(u != 0.0);
        }
    }

    #[test]
    fn the_switch_has_hysteresis() {
        let s = law();
        let inside = 15f64.to_radians();
        let between = 25f64.to_radians();
        assert_eq!(s.next_mode(Mode::SwingUp, inside, 0.0), Mode::Balance);
        assert_eq!(s.next_mode(Mode::SwingUp, inside, 4.0), Mode::SwingUp);
        assert_eq!(s.next_mode(Mode::SwingUp, TAU - inside, 0.0), Mode::Balance);
        assert_eq!(s.next_mode(Mode::SwingUp, between, 0.0), Mode::SwingUp);
        assert_eq!(s.next_mode(Mode::Balance, between, 9.0), Mode::Balance);
        assert_eq!(s.next_mode(Mode::Balance, 0.6, 0.0), Mode::SwingUp);
    }

    #[test]
    fn gradient_matches_central_differences_where_smooth() {
        let mut s = law();
        s.gain = 100.0; // unsaturated pumping
        let x = [0.3, 2.5, -0.7, 1.2];
        let g = s.voltage_gradient(x);
        for j in 0..4 {
            let h = 1e-6;
            let (mut a, mut b) = (x, x);
            a[j] += h;
            b[j] -= h;
            let fd = (s.voltage(a) - s.voltage(b)) / (2.0 * h);
            assert!(
                (fd - g[j]).abs() <= 1e-6 * (1.0 + fd.abs()),
                "{j}: {fd} vs {}",
                g[j]
            );
        }
    }

    #[test]
    fn validation_names_the_parameter() {
        let s = law();
        assert!(s.validate(10.0).is_ok());
        assert!(s.validate(f64::INFINITY).unwrap_err().contains("u_max"));
        let mut bad = s;
        bad.release_angle = 0.1;
        assert!(bad.validate(10.0).unwrap_err().contains("release_angle"));
        let mut bad = s;
        bad.gain = -1.0;
        assert!(bad.validate(10.0).unwrap_err().contains("swing_gain"));
    }
}
