"""The FMU loop against an independent scipy reference of the same sampled-data loop.

The reference is the suite's plant oracle (tests/reference.py, written from docs/model.md alone:
section 3's nonlinear rhs, section 4's A and B) with the gains from python-control, never the
project's code: u_k = -K x(t_k) is held over [t_k, t_k + 1 ms] and the plant integrated
interval by interval with DOP853 (rtol 1e-12, atol 1e-14), keeping the dense
solution of every interval. The metrics of rip.metrics (on the FMU run) are
checked against the same metrics found by root finding on that dense solution.
"""

import control
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

import reference
import rip
from rip import metrics

TS = 1e-3
X0 = (0.0, 0.1, 0.0, 0.0)
BAND = 0.002
# docs/model.md section 2, Table 2, no friction.
P = reference.params()
POLES = [-2 + 1j, -2 - 1j, -5 + 3j, -5 - 3j]
Q = {"Q1": (1, 1, 1, 1), "Q2": (15, 1, 1, 1), "Q3": (100, 20, 10, 1)}
# (test id, rip.simulate keyword arguments, how python-control designs K)
CASES = [
    ("dlqr-Q1", {"design": "dlqr", "q": Q["Q1"], "r": 1.0}, ("dlqr", Q["Q1"])),
    ("dlqr-Q2", {"design": "dlqr", "q": Q["Q2"], "r": 1.0}, ("dlqr", Q["Q2"])),
    ("dlqr-Q3", {"design": "dlqr", "q": Q["Q3"], "r": 1.0}, ("dlqr", Q["Q3"])),
    ("pole_placement", {"design": "pole_placement", "poles": POLES}, ("place", None)),
    ("lqr-Q3", {"design": "lqr", "q": Q["Q3"], "r": 1.0}, ("lqr", Q["Q3"])),
]


def reference_gain(how, q):
    a, b = reference.linearization(P)
    b = b.reshape(4, 1)
    if how == "place":
        return np.asarray(control.place(a, b, POLES)).ravel()
    if how == "lqr":
        k, _, _ = control.lqr(a, b, np.diag(q), 1.0)
        return np.asarray(k).ravel()
    sysd = control.c2d(control.ss(a, b, np.eye(4), np.zeros((4, 1))), TS, "zoh")
    k, _, _ = control.dlqr(sysd, np.diag(q), 1.0)
    return np.asarray(k).ravel()


class Reference:
    """The sampled loop, interval by interval, with every interval's dense solution."""

    def __init__(self, k, t_end=10.0):
        n = int(round(t_end / TS))
        self.t = np.arange(n + 1) * TS
        self.x = np.empty((n + 1, 4))
        self.u = np.empty(n + 1)
        self.pieces = []
        x = np.array(X0)
        for i in range(n + 1):
            self.x[i] = x
            self.u[i] = -k @ x
            if i == n:
                break
            sol = solve_ivp(reference.rhs, (self.t[i], self.t[i + 1]), x, method="DOP853", rtol=1e-12,
                            atol=1e-14, args=(self.u[i], P), dense_output=True)
            assert sol.success, sol.message
            self.pieces.append(sol.sol)
            x = sol.y[:, -1]

    def value(self, j, t):
        """State component j at time t (dense)."""
        i = min(int(t / TS), len(self.pieces) - 1)
        return self.pieces[i](t)[j]

    def _fine(self, j, i, m=20):
        ts = np.linspace(self.t[i], self.t[i + 1], m + 1)
        return ts, self.pieces[i](ts)[j]

    def settling_time(self, j):
        """Last time |x_j| = BAND on the way into the band: brentq on the dense solution."""
        outside = np.flatnonzero(np.abs(self.x[:, j]) > BAND)
        i = min(outside[-1], len(self.pieces) - 1) if len(outside) else 0
        # scan the last outside interval and the next one finely for the last exit
        for i in (i + 1, i):
            if i >= len(self.pieces):
                continue
            ts, ys = self._fine(j, i)
            out = np.flatnonzero(np.abs(ys) > BAND)
            if len(out) and out[-1] < len(ts) - 1:
                lo, hi = ts[out[-1]], ts[out[-1] + 1]
                sign = np.sign(ys[out[-1]])
                return brentq(lambda t: sign * self.value(j, t) - BAND, lo, hi, xtol=1e-15)
        raise AssertionError("no exit from the band found")

    def extremum(self, j, after=0.0):
        """max |x_j| over t >= after: brentq on the velocity (x_{j+2}) where it changes sign."""
        mask = self.t >= after
        i = int(np.flatnonzero(mask)[np.argmax(np.abs(self.x[mask, j]))])
        for lo_i in (i - 1, i):
            lo, hi = self.t[lo_i], self.t[lo_i + 1]
            if np.sign(self.value(j + 2, lo)) != np.sign(self.value(j + 2, hi)):
                t = brentq(lambda t: self.value(j + 2, t), lo, hi, xtol=1e-15)
                return abs(self.value(j, t)), t
        return abs(self.x[i, j]), self.t[i]

    def first_crossing(self, j, level):
        """First time |x_j| = level (brentq between the bracketing samples, refined finely)."""
        y = np.abs(self.x[:, j]) - level
        i = int(np.flatnonzero(np.sign(y[1:]) != np.sign(y[:-1]))[0])
        ts, ys = self._fine(j, i)
        z = np.abs(ys) - level
        s = int(np.flatnonzero(np.sign(z[1:]) != np.sign(z[:-1]))[0])
        return brentq(lambda t: abs(self.value(j, t)) - level, ts[s], ts[s + 1], xtol=1e-15)

    def zero_crossing(self, j):
        i = int(np.flatnonzero(np.sign(self.x[1:, j]) != np.sign(self.x[:-1, j]))[0])
        return brentq(lambda t: self.value(j, t), self.t[i], self.t[i + 1], xtol=1e-15)


