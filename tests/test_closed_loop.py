"""The closed-loop master (rip.master), the dense metrics (rip.metrics) and the claim evaluator."""

import math

import numpy as np
import pytest

import rip
from rip import experiment, master, metrics

Q = {"Q1": (1, 1, 1, 1), "Q2": (15, 1, 1, 1), "Q3": (100, 20, 10, 1)}
POLES = [-2 + 1j, -2 - 1j, -5 + 3j, -5 - 3j]
# docs/model.md section 5, K with the exact A, B (6 significant digits)
MODEL_GAINS = {
    "pole_placement": [-1.12257, -56.5686, -1.24648, -7.09527],
    "lqr-Q1": [-1, -70.687, -1.61433, -9.51694],
    "lqr-Q2": [-3.87298, -87.9743, -3.04786, -11.8933],
    "lqr-Q3": [-10, -138.961, -6.92948, -18.9065],
    "dlqr-Q1": [-0.990608, -70.2911, -1.59983, -9.46272],
    "dlqr-Q2": [-3.83327, -87.4039, -3.01871, -11.8151],
    "dlqr-Q3": [-9.8671, -137.635, -6.84259, -18.7242],
}
DESIGNS = {"pole_placement": {"design": "pole_placement", "poles": POLES}}
DESIGNS.update({f"{d}-{n}": {"design": d, "q": q, "r": 1.0} for d in ("lqr", "dlqr") for n, q in Q.items()})


@pytest.fixture(scope="module")
def dlqr_q3():
    return rip.simulate(design="dlqr", q=Q["Q3"], r=1.0, x0=(0, 0.1, 0, 0), stop_time=10.0)


@pytest.mark.parametrize("name", list(DESIGNS))
def test_every_design_balances_the_pendulum_and_settles(name):
    run = rip.simulate(x0=(0, 0.1, 0, 0), stop_time=10.0, **DESIGNS[name])
    np.testing.assert_allclose(run.gains, MODEL_GAINS[name], rtol=2e-5)
    assert np.all(run.closed_loop_poles.real < 0)
    m = metrics.compute(run)
    # balanced: the pendulum never leaves the neighbourhood of upright and ends at rest there
    assert np.abs(run.plant["theta2"]).max() <= 0.1 + 1e-12
    assert np.abs(run.state[-1]).max() < 1e-4  # the slowest, lqr Q1, is at 4e-5 at 10 s
    assert m["settled"]
    for sig in ("theta1", "theta2"):
        assert 0 < m[f"{sig}_settling_time"] < 10.0


@pytest.mark.parametrize("ordering", master.ORDERINGS)
def test_both_orderings_balance_the_pendulum(ordering):
    run = rip.simulate(design="dlqr", x0=(0, 0.1, 0, 0), stop_time=10.0, ordering=ordering)
    m = metrics.compute(run)
    assert m["settled"] and m["theta2_settling_time"] < 3 and m["theta1_settling_time"] < 3
    assert np.abs(run.state[-1]).max() < 1e-6


def test_gauss_seidel_applies_u_of_the_same_sample(dlqr_q3):
    run = dlqr_q3
    np.testing.assert_allclose(run.controller["u"], -(run.state @ run.gains), rtol=1e-13, atol=1e-15)
    # the plant received that u: tau1 = Kt (u - Kb omega1) / Rm at each row
    tau = 0.01826 * (run.controller["u"] - 0.01826 * run.plant["omega1"]) / 2.5604
    np.testing.assert_allclose(run.plant["tau1"], tau, rtol=1e-12, atol=1e-15)


def test_jacobi_sees_the_plant_one_step_late():
    run = rip.simulate(design="dlqr", x0=(0, 0.1, 0, 0), stop_time=1.0, ordering="jacobi")
    u = run.controller["u"]
    # connectors start at 0: u is 0 at t0 and t1, then the output at t_k is -K x(t_k-1)
    assert u[0] == 0.0 and u[1] == 0.0
    np.testing.assert_allclose(u[2:], -(run.state[1:-1] @ run.gains), rtol=1e-13, atol=1e-15)
    # and the plant ran the first two steps open loop: it starts to fall
    assert run.plant["theta2"][2] > 0.1


