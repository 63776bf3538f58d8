"""Independent numpy/scipy reference of the plant physics (docs/model.md sections 2-4).

Written from docs/model.md only: nothing here comes from the Rust code, so
agreement with the FMU is evidence that both implement that model.

State x = [theta1, theta2, omega1, omega2], input u (V), parameters as a dict
keyed by the FMU variable names (the paper's Table 2, docs/model.md section 2: g = 9.8, no friction).
"""

import math

import numpy as np
from scipy.integrate import solve_ivp

# Table 2 and the plant's extra parameters with their defaults (docs/model.md section 2): the
# paper's numbers, stated once for every script and test.
from rip.paper import TABLE2

# The integrator settings the task prescribes for the oracle.
RTOL = 1e-12
ATOL = 1e-14


def params(**changes):
    """Table 2 with some entries changed (unknown names are an error)."""
    unknown = set(changes) - set(TABLE2)
    if unknown:
        raise KeyError(f"not a parameter: {sorted(unknown)}")
    return {**TABLE2, **changes}


def _mass_entries(s, c, p):
    """m11, m12, m22 of M(q) from sin and cos of theta2."""
    m11 = p["J1"] + p["m2"] * p["l1"] ** 2 + p["m2"] * p["c2"] ** 2 * s**2
    m12 = p["m2"] * p["l1"] * p["c2"] * c
    m22 = p["J2"] + p["m2"] * p["c2"] ** 2
    return m11, m12, m22


def mass_matrix(theta2, p):
    """M(q) of docs/model.md section 3."""
    m11, m12, m22 = _mass_entries(np.sin(theta2), np.cos(theta2), p)
    return np.array([[m11, m12], [m12, m22]])


def current(omega1, u, p):
    """Armature current i = (u - Kb omega1) / Rm."""
    return (u - p["Kb"] * omega1) / p["Rm"]


def torque(omega1, u, p):
    """Motor torque tau1 = Kt i."""
    return p["Kt"] * current(omega1, u, p)


def rhs(t, x, u, p):
    """dx/dt of the nonlinear model, written term by term as in docs/model.md section 3."""
    _, theta2, omega1, omega2 = x
    # math for one state (what the integrators call, several times faster), numpy for rows
    trig = np if isinstance(theta2, np.ndarray) else math
    s, c = trig.sin(theta2), trig.cos(theta2)
    m2, l1, c2 = p["m2"], p["l1"], p["c2"]
    m11, m12, m22 = _mass_entries(s, c, p)
    r1 = (
        torque(omega1, u, p)
        - p["b1"] * omega1
        - 2 * m2 * c2**2 * s * c * omega1 * omega2
        + m2 * l1 * c2 * s * omega2**2
    )
    r2 = m2 * c2**2 * s * c * omega1**2 + m2 * p["g"] * c2 * s - p["b2"] * omega2
    d = m11 * m22 - m12**2
    return np.array([omega1, omega2, (m22 * r1 - m12 * r2) / d, (-m12 * r1 + m11 * r2) / d])


def energy(x, p):
    """Mechanical energy E = 1/2 qdot' M qdot + m2 g c2 cos(theta2)."""
    qdot = np.array([x[2], x[3]])
    kinetic = 0.5 * qdot @ mass_matrix(x[1], p) @ qdot
    return kinetic + p["m2"] * p["g"] * p["c2"] * np.cos(x[1])


def power_balance(x, u, p):
    """dE/dt = tau1 omega1 - b1 omega1^2 - b2 omega2^2 (the work the motor and friction do)."""
    return torque(x[2], u, p) * x[2] - p["b1"] * x[2] ** 2 - p["b2"] * x[3] ** 2


def simulate(p, x0, u, t_end, t_eval=None):
    """DOP853 solution from x0 with constant u over [0, t_end], with dense output.

    A fifth state integrates the power balance, so sol.y[4] is the work done on
    the mechanics since t = 0 (the energy change the conservation law predicts).
    """

    def f(t, y):
        return np.append(rhs(t, y[:4], u, p), power_balance(y[:4], u, p))

    sol = solve_ivp(
        f,
        (0.0, t_end),
        np.append(np.asarray(x0, dtype=float), 0.0),
        method="DOP853",
        rtol=RTOL,
        atol=ATOL,
        dense_output=True,
        t_eval=t_eval,
    )
    assert sol.success, sol.message
    return sol


def simulate_piecewise(p, x0, segments):
    """The reference through consecutive segments [(duration, u), ...] (zero-order-hold input).

    Returns the state at the end of every segment; each segment restarts the
    integrator from the previous end state, as a master restarts a co-simulation step.
    """
    x = np.asarray(x0, dtype=float)
    out = []
    for duration, u in segments:
        sol = solve_ivp(
            lambda t, y: rhs(t, y, u, p),
            (0.0, duration),
            x,
            method="DOP853",
            rtol=RTOL,
            atol=ATOL,
        )
        assert sol.success, sol.message
        x = sol.y[:, -1]
        out.append(x)
    return np.array(out)


def linearization(p):
    """A, B of docs/model.md section 4 (friction entering through M^-1 at upright rest)."""
    p1 = p["J1"] + p["m2"] * p["l1"] ** 2
    p3 = p["m2"] * p["l1"] * p["c2"]
    p4 = p["J2"] + p["m2"] * p["c2"] ** 2
    p6 = p["m2"] * p["g"] * p["c2"]
    p7 = p["Kb"] * p["Kt"] / p["Rm"]
    p8 = p["Kt"] / p["Rm"]
    delta = p1 * p4 - p3**2
    a = np.array(
        [
            [0, 0, 1, 0],
            [0, 0, 0, 1],
            [0, -p3 * p6 / delta, -p4 * (p7 + p["b1"]) / delta, p3 * p["b2"] / delta],
            [0, p1 * p6 / delta, p3 * (p7 + p["b1"]) / delta, -p1 * p["b2"] / delta],
        ],
        dtype=float,
    )
    b = np.array([0, 0, p4 * p8 / delta, -p3 * p8 / delta], dtype=float)
    return a, b


def jacobian_fd(p, x0=(0.0, 0.0, 0.0, 0.0), u0=0.0, h=1e-6):
    """Central finite differences of rhs at (x0, u0): (df/dx, df/du)."""
    x0 = np.asarray(x0, dtype=float)
    a = np.empty((4, 4))
    for j in range(4):
        e = np.zeros(4)
        e[j] = h
        a[:, j] = (rhs(0, x0 + e, u0, p) - rhs(0, x0 - e, u0, p)) / (2 * h)
    b = (rhs(0, x0, u0 + h, p) - rhs(0, x0, u0 - h, p)) / (2 * h)
    return a, b
