"""Transient metrics (docs/model.md, section 7), computed on dense data.

Between two communication points an angle is the cubic Hermite interpolant of
its samples with the angular velocity (also a plant output) as its derivative.
Within a communication step u is constant and the solution smooth, so the
interpolant's error is O(h^4) (about 1e-13 rad at h = 1 ms for these signals).
Band crossings, zero crossings and extrema are found exactly on the interpolant:
roots of its cubics and of their derivatives, not on the samples.

Definitions (the report repeats them):
- settling time: the last time |y| leaves the band |y| <= BAND (nan if |y| is
  outside the band at the end of the run, 0 if it never leaves it);
- peak: max |y| over the run;
- overshoot: max |y| after the first zero crossing of y (0 if none); for the arm
  with a set-point, y is theta1 minus the set-point;
- fall time (pendulum): the time |y| takes from 90 % to 10 % of |y(t0)|, first
  reaching each level;
- rise time (arm): the time |y| takes from 10 % to 90 % of its peak, first reaching
  each level;
- effort: integral u^2 dt; cost: integral x'Qx + r u^2 dt, both as the controller
  FMU integrates them (rectangle rule on the communication grid; u is held, so the
  effort is exact, and the cost is exactly Ts times the sum a discrete LQR minimizes);
- peak voltage: max |u| (u is piecewise constant: the samples are exact).
"""

import numpy as np

BAND = 0.002  # rad
# The outputs compute() reads of a run (a sweep records only these: rip.native.Loop.run_batch).
NEEDS = ("plant.theta1", "plant.theta2", "plant.omega1", "plant.omega2", "controller.u", "controller.effort",
         "controller.cost")
# Of NEEDS, those compute() reads only the last value of: a native run of a sweep reads them once
# after its last step instead of recording them at every point.
AT_END = ("controller.effort", "controller.cost")


