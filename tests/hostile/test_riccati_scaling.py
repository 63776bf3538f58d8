"""Optimal gains across the whole scale range.

Scaling Q and R by a common factor multiplies the cost and leaves K unchanged: lqr and
dlqr must return the same K for every factor from 1e-12 to 1e12, agree with scipy's
solve_continuous_are / solve_discrete_are wherever scipy's own residual is small, and a
returned dlqr gain must be optimal on the sampled plant (no worse a cost than any other
stabilizing gain, e.g. the continuous LQR gain), which an earlier r = 1e14 gain
(K1 = -2.66e-10 with fmi2OK) was not.
"""

import functools
import itertools

import mpmath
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


def newton_gain_in_high_precision(k, q, r, ts=None, digits=60):
    """The optimal gain to 30 digits by Newton's method in gain form (Kleinman, Hewer)
    from the stabilizing gain k, in mpmath: X of the cost of u = -K x from its Lyapunov (Stein)
    equation solved in Kronecker form, then K from X, until K stops changing. The plant is the
    oracle's linearization, sampled exactly (exp of the augmented matrix) when ts is given.
    Independent of the FMU's arithmetic; from a near-optimal k it converges in a few steps."""
    with mpmath.workdps(digits):
        a, b = plant()
        A, B = mpmath.matrix(a.tolist()), mpmath.matrix(b.tolist())
        if ts is not None:
            aug = mpmath.zeros(5, 5)
            for i in range(4):
                for j in range(4):
                    aug[i, j] = A[i, j] * mpmath.mpf(ts)
                aug[i, 4] = B[i, 0] * mpmath.mpf(ts)
            e = mpmath.expm(aug)
            A, B = e[0:4, 0:4], e[0:4, 4]
        Q, R = mpmath.diag(list(q)), mpmath.mpf(r)
        K = mpmath.matrix([list(k)])
        for _ in range(50):
            F = A - B * K
            C = Q + K.T * R * K
            op = mpmath.zeros(16, 16)
            for i, j, p, s in itertools.product(range(4), repeat=4):
                # X - F'XF = C (discrete) or F'X + XF = -C (continuous), row (i, p), column (j, s)
                if ts is None:
                    op[4 * i + p, 4 * j + s] = F[j, i] * (p == s) + F[s, p] * (i == j)
                else:
                    op[4 * i + p, 4 * j + s] = (i == j) * (p == s) - F[j, i] * F[s, p]
            rhs = mpmath.matrix([(C[i, p] if ts is not None else -C[i, p]) for i in range(4) for p in range(4)])
            x = mpmath.lu_solve(op, rhs)
            X = mpmath.matrix([[x[4 * i + p] for p in range(4)] for i in range(4)])
            if ts is None:
                K_new = (B.T * X) / R
            else:
                K_new = (B.T * X * A) / (R + (B.T * X * B)[0])
            change = max(abs(K_new[i] - K[i]) / abs(K_new[i]) for i in range(4))
            K = K_new
            if change < mpmath.mpf(10) ** -30:  # far below double precision
                return [float(v) for v in K]
    raise AssertionError("the high-precision Newton iteration did not converge")


# Very expensive control: the arm's gain tends to 0 like sqrt(q1 / r) while the pendulum's stays
# finite, so K spans up to 15 orders of magnitude; a gain accurate only as a whole had K1 off by
# 25 % (r = 1e24) to 160 % (1e28) and more, with fmi2OK.
EXPENSIVE = [("lqr", 1e24, None), ("lqr", 1e28, None), ("lqr", 1e32, None), ("dlqr", 1e24, TS),
             ("dlqr", 1e28, TS), ("dlqr", 1e20, 0.1), ("dlqr", 1e12, 2.0)]


@pytest.mark.parametrize("method, r, ts", EXPENSIVE)
def test_very_expensive_control_gives_every_entry_of_the_gain(child, method, r, ts, measured):
    """Each entry of the returned gain, the tiny arm gain included, equals the optimum computed
    to 30 digits; in continuous time K1 is also exactly -sqrt(q1 / r) (the return-difference
    equality at s = 0, the arm angle being an integrator)."""
    status, k, messages = child(designed, method, ch.Q3, r, ts or TS)
    assert status <= 1, messages
    exact = newton_gain_in_high_precision(k, ch.Q3, r, ts if method == "dlqr" else None)
    worst = max(abs(v / e - 1) for v, e in zip(k, exact))
    key = "hostile: worst entry-wise error of a very expensive LQR gain"
    measured[key] = max(measured.get(key, 0.0), worst)
    assert worst < 1e-9, (k, exact)
    if method == "lqr":
        assert abs(k[0] / -np.sqrt(ch.Q3[0] / r) - 1) < 1e-12, k


@pytest.mark.parametrize("method", ["lqr", "dlqr"])
@pytest.mark.parametrize("r, kind", [(1e40, "expensive"), (1e300, "expensive"), (1e-100, "cheap"),
                                     (1e-300, "cheap")])
def test_weights_beyond_double_precision_are_refused_for_what_they_are(child, method, r, kind):
    """A stabilizing solution exists (every q > 0, the plant stabilizable): the refusal says the
    weights are too unbalanced, and how to change r, never "no stabilizing solution" (once the
    message for r = 1e40) nor a rounding error of "inf" (once for r = 1e-300)."""
    status, k, messages = child(designed, method, ch.Q3, r)
    text = " ".join(messages)
    assert status >= 3 and k is None, (k, text)
    assert f"r = {r:g}" in text and "a stabilizing solution exists" in text, text
    assert f"very {kind} control" in text and ("lower R" if kind == "expensive" else "raise R") in text, text
    assert "no stabilizing solution" not in text and "inf" not in text, text
