"""Runs of the plant FMU against the scipy DOP853 reference and the conservation laws of docs/model.md section 3.3.

The accuracy target: theta1 and theta2 within 1e-8 rad of the
reference at every communication point.
"""

import math

import fmpy
import numpy as np
import pytest
from scipy.integrate import cumulative_simpson
from scipy.linalg import expm

import reference

ANGLE_TOL = 1e-8  # rad, the accuracy the plant is held to
RATE_TOL = 1e-7  # rad/s: velocities carry the angles' error times the ~10/s dynamics


def simulate(plant_dir, stop_time, h, **start_values):
    return fmpy.simulate_fmu(
        plant_dir,
        start_time=0.0,
        stop_time=stop_time,
        step_size=h,
        output_interval=h,
        start_values=start_values,
    )


def max_errors(t, theta_omega, sol):
    """Max |FMU - reference| of [theta1, theta2, omega1, omega2] over the points t."""
    return np.abs(theta_omega - sol.sol(t)[:4].T).max(axis=0)


def assert_on_reference(t, x, sol):
    err = max_errors(t, x, sol)
    assert err[:2].max() < ANGLE_TOL, f"angle errors {err[:2]}"
    assert err[2:].max() < RATE_TOL, f"rate errors {err[2:]}"
    return err[:2].max()


def states(result):
    return np.column_stack([result[n] for n in ("theta1", "theta2", "omega1", "omega2")])


@pytest.mark.parametrize("h", [1e-3, 1e-2], ids=["1ms", "10ms"])
def test_open_loop_fall_matches_the_reference(plant_dir, fall_reference, measured, h):
    res = simulate(plant_dir, 2.0, h)  # defaults: theta2_0 = 0.1, u = 0
    t = res["time"]
    np.testing.assert_allclose(t, np.arange(len(t)) * h, rtol=0, atol=1e-12)
    assert t[-1] == pytest.approx(2.0)
    measured[f"fall {h * 1e3:g} ms: max angle error [rad]"] = assert_on_reference(t, states(res), fall_reference)


def test_constant_voltage_from_hanging_rest_matches_the_reference(plant_dir, measured):
    res = simulate(plant_dir, 2.0, 1e-3, theta2_0=math.pi, u=1.0)
    sol = reference.simulate(reference.params(), [0.0, math.pi, 0.0, 0.0], 1.0, 2.0)
    measured["1 V from hanging rest: max angle error [rad]"] = assert_on_reference(res["time"], states(res), sol)
    assert res["theta1"][-1] > 1.0, "the arm must actually turn for the test to mean something"


def random_steps(seed, total=2.0, low=1e-4, high=5e-2):
    rng = np.random.default_rng(seed)
    steps = []
    while sum(steps) < total:
        steps.append(float(rng.uniform(low, high)))
    return steps


def test_variable_communication_steps_match_the_reference(new_plant, fall_reference, measured):
    plant = new_plant().initialize()
    t, out = plant.run(random_steps(seed=1))
    measured["variable steps: max angle error [rad]"] = assert_on_reference(t, out[:, :4], fall_reference)


def test_variable_steps_with_a_changing_input_match_the_reference(new_plant, measured):
    # u is held over each communication step (zero-order hold), as a master drives it
    steps = random_steps(seed=2)
    u = np.random.default_rng(3).uniform(-2.0, 2.0, len(steps))
    plant = new_plant().initialize(theta2_0=3.0)
    _, out = plant.run(steps, inputs=u)
    expected = reference.simulate_piecewise(reference.params(), [0.0, 3.0, 0.0, 0.0], list(zip(steps, u)))
    err = np.abs(out[1:, :4] - expected).max(axis=0)
    measured["variable steps, changing u: max angle error [rad]"] = err[:2].max()
    assert err[:2].max() < ANGLE_TOL and err[2:].max() < RATE_TOL, err


def test_start_time_other_than_zero(new_plant, fall_reference):
    # the model is autonomous: starting the clock at 100 s changes nothing
    plant = new_plant().initialize(start_time=100.0)
    t, out = plant.run([1e-3] * 2000)
    assert_on_reference(t - 100.0, out[:, :4], fall_reference)


def test_energy_is_conserved_without_losses(plant_dir, measured):
    # docs/model.md section 3: Kb = 0, b1 = b2 = 0, u = 0 conserve E = T + V exactly
    res = simulate(plant_dir, 10.0, 1e-3, Kb=0.0)
    e0 = reference.energy([0.0, 0.1, 0.0, 0.0], reference.params())
    assert res["energy"][0] == pytest.approx(e0, rel=1e-15)
    drift = np.abs(res["energy"] / e0 - 1.0).max()
    measured["energy drift over 10 s, lossless [relative]"] = drift
    assert drift < 1e-9
    assert np.ptp(res["theta2"]) > 6.0, "the pendulum swings through large angles"


def simpson_with_error(f, h):
    """Cumulative Simpson integral on the even points and its Richardson error estimate."""
    fine = cumulative_simpson(f, dx=h, initial=0.0)[::2]
    coarse = cumulative_simpson(f[::2], dx=2 * h, initial=0.0)
    return fine, np.abs(fine - coarse).max() / 15.0


