//! The rig's imperfections around the ideal pendulum: Coulomb friction (physics in
//! [`pendulum::realism`]), the amplifier's voltage limit, the encoders' quantization and
//! their measurement noise. Everything is off at the start values, and then the plant
//! takes exactly the ideal code path.
//!
//! # Noise
//!
//! The noise of encoder `i` is a sequence of independent normal samples
//! `n_i[k] ~ N(0, noise_std_i^2)` held on the grid `[t0 + k T, t0 + (k+1) T)`,
//! `T = noise_period`, whatever the communication step and the start time `t0` (the grid is
//! counted in the time elapsed since the start). Sample `k` is a pure function of
//! `(noise_seed, i, k)`: a SplitMix64 hash of the triple gives two uniforms, and
//! Box-Muller (cosine branch) the normal value. Being counter-based rather than
//! sequential, the generator's whole state is the grid index, which follows from the
//! time: an FMU state saved and restored (or serialized) replays a noisy run bit for
//! bit, and a master may step with any communication step.
//!
//! # Encoders
//!
//! `theta_meas = q round((theta + n) / q)`, `q = 2 pi / encoder_counts`: the noisy angle
//! rounded to the nearest count (`encoder_counts = 0`: no quantization).

use fmu_core::Values;
use pendulum::Coulomb;

use crate::Var;

/// The grid of noise samples may be off by this fraction of a period and still count as
/// on it (times are sums of communication steps, with their rounding).
const GRID_SLACK: f64 = 1e-6;

/// The imperfections of one run, taken from the parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Realism {
    pub friction: Coulomb,
    /// Amplifier limit: the applied voltage is `u` clipped to `[-u_sat, u_sat]`.
    pub u_sat: f64,
    /// Encoder counts per revolution; 0 means no quantization.
    pub encoder_counts: i32,
    /// Standard deviations of the additive noise of theta1 and theta2 (rad).
    pub noise_std: [f64; 2],
    pub noise_seed: i32,
    /// Period of the noise grid (s).
    pub noise_period: f64,
}

impl Realism {
    /// The ideal rig: no friction, no limit, exact noiseless angles.
    pub const IDEAL: Realism = Realism {
        friction: Coulomb::NONE,
        u_sat: f64::INFINITY,
        encoder_counts: 0,
        noise_std: [0.0, 0.0],
        noise_seed: 0,
        noise_period: 1e-3,
    };

    /// Reads and checks the realism parameters; an error names the parameter and why.
    pub fn from_values(v: &Values) -> Result<Self, String> {
        let r = Realism {
            friction: Coulomb {
                tau_c1: v.real(Var::tau_c1),
                tau_c2: v.real(Var::tau_c2),
                omega_c: v.real(Var::omega_c),
            },
            u_sat: v.real(Var::u_sat),
            encoder_counts: v.integer(Var::encoder_counts),
            noise_std: [v.real(Var::noise_std_1), v.real(Var::noise_std_2)],
            noise_seed: v.integer(Var::noise_seed),
            noise_period: v.real(Var::noise_period),
        };
        let invalid = |name: &str, value: f64, reason: &str| {
            Err(format!("parameter {name} = {value} is invalid: {reason}"))
        };
        for (name, value) in [
            ("tau_c1", r.friction.tau_c1),
            ("tau_c2", r.friction.tau_c2),
            ("noise_std_1", r.noise_std[0]),
            ("noise_std_2", r.noise_std[1]),
        ] {
            if value < 0.0 {
                return invalid(name, value, "must not be negative");
            }
        }
        if r.friction.omega_c <= 0.0 {
            return invalid("omega_c", r.friction.omega_c, "must be positive");
        }
        if r.u_sat <= 0.0 {
            return invalid("u_sat", r.u_sat, "must be positive (INF: no limit)");
        }
        if r.encoder_counts < 0 {
            return invalid(
                "encoder_counts",
                f64::from(r.encoder_counts),
                "must not be negative (0: no quantization)",
            );
        }
        if !(r.noise_period > 0.0 && r.noise_period.is_finite()) {
            return invalid(
                "noise_period",
                r.noise_period,
                "must be positive and finite",
            );
        }
        Ok(r)
    }

    /// The voltage the amplifier applies for the command `u`.
    #[inline]
    pub fn applied_voltage(&self, u: f64) -> f64 {
        u.clamp(-self.u_sat, self.u_sat)
    }

