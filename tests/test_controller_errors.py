"""Every rejected parameter set of the StateFeedbackController FMU.

Each case runs in a fresh Python process (controller_helpers.run_in_subprocess), so a
crash inside the FMU fails that test with the child's stderr instead of killing pytest.
The instances are created with loggingOn = False: error messages must reach the logger
anyway.
"""

from __future__ import annotations

import re

import control
import numpy as np
import pytest

import controller_helpers as h

ERROR = h.fmi2Error
OK = h.fmi2OK
Q_ZERO = [(f"q{i}", 0.0) for i in range(1, 5)]
Q3_BACK = [(f"q{i}", v) for i, v in enumerate(h.Q3, start=1)]
A0, B0 = h.linearize(h.TABLE2)


def design(method):
    return [("design", h.DESIGN[method])]


def error_lines(messages):
    return [text for status, _category, text in messages if status == ERROR]


def assert_logged(messages, *patterns):
    """Some fmi2Error message matches every pattern (case-insensitive regexes)."""
    lines = error_lines(messages)
    for line in lines:
        if all(re.search(p, line, re.IGNORECASE) for p in patterns):
            return line
    raise AssertionError(f"no error message matching {patterns}; messages: {messages}")


def expected_gain(calls):
    """python-control's gain for the defaults overridden by ``calls`` (design parameters only)."""
    v = {"design": h.DESIGN["dlqr"], "sample_period": 1e-3, "r": 1.0, **h.TABLE2}
    v.update({f"q{i}": q for i, q in enumerate(h.Q3, start=1)})
    for i, z in enumerate(h.PAPER_POLES, start=1):
        v[f"p{i}_re"], v[f"p{i}_im"] = z.real, z.imag
    v.update(dict(calls))
    A, B = h.linearize({k: v[k] for k in h.TABLE2})
    Q = np.diag([v[f"q{i}"] for i in range(1, 5)])
    if v["design"] == h.DESIGN["pole_placement"]:
        K = control.place(A, B, [complex(v[f"p{i}_re"], v[f"p{i}_im"]) for i in range(1, 5)])
    elif v["design"] == h.DESIGN["lqr"]:
        K = control.lqr(A, B, Q, v["r"])[0]
    else:
        sysd = control.c2d(control.ss(A, B, np.eye(4), np.zeros((4, 1))), v["sample_period"], "zoh")
        K = control.dlqr(sysd, Q, v["r"])[0]
    return np.ravel(K)


def case(case_id, set_calls, patterns, fix, marks=()):
    """One bad parameter set: the calls, regexes its error line must match, the repair."""
    return pytest.param(set_calls, patterns, fix, id=case_id, marks=marks)


DESIGN_ERRORS = [
    case("poles-not-conjugate", design("pole_placement") + [("p2_im", 0.5)], [r"conjugat", r"p\*_im|p2_im"], [("p2_im", -1.0)]),
    case("poles-not-conjugate-pair2", design("pole_placement") + [("p3_im", 2.0)], [r"conjugat", r"p\*_im|p3_im"], [("p3_im", 3.0)]),
    case("not-controllable-place", design("pole_placement") + [("Kt", 0.0)], [r"not controllable", r"\bKt\b"], [("Kt", 0.01826)]),
    case("not-controllable-lqr", design("lqr") + [("Kt", 0.0)], [r"not controllable", r"\bKt\b"], [("Kt", 0.01826)]),
    case("not-controllable-dlqr", design("dlqr") + [("Kt", 0.0)], [r"not controllable", r"\bKt\b"], [("Kt", 0.01826)]),
    case("Q-not-psd-lqr", design("lqr") + [("q2", -1.0)], [r"\bq2\b", r"semi-definite|>= 0"], [("q2", 20.0)]),
    case("Q-not-psd-dlqr", design("dlqr") + [("q2", -1.0)], [r"\bq2\b", r"semi-definite|>= 0"], [("q2", 20.0)]),
    case("r-zero-lqr", design("lqr") + [("r", 0.0)], [r"\br = 0\b", r"positive"], [("r", 1.0)]),
    case("r-zero-dlqr", design("dlqr") + [("r", 0.0)], [r"\br = 0\b", r"positive"], [("r", 1.0)]),
    case("r-negative-lqr", design("lqr") + [("r", -1.0)], [r"\br = -1\b", r"positive"], [("r", 1.0)]),
    case("r-negative-dlqr", design("dlqr") + [("r", -1.0)], [r"\br = -1\b", r"positive"], [("r", 1.0)]),
    case("sample-period-zero", [("sample_period", 0.0)], [r"\bsample_period\b", r"positive"], [("sample_period", 1e-3)]),
    case("sample-period-negative", [("sample_period", -1e-3)], [r"\bsample_period\b", r"positive"], [("sample_period", 1e-3)]),
    case(
        "sample-period-zero-place",
        design("pole_placement") + [("sample_period", 0.0)],
        [r"\bsample_period\b"],
        [("sample_period", 1e-3)],
    ),
    case("u-max-zero", [("u_max", 0.0)], [r"\bu_max\b", r"positive"], [("u_max", 12.0)]),
    case(
        "u-max-negative",
        [("u_max", -1.0)],
        [r"\bu_max\b", r"positive"],
        [("u_max", 12.0)],
    ),
    # Q = 0: nothing weights the arm-angle integrator (s = 0, z = 1) nor the unstable
    # pendulum mode (s = +7.59); (A, Q) is not detectable and with a mode on the stability
    # boundary no stabilizing Riccati solution exists.
    case("Q-zero-lqr", design("lqr") + Q_ZERO, [r"no stabilizing solution|not detectable"], Q3_BACK),
    case("Q-zero-dlqr", design("dlqr") + Q_ZERO, [r"no stabilizing solution|not detectable"], Q3_BACK),
    # q1 = 0 alone is just as fatal: e1 (a constant arm angle) is an eigenvector of A for
    # s = 0 that Q = diag(0, q2, q3, q4) does not see.
    case("q1-zero-lqr", design("lqr") + [("q1", 0.0)], [r"not detectable|no stabilizing solution"], [("q1", 100.0)]),
    case("q1-zero-dlqr", design("dlqr") + [("q1", 0.0)], [r"not detectable|no stabilizing solution"], [("q1", 100.0)]),
]


