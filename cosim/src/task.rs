//! The arithmetic of one step of `rip.gym`'s vector environment, for every
//! plant at once (the extension's `pendulum_step`): the observation, the reward and the termination from
//! the plants' raw outputs. In numpy it is some forty calls of about a
//! microsecond each, whatever the number of plants; here it is one.
//!
//! The operations are those of `rip.gym`'s step of one plant in Python floats,
//! in the same order (IEEE doubles both, no fused multiply-add), so the two
//! give the same bits.

use std::f64::consts::{PI, TAU};

/// The raw outputs of a plant, in rip.gym's order: theta1_meas, theta2_meas,
/// theta1, theta2, omega1, omega2, u_applied.
pub const RAW: usize = 7;

/// Python's `x % m` for floats: the remainder with the sign of `m` (for m > 0).
fn python_remainder(x: f64, m: f64) -> f64 {
    // fmod(x, m) is x itself for |x| < m: the common case skips libm's fmod.
    let r = if x.abs() < m { x } else { x % m };
    if r == 0.0 {
        0.0f64.copysign(m)
    } else if (r < 0.0) != (m < 0.0) {
        r + m
    } else {
        r
    }
}

/// An angle in [-pi, pi): `(x + math.pi) % (2 * math.pi) - math.pi`.
fn wrap(x: f64) -> f64 {
    python_remainder(x + PI, TAU) - PI
}

/// What rip.gym's task makes of a step.
pub struct Task {
    /// Weights of theta1, theta2 (wrapped), omega1, omega2 in the cost.
    pub q: [f64; 4],
    /// Weight of u^2.
    pub r: f64,
    pub control_period: f64,
    pub alive_bonus: f64,
    /// |theta1| and |theta2| beyond these end the episode.
    pub limits: [f64; 2],
    /// Observe the FMU's velocities instead of the encoders' differences.
    pub true_velocities: bool,
}

/// The outputs of [`step`] for n plants, row after row.
pub struct Outcome<'a> {
    /// [theta1_meas, theta2_meas wrapped, v1, v2] per plant (4 n).
    pub obs: &'a mut [f64],
    pub reward: &'a mut [f64],
    /// 1 where the episode ended.
    pub ended: &'a mut [u8],
    /// [theta1, theta2 wrapped, omega1, omega2] per plant (4 n).
    pub state: &'a mut [f64],
}

/// Per plant i (`raw` holds [`RAW`] values per plant, `previous` the measured
/// angles at the last step, 2 per plant, `u` the applied action): its
/// observation, reward, end and state into `out`.
pub fn step(task: &Task, raw: &[f64], previous: &[f64], u: &[f64], out: Outcome) {
    let (q, period) = (task.q, task.control_period);
    for (i, &u) in u.iter().enumerate() {
        let [meas1, meas2, theta1, theta2, omega1, omega2, _] =
            raw[i * RAW..(i + 1) * RAW].try_into().expect("RAW values");
        let (v1, v2) = if task.true_velocities {
            (omega1, omega2)
        } else {
            (
                (meas1 - previous[2 * i]) / period,
                (meas2 - previous[2 * i + 1]) / period,
            )
        };
        let theta2 = wrap(theta2);
        out.obs[4 * i..4 * i + 4].copy_from_slice(&[meas1, wrap(meas2), v1, v2]);
        let cost = q[0] * (theta1 * theta1)
            + q[1] * (theta2 * theta2)
            + q[2] * (omega1 * omega1)
            + q[3] * (omega2 * omega2)
            + task.r * (u * u);
        out.reward[i] = period * (task.alive_bonus - cost);
        out.ended[i] = u8::from(theta1.abs() > task.limits[0] || theta2.abs() > task.limits[1]);
        out.state[4 * i..4 * i + 4].copy_from_slice(&[theta1, theta2, omega1, omega2]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_remainder_is_pythons() {
        // Python: 5.5 % 2 == 1.5, -5.5 % 2 == 0.5, 5.5 % -2 == -0.5, -4.0 % 2 == 0.0, 4.0 % -2 == -0.0
        assert_eq!(python_remainder(5.5, 2.0), 1.5);
        assert_eq!(python_remainder(-5.5, 2.0), 0.5);
        assert_eq!(python_remainder(5.5, -2.0), -0.5);
        assert_eq!(python_remainder(-4.0, 2.0).to_bits(), 0.0f64.to_bits());
        assert_eq!(python_remainder(4.0, -2.0).to_bits(), (-0.0f64).to_bits());
        assert!(python_remainder(f64::NAN, 2.0).is_nan());
        // the fast path for |x| < m is fmod's own answer
        for x in [
            -6.0,
            -1.5,
            -1e-300,
            1e-300,
            1.5,
            6.0,
            6.283185307179585,
            7.0,
            -7.0,
            1e20,
        ] {
            let slow = {
                let r = x % TAU;
                if r == 0.0 {
                    0.0f64.copysign(TAU)
                } else if r < 0.0 {
                    r + TAU
                } else {
                    r
                }
            };
            assert_eq!(python_remainder(x, TAU).to_bits(), slow.to_bits(), "{x}");
        }
        for x in [-7.0, -PI, -1e-300, 0.0, 3.0, PI, 10.0] {
            let w = wrap(x);
            assert!((-PI..PI).contains(&w), "{x} -> {w}");
        }
    }
}