def test_jacobi_ivp_starts_from_the_initialized_outputs(dlqr_q3):
    run = rip.simulate(design="dlqr", x0=(0, 0.1, 0, 0), stop_time=1.0, ordering="jacobi-ivp")
    u = run.controller["u"]
    # initial value propagation: u(t0) = -K x(t0) before the first step ...
    np.testing.assert_allclose(u[0], -(run.state[0] @ run.gains), rtol=1e-13)
    # ... then Jacobi: the output at t_k (k >= 1) is -K x(t_k-1), one step late
    np.testing.assert_allclose(u[1:], -(run.state[:-1] @ run.gains), rtol=1e-13, atol=1e-15)
    # the plant's first step ran with u(t0), as in the delay-free ordering: the same FMU
    # computation from the same state and input, so bit for bit; the second step differs
    np.testing.assert_array_equal(run.state[:2], dlqr_q3.state[:2])
    assert run.state[2, 1] != dlqr_q3.state[2, 1]
    # the plant step from t_k ran with the u the controller output at t_k: tau1 row k+1
    # is Kt (u_k - Kb omega1_k+1) / Rm
    tau = 0.01826 * (u[:-1] - 0.01826 * run.plant["omega1"][1:]) / 2.5604
    np.testing.assert_allclose(run.plant["tau1"][1:], tau, rtol=1e-12, atol=1e-15)


def test_result_records_every_output_of_both_fmus(dlqr_q3, tmp_path):
    run = dlqr_q3
    assert run.plant.dtype.names == ("theta1", "theta2", "omega1", "omega2", "tau1", "current", "energy",
                                     "u_applied", "theta1_meas", "theta2_meas")
    assert run.controller.dtype.names == ("u", "effort", "cost", "mode", "energy_error", "switch_time",
                                          "theta1_hat", "theta2_hat", "omega1_hat", "omega2_hat",
                                          "qp_status", "qp_iterations", "qp_solve_time")
    assert set(run.controller["mode"]) == {1.0}  # strategy balance: always balancing
    assert len(run.time) == 10001 and run.time[-1] == 10.0
    np.testing.assert_allclose(np.diff(run.time), 1e-3, rtol=1e-9)
    assert run.settings["design"] == "dlqr"
    assert run.calculated["controller.ctrb_rank"] == 4
    assert abs(run.calculated["plant.A_4_2"] - 57.626008) < 1e-5
    path = run.to_csv(tmp_path / "run.csv")
    data = np.genfromtxt(path, delimiter=",", names=True, deletechars="")
    assert data.dtype.names[0] == "time" and "plant.theta2" in data.dtype.names and "controller.u" in data.dtype.names
    np.testing.assert_array_equal(data["plant.theta2"], run.plant["theta2"])  # %.17g round-trips


def test_parameters_by_name_reach_the_fmus():
    run = rip.simulate(design="manual", gains=MODEL_GAINS["dlqr-Q3"], x0=(0.05, -0.08, 0, 0.1), stop_time=0.01,
                       plant_parameters={"b1": 1e-4}, controller_parameters={"u_max": 2.0})
    np.testing.assert_array_equal(run.gains, MODEL_GAINS["dlqr-Q3"])
    assert tuple(run.state[0]) == (0.05, -0.08, 0, 0.1)
    assert np.abs(run.controller["u"]).max() == 2.0  # the limit is active from the start
    assert abs(run.calculated["plant.A_3_3"] + 0.0526713) > 1e-3  # friction entered the linearization


@pytest.mark.parametrize("engine", ["fmpy", "native"])
def test_an_unknown_name_is_the_same_error_on_both_engines_with_the_closest_names(engine):
    """A misspelt parameter: UnknownVariable (a SimulationError and a KeyError) on either engine,
    naming the component, the name and the closest names it has, or all of them."""
    with pytest.raises(master.UnknownVariable) as e:
        rip.simulate(controller_parameters={"q9": 1.0}, stop_time=0.01, engine=engine)
    assert isinstance(e.value, master.SimulationError) and isinstance(e.value, KeyError)
    assert str(e.value).startswith("controller has no parameter or input 'q9': did you mean q1 or q2 or q3 or q4?")
    with pytest.raises(master.UnknownVariable, match="its parameters and inputs are .*theta2_0") as e:
        rip.simulate(plant_parameters={"zzzz": 1.0}, stop_time=0.01, engine=engine)
    assert str(e.value).startswith("plant has no parameter or input 'zzzz'")


