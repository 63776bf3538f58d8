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

/// The signals of a run the metrics read (`rip.metrics.NEEDS`): the states
/// and u at each point, the effort and cost the run ends with, and the arm
/// set-point at each point (None: 0 throughout).
#[derive(Clone, Copy, Debug)]
pub struct Signals<'a> {
    pub time: &'a [f64],
    pub theta1: &'a [f64],
    pub theta2: &'a [f64],
    pub omega1: &'a [f64],
    pub omega2: &'a [f64],
    pub u: &'a [f64],
    pub effort: f64,
    pub cost: f64,
    pub set_point: Option<&'a [f64]>,
}

/// Piecewise cubic y(t) through (t_k, y_k) with slopes dy_k, over the signals'
/// own slices: each piece is formed when a query reaches it. A scan skips a
/// piece by its control polygon (the cubic lies in the hull of its Bernstein
/// coefficients), widened by the rounding of the exact bounds; only a piece the
/// hull cannot rule out gets its turning points, so a scan gives what a scan of
/// the exact bounds of every piece gives. The hulls of [`BLOCK`] pieces in a
/// row are joined once, so that a scan passes over a block its joined hull
/// rules out (every hull in it then does) in one test.
struct Hermite<'a> {
    t: &'a [f64],
    y: &'a [f64],
    dy: &'a [f64],
    /// The joined hull of each block of pieces; None if a piece has none.
    blocks: Vec<Option<(f64, f64)>>,
}

/// Pieces per block of a [`Hermite`]'s joined hulls.
const BLOCK: usize = 64;

/// Whether a piece (or a block) whose hull is `hull` may reach a value above
/// `level` in magnitude (false only where the hull rules it out).
fn may_exceed(hull: Option<(f64, f64)>, level: f64) -> bool {
    hull.is_none_or(|(lo, hi)| level.is_nan() || lo.abs().max(hi.abs()) > level)
}

/// Whether a piece (or a block) whose hull is `hull` may take one of the `levels`.
fn may_cross(hull: Option<(f64, f64)>, levels: &[f64]) -> bool {
    hull.is_none_or(|(lo, hi)| levels.iter().any(|&l| lo <= l && l <= hi))
}

/// Piece k of a [`Hermite`]: its width, its cubic in s = (t - t_k) / h on
/// [0, 1], and the interior turning points s in (0, 1) (NaN if none).
struct Piece {
    h: f64,
    coef: [f64; 4],
    crit: [f64; 2],
}

impl Piece {
    /// (min, max, max |.|) of the cubic on [0, 1].
    fn bounds(&self) -> (f64, f64, f64) {
        let c = &self.coef;
        let inner = self.crit.map(|s| eval(c, s));
        let end = c[0] + c[1] + c[2] + c[3];
        // f64::min/max skip the NaN of a piece without an interior extremum, as numpy's fmin/fmax
        (
            c[0].min(end).min(inner[0].min(inner[1])),
            c[0].max(end).max(inner[0].max(inner[1])),
            c[0].abs()
                .max(end.abs())
                .max(inner[0].abs().max(inner[1].abs())),
        )
    }
}

fn eval(c: &[f64; 4], s: f64) -> f64 {
    c[0] + s * (c[1] + s * (c[2] + s * c[3]))
}

/// numpy.searchsorted(t, x, side="right"): how many t <= x.
fn right_of(t: &[f64], x: f64) -> usize {
    t.partition_point(|&v| v <= x)
}