def test_energy_balance_with_back_emf(plant_dir):
    # docs/model.md section 3: E(t) - E(0) = -integral (Kb Kt / Rm) omega1^2 dt, here with the FMU's
    # own omega1 at 1 ms. Composite Simpson's error on this smooth integrand is
    # estimated (Richardson, h vs 2h) at ~3e-13 J, and asserted below 1e-12 J; the
    # solver's error in E is ~tolerance * E ~ 1e-14 J. So 1e-11 J bounds the residual
    # with margin, yet is ~1e-7 of the ~7e-5 J dissipated and 6e-10 of E(0): a wrong
    # loss coefficient or a missing term would show by orders of magnitude.
    h = 1e-3
    res = simulate(plant_dir, 2.0, h)
    p = reference.params()
    dissipated, quad_err = simpson_with_error(p["Kb"] * p["Kt"] / p["Rm"] * res["omega1"] ** 2, h)
    assert quad_err < 1e-12
    assert dissipated[-1] > 1e-5, "the test needs a measurable loss"
    residual = res["energy"][::2] - res["energy"][0] + dissipated
    assert np.abs(residual).max() < 1e-11


def test_work_balance_with_input_and_friction(plant_dir):
    # dE/dt = tau1 omega1 - b1 omega1^2 - b2 omega2^2, integrated from the FMU's outputs,
    # and the same energy change from the reference's own quadrature (its 5th state)
    h, changes = 1e-3, {"b1": 1e-3, "b2": 2e-4}
    res = simulate(plant_dir, 2.0, h, theta2_0=2.0, u=1.5, **changes)
    power = res["tau1"] * res["omega1"] - changes["b1"] * res["omega1"] ** 2 - changes["b2"] * res["omega2"] ** 2
    work, quad_err = simpson_with_error(power, h)
    assert quad_err < 1e-12
    change = res["energy"][::2] - res["energy"][0]
    assert np.abs(change).max() > 1e-3, "the input must do measurable work"
    assert np.abs(change - work).max() < 1e-11
    sol = reference.simulate(reference.params(**changes), [0.0, 2.0, 0.0, 0.0], 1.5, 2.0)
    np.testing.assert_allclose(res["energy"] - res["energy"][0], sol.sol(res["time"])[4], rtol=0, atol=1e-11)


def test_pendulum_rises_almost_upright_after_the_fall(plant_dir):
    # docs/model.md section 3: from 0.1 rad it swings through the bottom and, with only back-emf loss,
    # peaks near 2 pi - 0.12 about 1.15 s after release
    res = simulate(plant_dir, 2.0, 1e-3)
    t, theta2 = res["time"], res["theta2"]
    assert theta2.min() >= 0.1 - 1e-12, "it falls forward, away from 0"
    k = np.argmax(np.where(t < 1.6, theta2, -np.inf))
    assert 2 * math.pi - 0.2 < theta2[k] < 2 * math.pi - 0.05
    assert 1.0 < t[k] < 1.3
    assert 0.0 < k < len(t) - 1 and theta2[k - 1] < theta2[k] > theta2[k + 1], "a true maximum"


@pytest.mark.parametrize("changes", [{}, {"b1": 1e-3, "b2": 2e-4}], ids=["table2", "friction"])
def test_linear_model_matches_the_matrix_exponential(new_plant, changes):
    # x(t) = expm(A t) x0 + integral expm(A s) ds B u, via the augmented matrix
    # [[A, B u], [0, 0]] with A, B from the docs/model.md section 4 formulas (not the FMU's)
    x0, u = [0.05, 0.02, -0.1, 0.05], 0.3
    a, b = reference.linearization(reference.params(**changes))
    aug = np.zeros((5, 5))
    aug[:4, :4], aug[:4, 4] = a, b * u
    plant = new_plant().initialize(
        linear=True, u=u, theta1_0=x0[0], theta2_0=x0[1], omega1_0=x0[2], omega2_0=x0[3], **changes
    )
    t, out = plant.run([1e-3] * 1000)
    expected = np.array([(expm(aug * tk) @ np.append(x0, 1.0))[:4] for tk in t])
    assert np.abs(expected[:, 1]).max() > 5.0, "the unstable mode has grown: nonlinear would differ"
    err = np.abs(out[:, :4] - expected).max(axis=0)
    assert err[:2].max() < ANGLE_TOL, err
    # velocities reach ~100 rad/s here: compare them relatively
    assert (err[2:] / np.abs(expected[:, 2:]).max(axis=0)).max() < 1e-11, err


def test_tolerance_parameter_sets_the_solver_accuracy(plant_dir, fall_reference):
    # a loose tolerance must give a visibly worse, but still tolerance-sized, result
    coarse = simulate(plant_dir, 2.0, 1e-2, tolerance=1e-6)
    fine = simulate(plant_dir, 2.0, 1e-2)
    err_coarse = max_errors(coarse["time"], states(coarse), fall_reference)[:2].max()
    err_fine = max_errors(fine["time"], states(fine), fall_reference)[:2].max()
    assert err_coarse > 100 * err_fine
    assert err_coarse < 1e-3