@pytest.mark.parametrize("set_calls, patterns, fix", DESIGN_ERRORS)
def test_bad_design_is_rejected_at_exit_initialization(set_calls, patterns, fix):
    res = h.run_in_subprocess("failing_init_scenario", set_calls, fix)
    assert res["set"] == [OK] * len(set_calls), res  # the values themselves are legal
    assert res["exit"] == ERROR, res
    assert_logged(res["messages"], *patterns)
    # The instance stays in initialization mode: with the parameter repaired, the design runs.
    assert res["fix_set"] == [OK] * len(fix), res
    assert res["retry_exit"] == OK, res
    expected = expected_gain(set_calls + fix)
    assert h.rel_err(res["retry_K"], expected) <= 1e-9, (res["retry_K"], expected)


def test_q0_error_names_a_mode_on_the_stability_boundary():
    """What the FMU says for Q = 0 (continuous LQR): the undetectable mode it names must
    really be an eigenvalue of A with Re >= 0 (0 or 7.589 for the paper's plant)."""
    res = h.run_in_subprocess("failing_init_scenario", design("lqr") + Q_ZERO)
    line = assert_logged(res["messages"], r"not detectable", r"mode")
    value = float(re.search(r"mode (\S+)", line).group(1))
    eig = np.linalg.eigvals(A0)
    assert np.min(np.abs(eig - value)) <= 1e-6 * max(1.0, abs(value)), (line, eig)
    assert value >= -1e-9, line


NON_FINITE = [
    ("r", float("nan")),
    ("r", float("inf")),
    ("q1", float("nan")),
    ("sample_period", float("inf")),
    ("p1_re", float("nan")),
    ("Kt", float("-inf")),
    ("manual_K2", float("nan")),
    ("theta2", float("nan")),
    ("u_max", float("nan")),
    ("u_max", float("-inf")),
]


@pytest.mark.parametrize("name, value", NON_FINITE, ids=[f"{n}={v}" for n, v in NON_FINITE])
def test_non_finite_value_is_rejected_at_set_real(name, value):
    res = h.run_in_subprocess("failing_init_scenario", [(name, value)])
    assert res["set"] == [ERROR], res
    assert_logged(res["messages"], r"not a finite number", rf"\b{re.escape(name)}\b")


def test_u_max_inf_is_accepted():
    """INF is the documented 'no limit' value of u_max (the only non-finite value allowed)."""
    res = h.run_in_subprocess("failing_init_scenario", [("u_max", float("inf"))])
    assert res["set"] == [OK] and res["exit"] == OK, res
    assert error_lines(res["messages"]) == []


@pytest.mark.parametrize("value", [6, 0, -1])
def test_design_that_is_not_an_enumeration_item_is_rejected_at_set_integer(value):
    res = h.run_in_subprocess("failing_init_scenario", [("design", value)])
    assert res["set"] == [ERROR], res
    assert_logged(res["messages"], r"\bdesign\b", rf"{value}\b", r"DesignMethod|not an item")


def test_default_parameters_pass_through_the_same_runner():
    """Control case for the runner: the defaults must design fine (no false errors)."""
    res = h.run_in_subprocess("failing_init_scenario", [])
    assert res["exit"] == OK and error_lines(res["messages"]) == [], res