class Hermite:
    """Piecewise cubic y(t) through (t_k, y_k) with slopes dy_k: p_k(s) = a + b s + c s^2 + d s^3.

    What every metric needs of the pieces (their interior extrema, the range and the largest
    |y| of each) is computed once, with whole-array numpy operations; a search for the first
    crossing of a level then solves only the pieces it has to (first_crossing), where
    crossings() solves every piece whose range holds the level (the exhaustive definition)."""

    def __init__(self, t, y, dy, exhaustive=False):
        self.exhaustive = exhaustive  # first_crossing by its definition, from every crossing
        self.t = np.asarray(t, dtype=float)
        y, dy = np.asarray(y, dtype=float), np.asarray(dy, dtype=float)
        self.h = np.diff(self.t)
        y0, y1, m0, m1 = y[:-1], y[1:], dy[:-1] * self.h, dy[1:] * self.h
        self.coef = np.column_stack([y0, m0, -3 * y0 - 2 * m0 + 3 * y1 - m1, 2 * y0 + m0 - 2 * y1 + m1])
        a, b, c, d = self.coef.T
        self._s = self._critical_points()
        inner = a[:, None] + self._s * (b[:, None] + self._s * (c[:, None] + self._s * d[:, None]))
        end = a + b + c + d
        with np.errstate(invalid="ignore"):
            # fmin/fmax skip the nan of a piece without an interior extremum
            self._lo = np.fmin(np.fmin(a, end), np.fmin(inner[:, 0], inner[:, 1]))
            self._hi = np.fmax(np.fmax(a, end), np.fmax(inner[:, 0], inner[:, 1]))
            inner_abs = np.fmax(np.abs(inner[:, 0]), np.abs(inner[:, 1]))
        self._abs_max = np.fmax(np.maximum(np.abs(a), np.abs(end)), inner_abs)

    def __call__(self, tq):
        tq = np.asarray(tq, dtype=float)
        k = np.clip(np.searchsorted(self.t, tq, side="right") - 1, 0, len(self.h) - 1)
        s = (tq - self.t[k]) / self.h[k]
        a, b, c, d = self.coef[k].T
        return a + s * (b + s * (c + s * d))

    def _value(self, k, s):
        a, b, c, d = self.coef[k]
        return a + s * (b + s * (c + s * d))

    def _critical_points(self):
        """s in (0, 1) where p_k'(s) = 3d s^2 + 2c s + b = 0, as an (n, 2) array (nan if none)."""
        _, b, c, d = self.coef.T
        with np.errstate(invalid="ignore", divide="ignore"):
            # the cancellation-free quadratic formula (d is often tiny: nearly quadratic pieces)
            q = -(c + np.copysign(np.sqrt(c * c - 3 * d * b), c))
            s = np.column_stack([q / (3 * d), b / q])
        s[~np.isfinite(s) | (s <= 0) | (s >= 1)] = np.nan
        return s

    def abs_max_per_interval(self):
        """max |y| over each interval [t_k, t_k+1] (endpoints and interior extrema)."""
        return self._abs_max

    def roots_in(self, k, level):
        """Sorted s in [0, 1] where p_k(s) = level."""
        a, b, c, d = self.coef[k]
        r = np.roots([d, c, b, a - level])
        r = r[np.abs(r.imag) <= 1e-9].real
        return np.sort(r[(r >= -1e-12) & (r <= 1 + 1e-12)].clip(0, 1))

    def _candidates(self, levels):
        """Indices of the pieces whose range holds one of the levels, in time order."""
        hit = np.zeros(len(self.h), dtype=bool)
        for level in levels:
            hit |= (self._lo <= level) & (self._hi >= level)
        return np.flatnonzero(hit)

    def crossings(self, level):
        """Sorted times where y(t) = level (candidate intervals by range, then cubic roots)."""
        times = []
        for k in self._candidates([level]):
            times.extend(self.t[k] + self.roots_in(k, level) * self.h[k])
        times = np.unique(np.asarray(times, dtype=float))
        # a root on a communication point shows up in both neighbouring intervals
        return times[np.insert(np.diff(times) > 1e-12, 0, True)] if len(times) else times

    def first_crossing(self, levels, after=-np.inf):
        """The first time after `after` (strictly) where y(t) is one of `levels` (nan if never):
        min(crossings(level) > after) over the levels, solving the pieces in time order only
        until one has a root (with exhaustive, from every crossing: the definition)."""
        if self.exhaustive:
            times = np.concatenate([self.crossings(level) for level in levels])
            times = times[times > after]
            return float(times.min()) if len(times) else np.nan
        k0 = max(0, int(np.searchsorted(self.t, after, side="right")) - 1) if np.isfinite(after) else 0
        for k in self._candidates(levels):
            if k < k0:
                continue
            times = [self.t[k] + s * self.h[k] for level in levels for s in self.roots_in(k, level)]
            times = [x for x in times if x > after]
            if times:
                return float(min(times))
        return np.nan

    def first_abs_crossing(self, level):
        """First time |y| = level (nan if never)."""
        return self.first_crossing((level, -level))

    def abs_max_after(self, t_from):
        """max |y| over [t_from, t_end], and where."""
        k0 = int(np.clip(np.searchsorted(self.t, t_from, side="right") - 1, 0, len(self.h) - 1))
        best_t, best = t_from, abs(float(self(t_from)))
        per = self._abs_max
        if k0 + 1 < len(per):
            k = k0 + 1 + int(np.argmax(per[k0 + 1 :]))
            if per[k] > best:
                best, best_t = self._argmax_in(k)
        # the partial first interval [t_from, t_k0+1]
        s_from = (t_from - self.t[k0]) / self.h[k0]
        for s in list(self._s[k0]) + [1.0]:
            if np.isfinite(s) and s >= s_from and abs(self._value(k0, s)) > best:
                best_t, best = self.t[k0] + s * self.h[k0], abs(self._value(k0, s))
        return best, best_t

    def _argmax_in(self, k):
        cands = [0.0, 1.0] + [s for s in self._s[k] if np.isfinite(s)]
        s = max(cands, key=lambda s: abs(self._value(k, s)))
        return abs(self._value(k, s)), self.t[k] + s * self.h[k]


