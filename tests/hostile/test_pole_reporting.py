"""Closed-loop poles reported accurately (docs/model.md, the designs' closed-loop poles).

With a high gain the rows of B K nearly cancel, and the eigenvalues of A - B K formed in
doubles are wrong (requested -1e5 ... -1.3e5 were reported as +613.5 and +4.93e5 +- 4.13e8j;
LAPACK's balanced dgeev is as wrong). The oracle here is exact: the characteristic
polynomial of A - B K in rational arithmetic (fractions.Fraction) from the plant FMU's own
linearization A_i_j, B_i and the controller's K, taken about the exact centroid of its roots,
whose roots numpy then finds. Against the requested poles the reported ones may differ by
what rounding K (and A) to doubles does to the loop; the FMU says so with fmi2Warning when
that exceeds 1e-6 relative.
"""

from fractions import Fraction

import numpy as np
import pytest

import controller_helpers as ch
from isolation import in_child
from fmi_raw import Plant

SCALES = [1.0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6]
SHAPES = {
    "real": [1.0, 1.1, 1.2, 1.3],
    "complex": [1 + 0.5j, 1 - 0.5j, 2 + 1j, 2 - 1j],
}
WARNING = 1


def plant_linearization():
    plant = Plant()
    plant.initialize()
    a = plant.get(*[f"A_{i}_{j}" for i in range(1, 5) for j in range(1, 5)])
    b = plant.get(*[f"B_{i}" for i in range(1, 5)])
    return a, b


def placed(poles):
    # Logging on: that warnings are logged with logging off too is test_warnings_logged's case.
    with ch.Controller(logging_on=True) as c:
        c.setup()
        c.set(**ch.design_params("pole_placement", poles=poles))
        status = c.exit_init()
        return status, list(c.gains()), list(c.closed_loop_poles()), list(c.messages)


def exact_poles(a, b, k):
    """Roots of det(sI - A + b k), the polynomial formed exactly from the doubles."""
    n = 4
    m = [
        [Fraction(a[4 * i + j]) - Fraction(b[i]) * Fraction(k[j]) for j in range(n)]
        for i in range(n)
    ]
    centroid = sum(m[i][i] for i in range(n)) / n
    for i in range(n):
        m[i][i] -= centroid
    # Faddeev-LeVerrier, exact
    mk = [[Fraction(int(i == j)) for j in range(n)] for i in range(n)]
    coeffs = [Fraction(1)]
    for step in range(1, n + 1):
        am = [[sum(m[i][l] * mk[l][j] for l in range(n)) for j in range(n)] for i in range(n)]
        c = -sum(am[i][i] for i in range(n)) / step
        coeffs.append(c)
        mk = [[am[i][j] + (c if i == j else 0) for j in range(n)] for i in range(n)]
    return ch.sort_poles(np.roots([float(c) for c in coeffs]) + float(centroid))


@pytest.fixture(scope="module")
def linearization(child):
    return child(plant_linearization)


@pytest.fixture(scope="module")
def child(fmu_env):  # module scope for the linearization fixture
    return lambda function, *args: in_child(function, *args, env=fmu_env)


@pytest.mark.parametrize("shape", SHAPES)
@pytest.mark.parametrize("scale", SCALES)
def test_reported_poles_are_those_of_the_loop(child, linearization, scale, shape, measured):
    requested = [-scale * p for p in SHAPES[shape]]
    status, k, reported, messages = child(placed, requested)
    assert status in (0, WARNING), messages
    a, b = linearization
    exact = exact_poles(a, b, k)
    error = ch.match_poles(reported, exact)
    measured["hostile: reported vs exact closed-loop poles (relative)"] = max(
        measured.get("hostile: reported vs exact closed-loop poles (relative)", 0.0), error
    )
    assert error < 1e-12, f"reported {reported}, exact {exact}"
    assert all(p.real < 0 for p in reported), reported
    off = ch.match_poles(reported, requested)
    warned = [m for m in messages if m[0] == WARNING and "cl_re_" in m[2]]
    if off > 1e-6:
        assert status == WARNING and warned, f"{off:g} off the requested poles without a warning"
    elif not warned:
        assert status == 0


@pytest.mark.parametrize("scale", [1.0, 10.0, 100.0])
def test_agrees_with_lapack_within_its_error_bound(child, linearization, scale):
    """At moderate gains the reported poles lie within LAPACK's own error bound of its
    eigenvalues of A - B K (eps |A - B K| / s_i, s_i the eigenvalue's condition): the bound,
    not a fixed tolerance, since how close LAPACK comes depends on the OpenBLAS kernel (at
    scale 100 one kernel is off by 1.2e-6 relative, within its bound of about 2e-5)."""
    requested = [-scale * p for p in SHAPES["real"]]
    status, k, reported, messages = child(placed, requested)
    a, b = linearization
    closed = np.array(a).reshape(4, 4) - np.outer(b, k)
    assert ch.within_lapack_bounds(reported, closed) <= 1.0
    # and the bound is no blank cheque: it stays small against the poles' size here
    _, bound = ch.lapack_eig_bounds(closed)
    assert max(bound) < 1e-3 * scale


def test_the_issue_case_is_in_the_left_half_plane_and_warned(child):
    requested = [-1e5, -1.1e5, -1.2e5, -1.3e5]
    status, k, reported, messages = child(placed, requested)
    assert ch.match_poles(reported, requested) < 1e-3, reported
    assert status == WARNING
    text = next(m[2] for m in messages if m[0] == WARNING)
    assert "relative error of about" in text and "K = [" in text, text
