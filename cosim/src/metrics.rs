//! The transient metrics of a closed-loop run, computed where the run
//! happens: the definitions of `rip.metrics` (docs/model.md, section 7), on
//! the same dense signal, so that a sweep returns metrics instead of
//! trajectories.
//!
//! Between two communication points an angle is the cubic Hermite
//! interpolant of its samples with the angular velocity as its slope. Band
//! crossings, zero crossings and extrema are found on it exactly: the roots
//! of its cubics (each bracketed between the cubic's turning points and
//! bisected to the last bit) and the zeros of their derivatives.

/// The metrics, in the order of `rip.metrics.KEYS`; NaN where one does not apply.
pub const KEYS: [&str; 18] = [
    "theta2_rise_time",
    "theta2_settling_time",
    "theta2_peak",
    "theta2_peak_time",
    "theta2_overshoot",
    "theta2_overshoot_time",
    "theta2_first_zero",
    "theta1_rise_time",
    "theta1_settling_time",
    "theta1_peak",
    "theta1_peak_time",
    "theta1_overshoot",
    "peak_voltage",
    "effort",
    "cost",
    "fell_at",
    "diverged_at",
    "settled",
];

/// Half-width of the settling band (rad).
pub const BAND: f64 = 0.002;
/// Beyond it (wrapped) the pendulum is below the horizontal: it fell.
pub const FALL_ANGLE: f64 = std::f64::consts::FRAC_PI_2;
/// An angular velocity beyond any physical sense for this rig (rad/s).
pub const DIVERGED_RATE: f64 = 1e3;

/// The signals of a run the metrics read (`rip.metrics.NEEDS`), and the arm
/// set-point at each point (None: 0 throughout).
#[derive(Clone, Copy, Debug)]
pub struct Signals<'a> {
    pub time: &'a [f64],
    pub theta1: &'a [f64],
    pub theta2: &'a [f64],
    pub omega1: &'a [f64],
    pub omega2: &'a [f64],
    pub u: &'a [f64],
    pub effort: &'a [f64],
    pub cost: &'a [f64],
    pub set_point: Option<&'a [f64]>,
}

/// Piecewise cubic y(t) through (t_k, y_k) with slopes dy_k.
struct Hermite {
    t: Vec<f64>,
    h: Vec<f64>,
    coef: Vec<[f64; 4]>,
    /// The interior turning points s in (0, 1) of each piece (NaN if none).
    crit: Vec<[f64; 2]>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    abs_max: Vec<f64>,
}

fn eval(c: &[f64; 4], s: f64) -> f64 {
    c[0] + s * (c[1] + s * (c[2] + s * c[3]))
}

/// numpy.searchsorted(t, x, side="right"): how many t <= x.
fn right_of(t: &[f64], x: f64) -> usize {
    t.partition_point(|&v| v <= x)
}

impl Hermite {
    fn new(t: &[f64], y: &[f64], dy: &[f64]) -> Hermite {
        let n = t.len() - 1;
        let mut h = Vec::with_capacity(n);
        let mut coef = Vec::with_capacity(n);
        let mut crit = Vec::with_capacity(n);
        let (mut lo, mut hi, mut abs_max) = (
            Vec::with_capacity(n),
            Vec::with_capacity(n),
            Vec::with_capacity(n),
        );
        for k in 0..n {
            let hk = t[k + 1] - t[k];
            let (y0, y1, m0, m1) = (y[k], y[k + 1], dy[k] * hk, dy[k + 1] * hk);
            let c = [
                y0,
                m0,
                -3.0 * y0 - 2.0 * m0 + 3.0 * y1 - m1,
                2.0 * y0 + m0 - 2.0 * y1 + m1,
            ];
            // the cancellation-free quadratic formula for p'(s) = 3d s^2 + 2c s + b = 0
            let q = -(c[2] + (c[2] * c[2] - 3.0 * c[3] * c[1]).sqrt().copysign(c[2]));
            let inside = |s: f64| {
                if s.is_finite() && s > 0.0 && s < 1.0 {
                    s
                } else {
                    f64::NAN
                }
            };
            let s = [inside(q / (3.0 * c[3])), inside(c[1] / q)];
            let inner = s.map(|s| eval(&c, s));
            let end = c[0] + c[1] + c[2] + c[3];
            // f64::min/max skip the NaN of a piece without an interior extremum, as numpy's fmin/fmax
            lo.push(c[0].min(end).min(inner[0].min(inner[1])));
            hi.push(c[0].max(end).max(inner[0].max(inner[1])));
            abs_max.push(
                c[0].abs()
                    .max(end.abs())
                    .max(inner[0].abs().max(inner[1].abs())),
            );
            h.push(hk);
            coef.push(c);
            crit.push(s);
        }
        Hermite {
            t: t.to_vec(),
            h,
            coef,
            crit,
            lo,
            hi,
            abs_max,
        }
    }