BAD_ARGUMENTS = [
    (dict(step=0.0), r"step = 0.0: must be a positive number of seconds"),
    (dict(step=-1e-3), r"step = -0.001: must be a positive number of seconds"),
    (dict(step=float("nan")), r"step = nan: must be a finite number of seconds"),
    (dict(stop_time=float("inf")), r"stop_time = inf: must be a finite number of seconds"),
    (dict(stop_time="10"), r"stop_time = '10': must be a number \(in s\)"),
    (dict(start_time=1.0, stop_time=0.5), r"stop_time = 0.5 must be after start_time = 1.0"),
    (dict(stop_time=1e300), r"stop_time - start_time = 1e\+300 over step = 0.001 is more than 1e\+12 steps"),
    (dict(step=5e-324), r"stop_time - start_time = 0.01 over step = 5e-324 is more than 1e\+12 steps"),
    (dict(x0=(0, 0.1)), r"x0 = \(0, 0.1\): must be 4 numbers \(theta1, theta2, omega1, omega2"),
    (dict(x0="abcd"), r"x0 = 'abcd': must be 4 numbers"),
    (dict(design="lqr", q=(1, 2, 3)), r"q = \(1, 2, 3\): must be 4 numbers \(the diagonal of Q\)"),
    (dict(design="lqr", r="x"), r"r = 'x': must be a number \(the weight R of u\)"),
    (dict(design="pole_placement", poles=(-1, -2)), r"poles = \(-1, -2\): must be 4 numbers"),
    (dict(design="manual", gains=[[1, 2], [3, 4]]), r"gains = \[\[1, 2\], \[3, 4\]\]: must be 4 numbers"),
    (dict(plant_parameters={"m2": "heavy"}), r"plant.m2 = 'heavy': m2 is a Real parameter, expected a number"),
    (dict(plant_parameters={"m2": True}), r"plant.m2 = True: m2 is a Real parameter, expected a number"),
    (dict(set_point=(0.5,)), r"set_point = \(0.5,\): must be 2 numbers \(the value in rad and the time in s\)"),
    (dict(set_point="0.5@2"), r"set_point = '0.5@2': must be 2 numbers"),
    (dict(set_point=(float("nan"), 1.0)), r"set_point = \(nan, 1.0\): the value and the time must be finite"),
    (dict(plant_parameters=[("m2", 0.03)]), r"plant_parameters = \[\('m2', 0.03\)\]: must be a mapping"),
    (dict(controller_parameters={"strategy": 1.5}),
     r"controller.strategy = 1.5: strategy is an Enumeration parameter, expected an integer or item name"),
    (dict(controller_parameters={"strategy": "fly"}),
     r"controller.strategy = 'fly': must be one of \['balance', 'swing_up'\]"),
]


@pytest.mark.parametrize("engine", ["fmpy", "native"])
@pytest.mark.parametrize("arguments, message", BAD_ARGUMENTS)
def test_a_bad_argument_is_the_same_value_error_on_both_engines_naming_it(engine, arguments, message):
    """Before any FMU runs: the argument or variable, what was given and what it must be."""
    with pytest.raises(ValueError, match=message):
        rip.simulate(**{"stop_time": 0.01, **arguments}, engine=engine)


def test_bad_parameters_fail_with_the_fmu_log():
    with pytest.raises(master.SimulationError, match="initialize controller") as e:
        rip.simulate(design="lqr", r=-1.0, stop_time=0.01)
    assert "r" in str(e.value).split("\n", 1)[1]  # the FMU's own message follows
    with pytest.raises(KeyError, match="no parameter or input 'nonsense'"):
        rip.simulate(plant_parameters={"nonsense": 1}, stop_time=0.01)
    with pytest.raises(ValueError, match="calculatedParameter"):
        rip.simulate(controller_parameters={"K1": 1}, stop_time=0.01)
    with pytest.raises(ValueError, match="design"):
        rip.simulate(design="bang-bang", stop_time=0.01)
    with pytest.raises(ValueError, match="multiple"):
        rip.simulate(stop_time=0.0105)


def test_fmu_warnings_reach_the_result_log():
    run = rip.simulate(step=2e-3, stop_time=0.1)  # steps over the 1 ms sample instants
    assert any("steps over the sample instant" in line for line in run.log)
    assert rip.simulate(stop_time=0.1).log == []


def test_each_fmu_is_extracted_once():
    assert master.load(master.PLANT_FMU) is master.load(master.PLANT_FMU)


# Dense metrics on an analytic signal, against root finding on the exact function.

def _damped(t):
    return 0.1 * np.exp(-2 * t) * np.cos(6 * t), 0.1 * np.exp(-2 * t) * (-2 * np.cos(6 * t) - 6 * np.sin(6 * t))


