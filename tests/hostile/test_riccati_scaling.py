"""Optimal gains across the whole scale range.

Scaling Q and R by a common factor multiplies the cost and leaves K unchanged: lqr and
dlqr must return the same K for every factor from 1e-12 to 1e12, agree with scipy's
solve_continuous_are / solve_discrete_are wherever scipy's own residual is small, and a
returned dlqr gain must be optimal on the sampled plant (no worse a cost than any other
stabilizing gain, e.g. the continuous LQR gain), which an earlier r = 1e14 gain
(K1 = -2.66e-10 with fmi2OK) was not.
"""

import functools

import numpy as np
import pytest
import scipy.linalg as sl
from scipy.signal import cont2discrete

import controller_helpers as ch
from controller_cases import designed

Q_SETS = {"Q1": ch.Q1, "Q3": ch.Q3}
FACTORS = [10.0**e for e in range(-12, 13, 4)]
TS = 1e-3


def plant(ts=None):
    a, b = ch.linearize(ch.plant_params())
    if ts is None:
        return a, b
    ad, bd, *_ = cont2discrete((a, b, np.eye(4), 0), ts)
    return ad, bd


def scipy_gain(method, q, r, ts=TS):
    """scipy's K and its relative residual (the same measure as the state-feedback crate)."""
    Q, R = np.diag(q), np.array([[r]])
    if method == "lqr":
        a, b = plant()
        x = sl.solve_continuous_are(a, b, Q, R)
        k = np.linalg.solve(R, b.T @ x)
        res = a.T @ x + x @ a - x @ b @ k + Q
        den = np.linalg.norm(Q) + 2 * np.linalg.norm(a.T @ x) + np.linalg.norm(x @ b @ k)
    else:
        a, b = plant(ts)
        x = sl.solve_discrete_are(a, b, Q, R)
        k = np.linalg.solve(R + b.T @ x @ b, b.T @ x @ a)
        corr = a.T @ x @ b @ k
        res = a.T @ x @ a - x - corr + Q
        den = (
            np.linalg.norm(Q) + np.linalg.norm(x) + np.linalg.norm(a.T @ x @ a) + np.linalg.norm(corr)
        )
    return k.ravel(), np.linalg.norm(res) / den


def sampled_cost(k, q, r, ts=TS):
    """P with x0' P x0 the cost sum_k x'Qx + r u^2 of u = -K x on the sampled plant (None:
    infinite, K does not stabilize it)."""
    ad, bd = plant(ts)
    k = np.asarray(k).reshape(1, 4)
    f = ad - bd @ k
    if max(abs(np.linalg.eigvals(f))) >= 1:
        return None
    return sl.solve_discrete_lyapunov(f.T, np.diag(q) + r * k.T @ k)


@functools.cache
def reference_design(method, weights):
    """The design at factor 1 (an ordinary design, run in this process once)."""
    return designed(method, Q_SETS[weights], 1.0)


def rel(k, reference):
    return float(np.max(np.abs(np.subtract(k, reference))) / np.max(np.abs(reference)))


@pytest.mark.parametrize("method", ["lqr", "dlqr"])
@pytest.mark.parametrize("weights", Q_SETS)
@pytest.mark.parametrize("factor", FACTORS)
def test_gain_is_invariant_under_a_common_scaling(child, method, weights, factor, measured):
    q = Q_SETS[weights]
    status, k, messages = child(designed, method, tuple(factor * v for v in q), factor)
    assert status <= 1, messages
    _, k_ref, _ = reference_design(method, weights)
    change = rel(k, k_ref)
    measured["hostile: K change under a common scaling of Q and R"] = max(
        measured.get("hostile: K change under a common scaling of Q and R", 0.0), change
    )
    assert change < 1e-10, (k, k_ref)
    k_scipy, residual = scipy_gain(method, tuple(factor * v for v in q), factor)
    if residual < 1e-12:
        assert rel(k, k_scipy) < 1e-7, (k, k_scipy, residual)


# Refused before (or returned a wrong K): the optimal K now, checked against scipy where its
# residual is small and by optimality of the cost on the sampled plant otherwise.
ISSUE_CASES = [
    ("lqr", (1e14, 2e13, 1e13, 1e12), 1e12, TS),
    ("dlqr", (1e14, 2e13, 1e13, 1e12), 1e12, TS),
    ("lqr", ch.Q3, 1e12, TS),
    ("lqr", ch.Q3, 1e14, TS),
    ("dlqr", tuple(1e12 * v for v in ch.Q3), 1.0, TS),
    ("dlqr", ch.Q3, 1.0, 2.0),
    ("dlqr", ch.Q3, 1e12, TS),
    ("dlqr", ch.Q3, 1e14, TS),
    # Very cheap and very expensive discrete control, where the doubling iteration alone
    # fails: carried from a neighbouring R by Newton's method.
    ("dlqr", ch.Q3, 1e-16, TS),
    ("dlqr", ch.Q3, 1e-20, TS),
    ("dlqr", ch.Q3, 1e16, TS),
    ("dlqr", ch.Q3, 1e-12, 2.0),
    ("dlqr", ch.Q3, 1e10, 2.0),
]


@pytest.mark.parametrize("method, q, r, ts", ISSUE_CASES)
def test_the_issue_cases_give_the_optimal_gain(child, method, q, r, ts):
    status, k, messages = child(designed, method, q, r, ts)
    assert status <= 1, messages
    try:
        k_scipy, residual = scipy_gain(method, q, r, ts)
    except (ValueError, np.linalg.LinAlgError):
        residual = np.inf
    if residual < 1e-12:
        assert rel(k, k_scipy) < 1e-7, (k, k_scipy)
    if method == "dlqr":
        # Optimal: no worse than the continuous LQR gain (stabilizing on the sampled plant
        # here) from any initial state, and no worse than a 1 % perturbation of itself.
        p_opt = sampled_cost(k, q, r, ts)
        assert p_opt is not None, "the dlqr gain does not stabilize the sampled plant"
        _, k_lqr, _ = child(designed, "lqr", q, r)
        if ts == TS and k_lqr is not None:
            gap = np.linalg.eigvalsh(sampled_cost(k_lqr, q, r, ts) - p_opt).min()
            assert gap >= -1e-9 * np.abs(p_opt).max(), gap
        for i in range(4):
            other = np.array(k, dtype=float)
            other[i] *= 1.01
            p_other = sampled_cost(other, q, r, ts)
            if p_other is None:  # an infinite cost
                continue
            gap = np.linalg.eigvalsh(p_other - p_opt).min()
            # the cost is flat along K1 at Ts = 2 s: compare to its evaluation accuracy
            assert gap >= -1e-6 * np.abs(p_opt).max(), (i, gap)


def test_dlqr_r_1e14_arm_gain_is_the_optimum(child):
    """The case once got wrong: K1 = -2.66e-10 was returned where the optimum is about -1e-6; the
    continuous optimum is exactly -sqrt(q1 / r) = -1e-6 and the sampled one is within 1 %."""
    status, k, messages = child(designed, "dlqr", ch.Q3, 1e14)
    assert status <= 1, messages
    assert abs(k[0] / -1e-6 - 1) < 0.01, k