    fn at(&self, tq: f64) -> f64 {
        let k = right_of(&self.t, tq)
            .saturating_sub(1)
            .min(self.h.len() - 1);
        eval(&self.coef[k], (tq - self.t[k]) / self.h[k])
    }

    /// Sorted s in [0, 1] where piece k equals `level`.
    fn roots_in(&self, k: usize, level: f64) -> Vec<f64> {
        let c = &self.coef[k];
        if c[0] == level && c[1] == 0.0 && c[2] == 0.0 && c[3] == 0.0 {
            return Vec::new(); // a constant piece on the level: no crossing (as numpy.roots of zeros)
        }
        let f = |s: f64| eval(c, s) - level;
        // the cubic is monotone between its turning points: one root at most in each part
        let (lo, hi) = (-1e-12, 1.0 + 1e-12);
        let mut cuts = vec![lo];
        let (a, b, d) = (3.0 * c[3], 2.0 * c[2], c[1]);
        let mut turning = Vec::new();
        if a != 0.0 {
            let disc = b * b - 4.0 * a * d;
            if disc >= 0.0 {
                let q = -0.5 * (b + disc.sqrt().copysign(b));
                turning.extend([q / a, if q != 0.0 { d / q } else { f64::NAN }]);
            }
        } else if b != 0.0 {
            turning.push(-d / b);
        }
        turning.retain(|s| s.is_finite() && *s > lo && *s < hi);
        turning.sort_by(f64::total_cmp);
        cuts.extend(turning);
        cuts.push(hi);
        let mut roots: Vec<f64> = Vec::new();
        for w in cuts.windows(2) {
            let (mut p, mut q) = (w[0], w[1]);
            let (fp, fq) = (f(p), f(q));
            let root = if fp == 0.0 {
                p
            } else if fq == 0.0 {
                q
            } else if (fp < 0.0) != (fq < 0.0) {
                let up = fp < 0.0;
                for _ in 0..200 {
                    let m = 0.5 * (p + q);
                    if m <= p || m >= q {
                        break;
                    }
                    if (f(m) < 0.0) == up {
                        p = m;
                    } else {
                        q = m;
                    }
                }
                if f(p).abs() <= f(q).abs() { p } else { q }
            } else {
                continue;
            };
            if roots.last().is_none_or(|&r| (root - r).abs() > 1e-15) {
                roots.push(root);
            }
        }
        roots.iter().map(|s| s.clamp(0.0, 1.0)).collect()
    }

    fn first_crossing(&self, levels: &[f64], after: f64) -> f64 {
        let k0 = if after.is_finite() {
            right_of(&self.t, after).saturating_sub(1)
        } else {
            0
        };
        for k in k0..self.h.len() {
            if !levels.iter().any(|&l| self.lo[k] <= l && self.hi[k] >= l) {
                continue;
            }
            let first = levels
                .iter()
                .flat_map(|&l| self.roots_in(k, l))
                .map(|s| self.t[k] + s * self.h[k])
                .filter(|&x| x > after)
                .fold(f64::INFINITY, f64::min);
            if first.is_finite() {
                return first;
            }
        }
        f64::NAN
    }