impl<'a> Hermite<'a> {
    fn new(t: &'a [f64], y: &'a [f64], dy: &'a [f64]) -> Hermite<'a> {
        let mut h = Hermite {
            t,
            y,
            dy,
            blocks: Vec::new(),
        };
        h.blocks = (0..h.len())
            .step_by(BLOCK)
            .map(|start| h.joined_hull(start..(start + BLOCK).min(h.len())))
            .collect();
        h
    }

    /// An interval that holds the [`Hermite::hull`] of every piece in `pieces`:
    /// the hull of all their Bernstein coefficients, widened once by the margin
    /// of its own size (at least each piece's margin, as it is at least as large);
    /// None if a coefficient is not finite.
    fn joined_hull(&self, pieces: std::ops::Range<usize>) -> Option<(f64, f64)> {
        // Neighbouring pieces share a sample: the coefficients are the samples
        // y_start..=y_end and the two inner ones of each piece. A plain compare
        // (not f64::min, which looks for NaN) is enough: a coefficient that is
        // not finite makes the sum so, and the hull None.
        let all = pieces.start..=pieces.end;
        let (t, y, dy) = (&self.t[all.clone()], &self.y[all.clone()], &self.dy[all]);
        let (mut lo, mut hi, mut sum) = (y[0], y[0], y[0]);
        for ((t, y), dy) in t.windows(2).zip(y.windows(2)).zip(dy.windows(2)) {
            let third = (t[1] - t[0]) * (1.0 / 3.0);
            let (b1, b2) = (y[0] + dy[0] * third, y[1] - dy[1] * third);
            sum += b1 + b2 + y[1];
            for v in [b1, b2, y[1]] {
                lo = if v < lo { v } else { lo };
                hi = if v > hi { v } else { hi };
            }
        }
        // an overflow of the sum only prunes less
        if !sum.is_finite() {
            return None;
        }
        let margin = 1e-9 * lo.abs().max(hi.abs()) + f64::MIN_POSITIVE;
        Some((lo - margin, hi + margin))
    }

    /// Where a forward scan at piece k goes on: past the block k starts if
    /// `ruled_out` holds for its joined hull, else k itself.
    fn past_block(&self, k: usize, ruled_out: impl Fn(Option<(f64, f64)>) -> bool) -> usize {
        if k.is_multiple_of(BLOCK) && ruled_out(self.blocks[k / BLOCK]) {
            k + BLOCK
        } else {
            k
        }
    }

    /// The number of pieces.
    fn len(&self) -> usize {
        self.t.len() - 1
    }

    fn piece(&self, k: usize) -> Piece {
        let hk = self.t[k + 1] - self.t[k];
        let (y0, y1, m0, m1) = (
            self.y[k],
            self.y[k + 1],
            self.dy[k] * hk,
            self.dy[k + 1] * hk,
        );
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
        Piece {
            h: hk,
            coef: c,
            crit: [inside(q / (3.0 * c[3])), inside(c[1] / q)],
        }
    }

    /// An interval that holds [`Piece::bounds`]'s min and max of piece k: the
    /// hull of its Bernstein coefficients y0, y0 + m0 / 3, y1 - m1 / 3, y1,
    /// widened by 1e-9 of its size, far beyond the rounding of either (the
    /// cubic's coefficients are at most some 60 times that size); None for
    /// non-finite samples.
    fn hull(&self, k: usize) -> Option<(f64, f64)> {
        let third = (self.t[k + 1] - self.t[k]) * (1.0 / 3.0);
        let (y0, y1) = (self.y[k], self.y[k + 1]);
        let (b1, b2) = (y0 + self.dy[k] * third, y1 - self.dy[k + 1] * third);
        if !(y0 + y1 + b1 + b2).is_finite() {
            return None;
        }
        let (lo, hi) = (y0.min(y1).min(b1.min(b2)), y0.max(y1).max(b1.max(b2)));
        let margin = 1e-9 * lo.abs().max(hi.abs()) + f64::MIN_POSITIVE;
        Some((lo - margin, hi + margin))
    }

    /// Whether piece k may reach a value above `level` in magnitude.
    fn may_exceed(&self, k: usize, level: f64) -> bool {
        may_exceed(self.hull(k), level)
    }

    /// Whether piece k may take one of the `levels`.
    fn may_cross(&self, k: usize, levels: &[f64]) -> bool {
        may_cross(self.hull(k), levels)
    }

    fn at(&self, tq: f64) -> f64 {
        let k = right_of(self.t, tq).saturating_sub(1).min(self.len() - 1);
        let piece = self.piece(k);
        eval(&piece.coef, (tq - self.t[k]) / piece.h)
    }

    /// Sorted s in [0, 1] where the piece equals `level`.
    fn roots_in(piece: &Piece, level: f64) -> Vec<f64> {
        let c = &piece.coef;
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
        let mut k = if after.is_finite() {
            right_of(self.t, after).saturating_sub(1)
        } else {
            0
        };
        while k < self.len() {
            let next = self.past_block(k, |hull| !may_cross(hull, levels));
            if next != k {
                k = next;
                continue;
            }
            if self.may_cross(k, levels)
                && let Some(first) = self.crossing_in(k, levels, after)
            {
                return first;
            }
            k += 1;
        }
        f64::NAN
    }

    /// The first time after `after` in piece k at which y takes one of the
    /// `levels`, from the piece's exact bounds and roots.
    fn crossing_in(&self, k: usize, levels: &[f64], after: f64) -> Option<f64> {
        let piece = self.piece(k);
        let (lo, hi, _) = piece.bounds();
        if !levels.iter().any(|&l| lo <= l && hi >= l) {
            return None;
        }
        let first = levels
            .iter()
            .flat_map(|&l| Self::roots_in(&piece, l))
            .map(|s| self.t[k] + s * piece.h)
            .filter(|&x| x > after)
            .fold(f64::INFINITY, f64::min);
        first.is_finite().then_some(first)
    }

    fn first_abs_crossing(&self, level: f64) -> f64 {
        self.first_crossing(&[level, -level], f64::NEG_INFINITY)
    }

    /// max |y| over [t_from, t_end], and where.
    fn abs_max_after(&self, t_from: f64) -> (f64, f64) {
        let n = self.len();
        let k0 = right_of(self.t, t_from).saturating_sub(1).min(n - 1);
        let (mut best, mut best_t) = (self.at(t_from).abs(), t_from);
        if k0 + 1 < n {
            // the first largest, as numpy.argmax: a later piece counts only if larger
            let mut k = k0 + 1;
            let mut largest = self.piece(k).bounds().2;
            let mut j = k0 + 2;
            while j < n {
                let next = self.past_block(j, |hull| !may_exceed(hull, largest));
                if next != j {
                    j = next;
                    continue;
                }
                if self.may_exceed(j, largest) {
                    let m = self.piece(j).bounds().2;
                    if m > largest {
                        (k, largest) = (j, m);
                    }
                }
                j += 1;
            }
            if largest > best {
                (best, best_t) = self.argmax_in(k);
            }
        }
        self.max_in_first(k0, t_from, (best, best_t))
    }

    /// `best` against the partial first interval [t_from, t_k0+1]: its piece at
    /// the critical points after t_from, and at its end.
    fn max_in_first(&self, k0: usize, t_from: f64, best: (f64, f64)) -> (f64, f64) {
        let (mut best, mut best_t) = best;
        let first = self.piece(k0);
        let s_from = (t_from - self.t[k0]) / first.h;
        for s in [first.crit[0], first.crit[1], 1.0] {
            let v = eval(&first.coef, s).abs();
            if s.is_finite() && s >= s_from && v > best {
                (best, best_t) = (v, self.t[k0] + s * first.h);
            }
        }
        (best, best_t)
    }

    fn argmax_in(&self, k: usize) -> (f64, f64) {
        let piece = self.piece(k);
        let c = &piece.coef;
        let mut best_s = 0.0;
        for s in [1.0, piece.crit[0], piece.crit[1]] {
            if s.is_finite() && eval(c, s).abs() > eval(c, best_s).abs() {
                best_s = s;
            }
        }
        (eval(c, best_s).abs(), self.t[k] + best_s * piece.h)
    }

    /// The last piece whose |y| exceeds `level`.
    fn last_exceeding(&self, level: f64) -> Option<usize> {
        // The blocks from the last one back; a block its joined hull rules out is passed over.
        (0..self.blocks.len()).rev().find_map(|b| {
            if !may_exceed(self.blocks[b], level) {
                return None;
            }
            let (start, end) = (b * BLOCK, ((b + 1) * BLOCK).min(self.len()));
            (start..end)
                .rev()
                .find(|&k| self.may_exceed(k, level) && self.piece(k).bounds().2 > level)
        })
    }

    /// The last time |y| leaves the band (0 if never outside, NaN if outside at the end).
    fn settling_time(&self, band: f64) -> f64 {
        let Some(k) = self.last_exceeding(band) else {
            return 0.0;
        };
        let piece = self.piece(k);
        let c = &piece.coef;
        if (c[0] + c[1] + c[2] + c[3]).abs() > band {
            return f64::NAN;
        }
        let last = Self::roots_in(&piece, band)
            .into_iter()
            .chain(Self::roots_in(&piece, -band))
            .fold(f64::NEG_INFINITY, f64::max);
        if last.is_finite() {
            self.t[k] + last * piece.h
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
    // not at most the rate: beyond it, infinite or NaN
    let bad =
        |k: usize| !(s.omega1[k].abs() <= DIVERGED_RATE && s.omega2[k].abs() <= DIVERGED_RATE);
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
    (m[13], m[14]) = (s.effort, s.cost);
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A decaying oscillation with a wobble, sampled with its exact slope, on a
    /// grid of `n` points; the points in `nan` are NaN (at the end: a run that
    /// blew up; inside: a block of pieces without a hull).
    fn signal(n: usize, nan: std::ops::Range<usize>) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let t: Vec<f64> = (0..n).map(|k| k as f64 * 1e-3).collect();
        let f = |t: f64| 0.1 * (-t).exp() * (7.0 * t).cos() + 1e-3 * (90.0 * t).sin();
        let df = |t: f64| {
            0.1 * (-t).exp() * (-(7.0 * t).cos() - 7.0 * (7.0 * t).sin()) + 0.09 * (90.0 * t).cos()
        };
        let (mut y, mut dy): (Vec<f64>, Vec<f64>) = t.iter().map(|&t| (f(t), df(t))).unzip();
        for k in nan {
            (y[k], dy[k]) = (f64::NAN, f64::NAN);
        }
        (t, y, dy)
    }

    /// The scans with every piece's exact bounds, no hull: what the pruned scans must give.
    fn exhaustive_abs_max_after(h: &Hermite, t_from: f64) -> (f64, f64) {
        let n = h.len();
        let k0 = right_of(h.t, t_from).saturating_sub(1).min(n - 1);
        let (mut best, mut best_t) = (h.at(t_from).abs(), t_from);
        if k0 + 1 < n {
            let maxima: Vec<f64> = (0..n).map(|k| h.piece(k).bounds().2).collect();
            let mut k = k0 + 1;
            for j in k0 + 2..n {
                if maxima[j] > maxima[k] {
                    k = j;
                }
            }
            if maxima[k] > best {
                (best, best_t) = h.argmax_in(k);
            }
        }
        h.max_in_first(k0, t_from, (best, best_t))
    }

    fn exhaustive_first_crossing(h: &Hermite, levels: &[f64], after: f64) -> f64 {
        (0..h.len())
            .filter(|&k| h.t[k + 1] > after || !after.is_finite())
            .find_map(|k| h.crossing_in(k, levels, after))
            .unwrap_or(f64::NAN)
    }

    fn same(a: f64, b: f64) -> bool {
        a == b || (a.is_nan() && b.is_nan())
    }

    #[test]
    fn the_scans_pruned_by_the_hull_equal_the_scans_of_every_piece() {
        for nan in [0..0, 3996..4001, 1000..1003] {
            let (t, y, dy) = signal(4001, nan);
            let h = Hermite::new(&t, &y, &dy);
            for t_from in [0.0, 0.3137, 1.0, 2.5] {
                let (a, b) = (
                    h.abs_max_after(t_from),
                    exhaustive_abs_max_after(&h, t_from),
                );
                assert!(same(a.0, b.0) && same(a.1, b.1), "{t_from}: {a:?} {b:?}");
            }
            for level in [0.0, 1e-3, 0.002, 0.01, 0.05, 0.09, 0.2] {
                for after in [f64::NEG_INFINITY, 0.0, 0.5, 1.7] {
                    let levels = [level, -level];
                    let (a, b) = (
                        h.first_crossing(&levels, after),
                        exhaustive_first_crossing(&h, &levels, after),
                    );
                    assert!(same(a, b), "{level} after {after}: {a} {b}");
                }
                let settled = (0..h.len()).rev().find(|&k| h.piece(k).bounds().2 > level);
                assert_eq!(h.last_exceeding(level), settled, "{level}");
            }
        }
    }

    #[test]
    fn the_hull_holds_every_piece() {
        let (t, y, dy) = signal(4001, 0..0);
        let h = Hermite::new(&t, &y, &dy);
        for k in 0..h.len() {
            let (lo, hi, abs_max) = h.piece(k).bounds();
            let (hull_lo, hull_hi) = h.hull(k).expect("finite samples");
            assert!(hull_lo <= lo && hi <= hull_hi, "piece {k}");
            assert!(abs_max <= hull_lo.abs().max(hull_hi.abs()), "piece {k}");
            let (block_lo, block_hi) = h.blocks[k / BLOCK].expect("finite samples");
            assert!(
                block_lo <= hull_lo && hull_hi <= block_hi,
                "block of piece {k}"
            );
        }
    }
}