    /// `d(applied voltage) / du`: 1 inside the limit, 0 beyond it.
    pub fn applied_voltage_slope(&self, u: f64) -> f64 {
        if u.abs() <= self.u_sat { 1.0 } else { 0.0 }
    }

    /// The index of the noise sample in force at the time `elapsed` since the start
    /// of the run (not the absolute time, whose rounding would move the grid).
    pub fn noise_index(&self, elapsed: f64) -> u64 {
        let periods = elapsed / self.noise_period + GRID_SLACK;
        if periods > 0.0 { periods as u64 } else { 0 }
    }

    /// What encoder `channel` (0: arm, 1: pendulum) reads for the angle `theta` while
    /// noise sample `index` is in force.
    pub fn measure(&self, theta: f64, channel: usize, index: u64) -> f64 {
        let std = self.noise_std[channel];
        let noisy = if std > 0.0 {
            theta + std * standard_normal(self.noise_seed, channel, index)
        } else {
            theta
        };
        if self.encoder_counts > 0 {
            let q = std::f64::consts::TAU / f64::from(self.encoder_counts);
            (noisy / q).round() * q
        } else {
            noisy
        }
    }

    /// d(theta_meas)/d(theta): 1 without quantization, 0 (almost everywhere) with it.
    pub fn measurement_slope(&self) -> f64 {
        if self.encoder_counts > 0 { 0.0 } else { 1.0 }
    }
}

/// The SplitMix64 finalizer: a bijective 64-bit mix whose outputs of consecutive
/// inputs are statistically independent.
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

const GOLDEN_GAMMA: u64 = 0x9e37_79b9_7f4a_7c15;

/// Sample `index` of the standard normal sequence of `(seed, channel)`.
pub fn standard_normal(seed: i32, channel: usize, index: u64) -> f64 {
    // mix(0) = 0, so every hashed word is offset by a multiple of the gamma first.
    let stream = mix(((seed as u32 as u64) << 8 | channel as u64).wrapping_add(GOLDEN_GAMMA));
    let counter = |k: u64| mix(stream.wrapping_add(k.wrapping_mul(GOLDEN_GAMMA)));
    let (h1, h2) = (counter(2 * index + 1), counter(2 * index + 2));
    // 53-bit uniforms, u1 in (0, 1] so that ln(u1) is finite.
    let unit = 1.0 / (1u64 << 53) as f64;
    let u1 = ((h1 >> 11) + 1) as f64 * unit;
    let u2 = (h2 >> 11) as f64 * unit;
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_normal_sequence_has_unit_variance_and_no_lag_correlation() {
        let n = 200_000u64;
        let z: Vec<f64> = (0..n).map(|k| standard_normal(7, 1, k)).collect();
        let mean = z.iter().sum::<f64>() / n as f64;
        let var = z.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        let lag1 = z.windows(2).map(|w| w[0] * w[1]).sum::<f64>() / n as f64;
        // Bounds of 5 standard errors (1/sqrt(n) for the mean and the lag-1 product,
        // sqrt(2/n) for the variance).
        let se = 1.0 / (n as f64).sqrt();
        assert!(mean.abs() < 5.0 * se, "mean {mean}");
        assert!((var - 1.0).abs() < 5.0 * 2f64.sqrt() * se, "variance {var}");
        assert!(lag1.abs() < 5.0 * se, "lag-1 correlation {lag1}");
        // Channels and seeds are different streams.
        let other: f64 = (0..n)
            .map(|k| standard_normal(7, 0, k) * z[k as usize])
            .sum();
        assert!((other / n as f64).abs() < 5.0 * se);
        assert_ne!(standard_normal(8, 1, 0), z[0]);
    }

    #[test]
    fn grid_index_follows_time_not_steps() {
        let r = Realism {
            friction: Coulomb::NONE,
            u_sat: f64::INFINITY,
            encoder_counts: 0,
            noise_std: [1.0, 1.0],
            noise_seed: 0,
            noise_period: 1e-3,
        };
        // 0.003 reached as a sum of 0.001 steps is 0.0030000000000000005 or just below.
        let t = (0..3).fold(0.0, |t, _| t + 1e-3);
        assert_eq!(r.noise_index(t), 3);
        assert_eq!(r.noise_index(0.0029999), 2);
        assert_eq!(r.noise_index(0.0), 0);
        assert_eq!(r.noise_index(0.5), 500);
    }
}