def settling_time(y, band=BAND):
    """Last time |y| leaves |y| <= band (0 if never outside, nan if outside at the end)."""
    outside = np.flatnonzero(y.abs_max_per_interval() > band)
    if len(outside) == 0:
        return 0.0
    k = outside[-1]
    a, b, c, d = y.coef[k]
    if abs(a + b + c + d) > band:
        return np.nan
    roots = np.concatenate([y.roots_in(k, band), y.roots_in(k, -band)])
    return float(y.t[k] + roots.max() * y.h[k]) if len(roots) else np.nan


def signal(result, name, exhaustive=False):
    """Dense theta1 or theta2 of a run (omega is its derivative)."""
    omega = {"theta1": "omega1", "theta2": "omega2"}[name]
    return Hermite(result.time, result.plant[name], result.plant[omega], exhaustive)


def error_metrics(y, band=BAND):
    """Metrics of an error signal that starts away from 0 and should settle there: the
    pendulum angle (its set-point is upright, 0) and the arm after a set-point step."""
    peak, peak_t = y.abs_max_after(y.t[0])
    ref = abs(float(y(y.t[0])))
    first_zero = y.first_crossing((0.0,), after=y.t[0])
    overshoot, overshoot_t = y.abs_max_after(first_zero) if np.isfinite(first_zero) else (0.0, np.nan)
    t90, t10 = y.first_abs_crossing(0.9 * ref), y.first_abs_crossing(0.1 * ref)
    return {
        "rise_time": t10 - t90 if ref > 0 else np.nan,  # no fall to time from a start at 0
        "settling_time": settling_time(y, band),
        "peak": peak,
        "peak_time": peak_t,
        "overshoot": overshoot,
        "overshoot_time": overshoot_t,
        "first_zero": first_zero,
    }


pendulum_metrics = error_metrics


def arm_metrics(y, band=BAND):
    """The arm regulated to 0: it swings out (rise to its peak) and comes back."""
    peak, peak_t = y.abs_max_after(y.t[0])
    t10, t90 = y.first_abs_crossing(0.1 * peak), y.first_abs_crossing(0.9 * peak)
    first_zero = y.first_crossing((0.0,), after=y.t[0])
    overshoot, _ = y.abs_max_after(first_zero) if np.isfinite(first_zero) else (0.0, np.nan)
    return {"rise_time": t90 - t10, "settling_time": settling_time(y, band), "peak": peak, "peak_time": peak_t,
            "overshoot": overshoot}


def set_point_of(result):
    """The arm set-point at each communication point (0 for a Result without one)."""
    sp = getattr(result, "set_point", None)
    return np.zeros(len(result.time)) if sp is None else np.asarray(sp, dtype=float)


def set_point_arm_metrics(result, band=BAND, exhaustive=False):
    """The arm against its set-point, from the last set-point change (or the start) on:
    the error theta1 - set-point, as error_metrics measure it; rise time is the 10 % to
    90 % of the step (the error's 90 % to 10 %), overshoot goes beyond the new value, the
    settling time is the last exit from |theta1 - set-point| <= band. Peak stays max |theta1|."""
    sp = set_point_of(result)
    changes = np.flatnonzero(np.diff(sp) != 0)
    k0 = int(changes[-1]) + 1 if len(changes) else 0
    t, theta1, omega1 = result.time[k0:], result.plant["theta1"][k0:], result.plant["omega1"][k0:]
    m = error_metrics(Hermite(t, theta1 - sp[-1], omega1, exhaustive), band)
    peak, peak_t = signal(result, "theta1", exhaustive).abs_max_after(result.time[0])
    return {"rise_time": m["rise_time"], "settling_time": m["settling_time"], "peak": peak, "peak_time": peak_t,
            "overshoot": m["overshoot"]}


FALL_ANGLE = np.pi / 2  # rad: beyond it (wrapped) the pendulum is below the horizontal: it fell
DIVERGED_RATE = 1e3  # rad/s: an angular velocity beyond any physical sense for this rig