    fn first_abs_crossing(&self, level: f64) -> f64 {
        self.first_crossing(&[level, -level], f64::NEG_INFINITY)
    }

    /// max |y| over [t_from, t_end], and where.
    fn abs_max_after(&self, t_from: f64) -> (f64, f64) {
        let n = self.h.len();
        let k0 = right_of(&self.t, t_from).saturating_sub(1).min(n - 1);
        let (mut best, mut best_t) = (self.at(t_from).abs(), t_from);
        if k0 + 1 < n {
            // the first largest, as numpy.argmax
            let mut k = k0 + 1;
            for j in k0 + 2..n {
                if self.abs_max[j] > self.abs_max[k] {
                    k = j;
                }
            }
            if self.abs_max[k] > best {
                (best, best_t) = self.argmax_in(k);
            }
        }
        // the partial first interval [t_from, t_k0+1]
        let s_from = (t_from - self.t[k0]) / self.h[k0];
        for s in [self.crit[k0][0], self.crit[k0][1], 1.0] {
            let v = eval(&self.coef[k0], s).abs();
            if s.is_finite() && s >= s_from && v > best {
                (best, best_t) = (v, self.t[k0] + s * self.h[k0]);
            }
        }
        (best, best_t)
    }

    fn argmax_in(&self, k: usize) -> (f64, f64) {
        let mut best_s = 0.0;
        for s in [1.0, self.crit[k][0], self.crit[k][1]] {
            if s.is_finite() && eval(&self.coef[k], s).abs() > eval(&self.coef[k], best_s).abs() {
                best_s = s;
            }
        }
        (
            eval(&self.coef[k], best_s).abs(),
            self.t[k] + best_s * self.h[k],
        )
    }

    /// The last time |y| leaves the band (0 if never outside, NaN if outside at the end).
    fn settling_time(&self, band: f64) -> f64 {
        let Some(k) = self.abs_max.iter().rposition(|&m| m > band) else {
            return 0.0;
        };
        let c = &self.coef[k];
        if (c[0] + c[1] + c[2] + c[3]).abs() > band {
            return f64::NAN;
        }
        let last = self
            .roots_in(k, band)
            .into_iter()
            .chain(self.roots_in(k, -band))
            .fold(f64::NEG_INFINITY, f64::max);
        if last.is_finite() {
            self.t[k] + last * self.h[k]
        } else {
            f64::NAN
        }
    }
}

struct ErrorMetrics {
    rise_time: f64,
    settling_time: f64,
    peak: f64,
    peak_time: f64,
    overshoot: f64,
    overshoot_time: f64,
    first_zero: f64,
}

/// A signal that starts away from 0 and should settle there.
fn error_metrics(y: &Hermite) -> ErrorMetrics {
    let t0 = y.t[0];
    let (peak, peak_time) = y.abs_max_after(t0);
    let reference = y.at(t0).abs();
    let first_zero = y.first_crossing(&[0.0], t0);
    let (overshoot, overshoot_time) = if first_zero.is_finite() {
        y.abs_max_after(first_zero)
    } else {
        (0.0, f64::NAN)
    };
    let (t90, t10) = (
        y.first_abs_crossing(0.9 * reference),
        y.first_abs_crossing(0.1 * reference),
    );
    ErrorMetrics {
        rise_time: if reference > 0.0 { t10 - t90 } else { f64::NAN },
        settling_time: y.settling_time(BAND),
        peak,
        peak_time,
        overshoot,
        overshoot_time,
        first_zero,
    }
}

/// The arm regulated to 0: rise to its peak and back.
fn arm_metrics(y: &Hermite) -> [f64; 5] {
    let (peak, peak_time) = y.abs_max_after(y.t[0]);
    let (t10, t90) = (
        y.first_abs_crossing(0.1 * peak),
        y.first_abs_crossing(0.9 * peak),
    );
    let first_zero = y.first_crossing(&[0.0], y.t[0]);
    let overshoot = if first_zero.is_finite() {
        y.abs_max_after(first_zero).0
    } else {
        0.0
    };
    [t90 - t10, y.settling_time(BAND), peak, peak_time, overshoot]
}