def test_hermite_metrics_against_the_exact_signal():
    from scipy.optimize import brentq, minimize_scalar

    t = np.linspace(0, 5, 5001)
    y = metrics.Hermite(t, *_damped(t))
    f = lambda s: _damped(s)[0]  # noqa: E731
    fine = np.linspace(0, 5, 500001)
    # settling: the last exit from |y| <= 0.002 (bracketed on a fine grid, then brentq)
    outside = np.flatnonzero(np.abs(f(fine)) > 0.002)[-1]
    lo, hi = fine[outside], fine[outside + 1]
    exact = brentq(lambda s: abs(f(s)) - 0.002, lo, hi, xtol=1e-15)
    assert abs(metrics.settling_time(y) - exact) < 1e-9
    # overshoot after the first zero (pi / 12) and its time
    zero = math.pi / 12
    res = minimize_scalar(f, bounds=(zero, zero + math.pi / 6), method="bounded", options={"xatol": 1e-12})
    m = metrics.pendulum_metrics(y)
    assert abs(m["first_zero"] - zero) < 1e-10
    assert abs(m["overshoot"] - abs(res.fun)) < 1e-10
    # 90 % -> 10 % fall
    t90 = brentq(lambda s: f(s) - 0.09, 0, zero)
    t10 = brentq(lambda s: f(s) - 0.01, 0, zero)
    assert abs(m["rise_time"] - (t10 - t90)) < 1e-9
    # dense evaluation itself
    assert np.abs(y(fine[:-1]) - f(fine[:-1])).max() < 1e-11


def test_settling_time_edge_cases():
    t = np.linspace(0, 1, 11)
    inside = metrics.Hermite(t, np.full(11, 0.001), np.zeros(11))
    assert metrics.settling_time(inside) == 0.0
    outside = metrics.Hermite(t, np.full(11, 0.01), np.zeros(11))
    assert np.isnan(metrics.settling_time(outside))
    # a bump between samples: both samples inside the band, the interpolant not
    bump = metrics.Hermite(np.array([0.0, 1.0, 2.0]), np.array([0.0, 0.0, 0.0]), np.array([0.03, 0.0, 0.0]))
    assert 0 < metrics.settling_time(bump) < 1.0


# The claim evaluator: it must be able to say no.

def _metrics(**changes):
    base = {
        "FSF": {"theta2_settling_time": 2.6, "theta1_settling_time": 3.1, "theta1_peak": 0.54, "theta2_overshoot": 0.043},
        "LQR Q1": {"theta2_settling_time": 2.6, "theta1_settling_time": 6.4, "theta1_peak": 0.53, "theta2_overshoot": 0.031},
        "LQR Q2": {"theta2_settling_time": 2.0, "theta1_settling_time": 2.7, "theta1_peak": 0.38, "theta2_overshoot": 0.043},
        "LQR Q3": {"theta2_settling_time": 1.6, "theta1_settling_time": 2.0, "theta1_peak": 0.28, "theta2_overshoot": 0.045},
    }
    for key, value in changes.items():
        run, metric = key.split("__")
        base[run.replace("_", " ")][metric] = value
    return base


def test_claims_hold_on_the_papers_pattern():
    assert [c.holds for c in experiment.evaluate_claims(_metrics())] == [True, True, True]


@pytest.mark.parametrize(
    "changes, failing",
    [
        ({"LQR_Q2__theta2_settling_time": 2.7}, {0}),  # Q2 slower than Q1 for the pendulum
        ({"LQR_Q3__theta1_settling_time": 2.8}, {0}),  # Q3 slower than Q2 for the arm
        ({"LQR_Q1__theta1_settling_time": float("nan")}, set()),  # Q1 never settles: ranked slowest
        ({"FSF__theta1_settling_time": 1.9}, {1}),  # FSF settles the arm faster
        ({"LQR_Q3__theta2_settling_time": float("nan")}, {0, 1}),  # LQR Q3 never settles
        ({"LQR_Q3__theta1_peak": 0.6}, {2}),  # higher arm peak
        ({"LQR_Q3__theta2_overshoot": 0.04}, {2}),  # lower pendulum overshoot
    ],
)
def test_claims_fail_when_the_numbers_say_so(changes, failing):
    claims = experiment.evaluate_claims(_metrics(**changes))
    assert {i for i, c in enumerate(claims) if not c.holds} == failing