def fall_time(result, exhaustive=False, theta2_signal=None):
    """First time the pendulum, released balancing (|wrapped theta2(t0)| < pi/2), reaches
    |theta2| = pi/2 (dense, on the Hermite interpolant); nan if it never does or did not
    start balancing. theta2_signal: signal(result, "theta2") when it is at hand."""
    theta2 = result.plant["theta2"]
    if not np.all(np.isfinite(theta2)):
        theta2 = theta2[: int(np.argmax(~np.isfinite(theta2)))]
    if len(theta2) == 0 or abs(np.angle(np.exp(1j * theta2[0]))) >= FALL_ANGLE:
        return np.nan
    # theta2 is not wrapped and starts within (-pi/2, pi/2): its first exit is at +-pi/2
    n = len(theta2)
    if theta2_signal is not None and n == len(result.time):
        y = theta2_signal
    else:
        y = Hermite(result.time[:n], theta2, result.plant["omega2"][:n], exhaustive) if n > 1 else None
    return y.first_abs_crossing(FALL_ANGLE) if y is not None else np.nan


def divergence_time(result):
    """First communication point with |omega1| or |omega2| > DIVERGED_RATE or a non-finite
    output; nan if none."""
    omega = np.column_stack([result.plant["omega1"], result.plant["omega2"]])
    bad = ~np.isfinite(omega).all(axis=1) | (np.abs(np.nan_to_num(omega, nan=np.inf)) > DIVERGED_RATE).any(axis=1)
    return float(result.time[np.argmax(bad)]) if bad.any() else np.nan


KEYS = (
    "theta2_rise_time", "theta2_settling_time", "theta2_peak", "theta2_peak_time", "theta2_overshoot",
    "theta2_overshoot_time", "theta2_first_zero", "theta1_rise_time", "theta1_settling_time", "theta1_peak",
    "theta1_peak_time", "theta1_overshoot", "peak_voltage", "effort", "cost", "fell_at", "diverged_at", "settled",
)

# Metrics that mean nothing once the pendulum has fallen or the run has diverged.
TRANSIENT_KEYS = ("rise_time", "settling_time", "overshoot", "overshoot_time", "first_zero")


def compute(result, band=BAND, exhaustive=False):
    """Every metric of one run (docs/model.md, section 7), as a flat dict of numbers;
    nan where a metric does not apply (after a fall, transient metrics).

    exhaustive: find each first crossing from every crossing of the run, as the definitions
    read (Hermite.crossings); by default the pieces are solved in time order only until the
    first root, which gives the same numbers (tests/test_metrics_fast.py) several times faster."""
    if len(result.time) < 2:  # a run stopped at its first step: nothing to measure
        m = dict.fromkeys(KEYS, np.nan)
        m["settled"] = False
        m["effort"], m["cost"] = (float(result.controller[k][-1]) for k in ("effort", "cost"))
        m["peak_voltage"] = float(np.max(np.abs(result.controller["u"])))
        m["diverged_at"] = divergence_time(result)
        return m
    m = {}
    theta2 = signal(result, "theta2", exhaustive)
    m.update({f"theta2_{k}": v for k, v in error_metrics(theta2, band).items()})
    sp = set_point_of(result)
    arm = (set_point_arm_metrics(result, band, exhaustive) if np.any(sp != 0)
           else arm_metrics(signal(result, "theta1", exhaustive), band))
    m.update({f"theta1_{k}": v for k, v in arm.items()})
    u = result.controller["u"]
    m["peak_voltage"] = float(np.max(np.abs(u)))
    m["effort"] = float(result.controller["effort"][-1])
    m["cost"] = float(result.controller["cost"][-1])
    m["fell_at"] = fall_time(result, exhaustive, theta2)
    m["diverged_at"] = divergence_time(result)
    if np.isfinite(m["fell_at"]) or np.isfinite(m["diverged_at"]):
        for key in m:
            if key.removeprefix("theta1_").removeprefix("theta2_") in TRANSIENT_KEYS:
                m[key] = np.nan
    m["settled"] = bool(np.isfinite(m["theta1_settling_time"]) and np.isfinite(m["theta2_settling_time"]))
    assert tuple(m) == KEYS
    return {k: v if isinstance(v, bool) else float(v) for k, v in m.items()}