@pytest.fixture(scope="module", params=CASES, ids=[c[0] for c in CASES])
def case(request):
    """The FMU loop and the reference loop of one design (computed once per module)."""
    _, kwargs, (how, q) = request.param
    run = rip.simulate(x0=X0, stop_time=10.0, step=TS, **kwargs)
    k = reference_gain(how, q)
    return run, k, Reference(k)


def test_gains_equal_python_control(case):
    run, k, _ = case
    np.testing.assert_allclose(run.gains, k, rtol=1e-9)


def test_trajectory_within_1e6_rad_of_the_reference(case):
    run, _, ref = case
    np.testing.assert_array_equal(run.time, ref.t)
    err = np.abs(run.state - ref.x)
    assert err[:, :2].max() < 1e-6, f"angle error {err[:, :2].max():.3g} rad"
    assert err[:, 2:].max() < 1e-5, f"velocity error {err[:, 2:].max():.3g} rad/s"
    # u(t_k) = -K x(t_k) of the same sample, held: no extra delay in the default ordering
    np.testing.assert_allclose(run.controller["u"], ref.u, rtol=0, atol=1e-6)


def test_settling_times_on_dense_data(case):
    run, _, ref = case
    for name, j in (("theta1", 0), ("theta2", 1)):
        ours = metrics.settling_time(metrics.signal(run, name))
        theirs = ref.settling_time(j)
        assert abs(ours - theirs) < 1e-5, f"{name}: {ours} vs reference {theirs}"
        # dense, not a sample instant: a sample-based answer would be off by up to 1 ms
        assert abs(ours / TS - round(ours / TS)) > 1e-6


def test_peaks_overshoot_and_rise_times_on_dense_data(case):
    run, _, ref = case
    m = metrics.compute(run)
    arm_peak, arm_t = ref.extremum(0)
    assert abs(m["theta1_peak"] - arm_peak) < 1e-8
    assert abs(m["theta1_peak_time"] - arm_t) < 1e-5
    zero = ref.zero_crossing(1)
    assert abs(m["theta2_first_zero"] - zero) < 1e-8
    overshoot, _ = ref.extremum(1, after=zero)
    assert abs(m["theta2_overshoot"] - overshoot) < 1e-8
    fall = ref.first_crossing(1, 0.01) - ref.first_crossing(1, 0.09)
    assert abs(m["theta2_rise_time"] - fall) < 1e-5
    rise = ref.first_crossing(0, 0.9 * arm_peak) - ref.first_crossing(0, 0.1 * arm_peak)
    assert abs(m["theta1_rise_time"] - rise) < 1e-5


def test_effort_and_peak_voltage_against_the_reference(case):
    run, _, ref = case
    m = metrics.compute(run)
    effort = np.sum(ref.u[:-1] ** 2) * TS  # u is held: the integral is this sum
    assert abs(m["effort"] - effort) < 1e-6 * effort
    assert abs(m["peak_voltage"] - np.abs(ref.u).max()) < 1e-6
    # the controller's cost: rectangle rule of x'Qx + r u^2 on the grid (FSF: the default Q3 weights)
    q = np.array([run.settings["controller_parameters"].get(f"q{i}", Q["Q3"][i - 1]) for i in range(1, 5)])
    cost = np.sum(ref.x[:-1] ** 2 @ q + ref.u[:-1] ** 2) * TS
    assert abs(m["cost"] - cost) < 1e-6 * cost