/// The arm against its set-point from the last set-point change on.
fn set_point_arm_metrics(s: &Signals, set_point: &[f64]) -> [f64; 5] {
    let k0 = (1..set_point.len())
        .rev()
        .find(|&k| set_point[k] != set_point[k - 1])
        .unwrap_or(0);
    let target = set_point[set_point.len() - 1];
    let error: Vec<f64> = s.theta1[k0..].iter().map(|x| x - target).collect();
    let m = error_metrics(&Hermite::new(&s.time[k0..], &error, &s.omega1[k0..]));
    let (peak, peak_time) = Hermite::new(s.time, s.theta1, s.omega1).abs_max_after(s.time[0]);
    [m.rise_time, m.settling_time, peak, peak_time, m.overshoot]
}

/// First time the pendulum, released balancing, reaches |theta2| = pi/2.
fn fall_time(s: &Signals, theta2_signal: &Hermite) -> f64 {
    let n = s
        .theta2
        .iter()
        .position(|x| !x.is_finite())
        .unwrap_or(s.theta2.len());
    if n == 0 || s.theta2[0].sin().atan2(s.theta2[0].cos()).abs() >= FALL_ANGLE {
        return f64::NAN;
    }
    if n == s.time.len() {
        theta2_signal.first_abs_crossing(FALL_ANGLE)
    } else if n > 1 {
        Hermite::new(&s.time[..n], &s.theta2[..n], &s.omega2[..n]).first_abs_crossing(FALL_ANGLE)
    } else {
        f64::NAN
    }
}

/// First point with |omega1| or |omega2| beyond DIVERGED_RATE or not finite.
fn divergence_time(s: &Signals) -> f64 {
    let bad = |k: usize| {
        [s.omega1[k], s.omega2[k]]
            .iter()
            .any(|w| !w.is_finite() || w.abs() > DIVERGED_RATE)
    };
    (0..s.time.len())
        .find(|&k| bad(k))
        .map_or(f64::NAN, |k| s.time[k])
}

fn peak_abs(u: &[f64]) -> f64 {
    u.iter().fold(f64::NEG_INFINITY, |m, x| m.max(x.abs()))
}

/// Every metric of a run, in the order of [`KEYS`] (settled as 1.0 or 0.0).
pub fn compute(s: &Signals) -> [f64; 18] {
    let n = s.time.len();
    let mut m = [f64::NAN; 18];
    m[12] = peak_abs(s.u);
    m[13] = s.effort[n - 1];
    m[14] = s.cost[n - 1];
    m[16] = divergence_time(s);
    if n < 2 {
        m[17] = 0.0;
        return m;
    }
    let theta2 = Hermite::new(s.time, s.theta2, s.omega2);
    let e = error_metrics(&theta2);
    m[..7].copy_from_slice(&[
        e.rise_time,
        e.settling_time,
        e.peak,
        e.peak_time,
        e.overshoot,
        e.overshoot_time,
        e.first_zero,
    ]);
    let arm = match s.set_point {
        Some(sp) if sp.iter().any(|&v| v != 0.0) => set_point_arm_metrics(s, sp),
        _ => arm_metrics(&Hermite::new(s.time, s.theta1, s.omega1)),
    };
    m[7..12].copy_from_slice(&arm);
    m[15] = fall_time(s, &theta2);
    if m[15].is_finite() || m[16].is_finite() {
        // transient metrics mean nothing once the pendulum fell or the run diverged
        for k in [0, 1, 4, 5, 6, 7, 8, 11] {
            m[k] = f64::NAN;
        }
    }
    m[17] = if m[8].is_finite() && m[1].is_finite() {
        1.0
    } else {
        0.0
    };
    m
}
