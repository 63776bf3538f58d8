"""design = mpc: the controller FMU's model predictive control.

Oracles: the DLQR controller of the same weights (without an active constraint the MPC's
move is the DLQR move), and the same QP built here from the design model (scipy's ZOH and
discrete Riccati solution) and solved by another solver (quadprog's dual active-set method,
through qpsolvers).
"""

import threading

import numpy as np
import pytest
import qpsolvers
import scipy.linalg
from fmpy.fmi2 import FMU2Slave

import fmi_raw
import rip
from controller_helpers import DESIGN, Q3, TABLE2, Controller, extracted, fmi2Error, fmi2Warning, linearize
from fmi3_support import CONTROLLER_FMU3, Fmi3

MPC = {"design": DESIGN["mpc"]}


def independent_first_move(x, q=Q3, r=1.0, ts=1e-3, horizon=20, u_max=np.inf, theta1_max=np.inf,
                           slack_penalty=1e4):
    """The first move of the documented MPC problem (docs/mpc.md), built from scipy's model and
    Riccati solution and solved by quadprog: moves u[0..N) and slacks s[1..N]."""
    a, b = linearize(TABLE2)
    n = 4
    m = scipy.linalg.expm(np.block([[a, b], [np.zeros((1, 5))]]) * ts)
    ad, bd = m[:n, :n], m[:n, n:]
    qm, rm = np.diag(q), np.array([[r]])
    p = scipy.linalg.solve_discrete_are(ad, bd, qm, rm)
    # x[k] = ad^k x + sum_j ad^(k-1-j) bd u[j]
    phi = [np.linalg.matrix_power(ad, k) for k in range(horizon + 1)]
    gamma = []
    for k in range(horizon + 1):
        g = np.zeros((n, horizon))
        for j in range(k):
            g[:, j] = (phi[k - 1 - j] @ bd).ravel()
        gamma.append(g)
    soft = np.isfinite(theta1_max)
    ns = horizon if soft else 0
    nz = horizon + ns
    hess = np.zeros((nz, nz))
    lin = np.zeros(nz)
    hess[:horizon, :horizon] = 2 * r * np.eye(horizon)
    for k in range(1, horizon + 1):
        w = p if k == horizon else qm
        hess[:horizon, :horizon] += 2 * gamma[k].T @ w @ gamma[k]
        lin[:horizon] += 2 * gamma[k].T @ w @ phi[k] @ x
    rows, bounds = [], []
    if np.isfinite(u_max):
        for j in range(horizon):
            for sign in (1, -1):
                row = np.zeros(nz)
                row[j] = sign
                rows.append(row)
                bounds.append(u_max)
    if soft:
        hess[horizon:, horizon:] = 2 * slack_penalty * np.eye(ns)
        lin[horizon:] = slack_penalty
        for k in range(1, horizon + 1):
            for sign in (1, -1):
                row = np.zeros(nz)
                row[:horizon] = sign * gamma[k][0]
                row[horizon + k - 1] = -1
                rows.append(row)
                bounds.append(theta1_max - sign * (phi[k] @ x)[0])
            row = np.zeros(nz)
            row[horizon + k - 1] = -1
            rows.append(row)
            bounds.append(0.0)
    z = qpsolvers.solve_qp(0.5 * (hess + hess.T), lin, np.array(rows), np.array(bounds), solver="quadprog")
    assert z is not None
    return z[0]


def controller(**params):
    c = Controller(logging_on=True)
    c.initialize(**{**MPC, **params})
    return c


def test_without_active_constraints_the_move_is_the_dlqr_move_in_closed_loop():
    """A small release and no voltage limit: every sample's u is the DLQR controller's u."""
    common = dict(x0=(0, 0.02, 0, 0), stop_time=2.0, q=Q3, r=1.0)
    mpc = rip.simulate(design="mpc", controller_parameters={"u_max": 50.0, "theta1_max": 1.0}, **common)
    dlqr = rip.simulate(design="dlqr", controller_parameters={"u_max": 50.0}, **common)
    assert np.all(mpc.controller["qp_status"] == 1)  # unconstrained: no QP needed
    np.testing.assert_allclose(mpc.controller["u"], dlqr.controller["u"], rtol=0, atol=1e-9)
    assert np.max(np.abs(mpc.controller["u"])) > 1.0  # the loop does act


@pytest.mark.parametrize("options", [
    {"set_point": (0.3, 0.5)},
    {"controller_parameters": {"estimator": "kalman"}},  # the MPC plans from the estimate
    {"controller_parameters": {"estimator": "derivative_filter"}, "set_point": (-0.2, 0.3)},
])
def test_with_the_set_point_and_output_feedback_the_unconstrained_mpc_is_the_dlqr(options):
    """The MPC takes the set-point and the estimators as the other designs do: with no active
    bound, its u is the DLQR controller's at every sample."""
    extra = dict(options.get("controller_parameters", {}))
    common = dict(x0=(0, 0.02, 0, 0), stop_time=1.5, set_point=options.get("set_point"))
    mpc = rip.simulate(design="mpc", controller_parameters={"u_max": 50.0, "theta1_max": 2.0, **extra}, **common)
    dlqr = rip.simulate(design="dlqr", controller_parameters={"u_max": 50.0, **extra}, **common)
    assert np.all(mpc.controller["qp_status"] == 1)
    np.testing.assert_allclose(mpc.controller["u"], dlqr.controller["u"], rtol=0, atol=1e-9)
    if "set_point" in options:
        assert abs(mpc.plant["theta1"][-1] - options["set_point"][0]) < 0.05  # on its way to the set-point


@pytest.mark.parametrize("theta1_max", [np.inf, 0.15])
def test_with_active_constraints_the_first_move_is_the_independent_qp_optimum(theta1_max):
    """At 100 states over the region of interest: the FMU's u equals quadprog's optimum to 1e-6,
    keeps |u| <= u_max, and the constraints are active at most of them."""
    rng = np.random.default_rng(20)
    u_max = 6.0
    c = controller(u_max=u_max, theta1_max=theta1_max, horizon=20)
    active = 0
    try:
        for _ in range(100):
            x = rng.uniform([-0.3, -0.25, -2.0, -3.0], [0.3, 0.25, 2.0, 3.0])
            c.set_inputs(x)
            u = c.u()
            (status,) = c.integer("qp_status")
            assert status in (1, 2), (x, status, c.messages)
            assert abs(u) <= u_max
            expected = independent_first_move(x, u_max=u_max, theta1_max=theta1_max)
            assert abs(u - expected) <= 1e-6, (x, u, expected)
            active += status == 2
    finally:
        c.free()
    assert active >= 50


def test_the_prediction_period_and_the_horizon_are_honoured():
    """mpc_block = 5 predicts on the model sampled at 5 ms: K1..K4 are the DLQR gain at 5 ms and
    the move is that QP's optimum, at a state where the arm bound is active and where the move
    changes with the prediction period and with the horizon."""
    x = np.array([-0.017, 0.029, -0.394, -0.093])
    bounds = dict(u_max=6.0, theta1_max=0.06)
    c = controller(horizon=30, mpc_block=5, **bounds)
    try:
        a, b = linearize(TABLE2)
        m = scipy.linalg.expm(np.block([[a, b], [np.zeros((1, 5))]]) * 5e-3)
        ad, bd = m[:4, :4], m[:4, 4:]
        p = scipy.linalg.solve_discrete_are(ad, bd, np.diag(Q3), np.eye(1))
        k = np.linalg.solve(1 + bd.T @ p @ bd, bd.T @ p @ ad).ravel()
        np.testing.assert_allclose(c.gains(), k, rtol=1e-8)
        c.set_inputs(x)
        u = c.u()
        assert c.integer("qp_status") == [2]
        expected = independent_first_move(x, ts=5e-3, horizon=30, **bounds)
        assert abs(u - expected) <= 1e-6
        assert abs(expected - independent_first_move(x, ts=1e-3, horizon=30, **bounds)) > 1e-2
        assert abs(expected - independent_first_move(x, ts=5e-3, horizon=10, **bounds)) > 1e-2
    finally:
        c.free()


def test_the_closed_loop_balances_within_the_voltage_limit_solving_qps_while_it_is_active():
    """From 0.15 rad at 6 V (the DLQR move would be 20 V): |u| <= 6 V at every sample, QPs solved
    while the limit is active, the pendulum balanced, and the QP statistics reported."""
    run = rip.simulate(design="mpc", x0=(0, 0.15, 0, 0), stop_time=3.0, controller_parameters={"u_max": 6.0})
    u, status = run.controller["u"], run.controller["qp_status"]
    assert np.max(np.abs(u)) <= 6.0
    assert np.count_nonzero(np.abs(u) == 6.0) > 10
    assert np.count_nonzero(status == 2) > 10 and not np.any(status == 3)
    assert abs(run.plant["theta2"][-1]) < 2e-3
    assert np.all(run.controller["qp_iterations"][status == 2] > 0)
    assert np.all(run.controller["qp_iterations"][status == 1] == 0)
    assert np.all(run.controller["qp_solve_time"][status >= 1] > 0)


def test_a_long_horizon_catches_a_release_the_clipped_dlqr_loses():
    """At 6 V from 0.2 rad the clipped DLQR lets the pendulum fall; the MPC of the same weights
    with a 0.4 s horizon (10 steps of 40 ms, the design-space maps') catches it (docs/mpc.md
    measures both limits)."""
    common = dict(x0=(0, 0.2, 0, 0), stop_time=4.0)
    dlqr = rip.simulate(design="dlqr", controller_parameters={"u_max": 6.0}, **common)
    mpc = rip.simulate(design="mpc", controller_parameters={"u_max": 6.0, "horizon": 10, "mpc_block": 40}, **common)
    assert np.max(np.abs(dlqr.plant["theta2"])) > np.pi / 2
    assert np.max(np.abs(mpc.plant["theta2"])) < 0.5 and abs(mpc.plant["theta2"][-1]) < 2e-3
    assert np.max(np.abs(mpc.controller["u"])) <= 6.0


def test_a_solve_cut_short_falls_back_to_the_limited_dlqr_move_with_a_warning():
    c = controller(u_max=6.0, qp_max_iterations=1)
    try:
        x = [0.0, 0.2, 0.0, 0.0]
        c.set_inputs(x)
        u = c.u()
        assert c.integer("qp_status") == [3]
        k = c.gains()
        assert u == pytest.approx(np.clip(-k @ x, -6, 6), abs=1e-12)
        assert c.step(0.0, 1e-3) == fmi2Warning
        warnings = [m for s, _, m in c.messages if s == fmi2Warning]
        assert any("sample 0" in m and "MaxIterations" in m and "DLQR move" in m for m in warnings), warnings
    finally:
        c.free()


@pytest.mark.parametrize(("theta2", "reason"), [(1e308, "the QP data overflow for this state"),
                                                (1e300, "Clarabel ended with status")])
def test_a_state_the_qp_cannot_take_falls_back_to_the_limited_move(theta2, reason):
    """A huge state: the QP's data overflow, or Clarabel fails on them; u is the DLQR move
    limited to +-6 V, reported as a fallback, with the reason in the step's warning."""
    c = controller(u_max=6.0)
    try:
        c.set_inputs([0.0, theta2, 0.0, 0.0])
        assert c.u() == 6.0
        assert c.integer("qp_status") == [3]
        c.step(0.0, 1e-3)  # refused: the cost integral overflows; the warning comes first
        warnings = [m for s, _, m in c.messages if s == fmi2Warning]
        assert any(reason in m and "sample 0" in m for m in warnings), c.messages
    finally:
        c.free()


@pytest.mark.parametrize(
    ("name", "value", "reason"),
    [
        ("horizon", 0, "parameter horizon = 0"),
        ("horizon", 1001, "parameter horizon = 1001"),
        ("mpc_block", 0, "parameter mpc_block = 0"),
        ("theta1_max", -1.0, "parameter theta1_max = -1"),
        ("slack_penalty", 0.0, "parameter slack_penalty = 0"),
        ("qp_max_iterations", 0, "parameter qp_max_iterations = 0"),
        ("integral_action", True, "integral_action = true requires design = dlqr"),
    ],
)
def test_bad_mpc_parameters_are_refused_naming_them(name, value, reason):
    c = Controller(logging_on=True)
    try:
        c.setup()
        c.set(design=5)
        if name == "integral_action":
            c.fmu.setBoolean([c.vr[name]], [value])
        else:
            c.set(**{name: value})
        assert c.exit_init() == fmi2Error
        assert any(reason in m for _, _, m in c.messages), c.messages
    finally:
        c.free()


def _fmi2_loop(steps, state_at=None, start_state=None):
    """The FMI 2.0 loop (plant, then the MPC controller at 6 V): u at every step; optionally the
    FMU states of both after `state_at` steps, or a start from such states."""
    unzip_c, md_c = extracted()
    plant_path = rip.master.ROOT / "dist" / "RotaryInvertedPendulum.fmu"
    unzip_p, md_p = fmi_raw.extracted(plant_path)
    vr_p = {v.name: v.valueReference for v in md_p.modelVariables}
    vr_c = {v.name: v.valueReference for v in md_c.modelVariables}
    plant = FMU2Slave(guid=md_p.guid, unzipDirectory=unzip_p, modelIdentifier=md_p.coSimulation.modelIdentifier,
                      instanceName="plant")
    ctl = FMU2Slave(guid=md_c.guid, unzipDirectory=unzip_c, modelIdentifier=md_c.coSimulation.modelIdentifier,
                    instanceName="controller")
    state = ["theta1", "theta2", "omega1", "omega2"]
    us, saved = [], None
    try:
        for f in (plant, ctl):
            f.instantiate()
            f.setupExperiment(startTime=0.0)
            f.enterInitializationMode()
        plant.setReal([vr_p["theta2_0"]], [0.2])
        ctl.setInteger([vr_c["design"]], [5])
        ctl.setReal([vr_c["u_max"]], [6.0])
        for f in (plant, ctl):
            f.exitInitializationMode()
        first = 0
        if start_state is not None:
            plant.setFMUstate(plant.deSerializeFMUstate(start_state[0]))
            ctl.setFMUstate(ctl.deSerializeFMUstate(start_state[1]))
            first = start_state[2]
        for k in range(first, steps):
            if k == state_at:
                saved = (plant.serializeFMUstate(plant.getFMUstate()), ctl.serializeFMUstate(ctl.getFMUstate()), k)
            t = k * 1e-3
            ctl.setReal([vr_c[s] for s in state], plant.getReal([vr_p[s] for s in state]))
            u, = ctl.getReal([vr_c["u"]])
            status, = ctl.getInteger([vr_c["qp_status"]])
            plant.setReal([vr_p["u"]], [u])
            us.append((u, status))
            plant.doStep(t, 1e-3)
            ctl.doStep(t, 1e-3)
    finally:
        for f in (plant, ctl):
            f.terminate()
            f.freeInstance()
    return us, saved


def test_the_mpc_loop_replays_bit_for_bit_from_an_fmu_state_and_across_threads():
    """Save both FMUs' states at 0.1 s, run on; start again from the serialized states: the same
    u bits and statuses. Two loops in two threads at once give the bits of one alone."""
    full, saved = _fmi2_loop(400, state_at=100)
    assert any(status == 2 for _, status in full[100:])  # the QP is at work after the save
    replay, _ = _fmi2_loop(400, start_state=saved)
    assert [(np.float64(u).tobytes(), s) for u, s in replay] == [(np.float64(u).tobytes(), s) for u, s in full[100:]]
    results = [None, None]

    def run(i):
        results[i] = _fmi2_loop(400)[0]

    threads = [threading.Thread(target=run, args=(i,)) for i in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert results[0] == full and results[1] == full


def test_fmi3_runs_the_same_mpc_as_fmi2_and_replays_from_its_state():
    """The FMI 3.0 controller computes the FMI 2.0 controller's moves bit for bit, and an FMU state
    taken mid-run restores them."""
    values = {"design": 5, "u_max": 6.0}
    c3 = Fmi3(CONTROLLER_FMU3, "mpc3")
    c2 = controller(u_max=6.0)
    rng = np.random.default_rng(3)
    try:
        c3.initialize(values)
        states = rng.uniform([-0.3, -0.25, -2, -3], [0.3, 0.25, 2, 3], size=(20, 4))
        names = ["theta1", "theta2", "omega1", "omega2"]
        moves3 = []
        for k, x in enumerate(states):
            c3.fmu.setFloat64(c3.vr(names), list(x))
            c2.set_inputs(x)
            (u3,) = c3.fmu.getFloat64(c3.vr(["u"]))
            assert u3 == c2.u()
            moves3.append(u3)
            if k == 9:
                snapshot = c3.fmu.getFMUState()
            c3.fmu.doStep(k * 1e-3, 1e-3)
            c2.step(k * 1e-3, 1e-3)
        c3.fmu.setFMUState(snapshot)
        for k, (x, u) in enumerate(zip(states[9:], moves3[9:]), start=9):
            c3.fmu.setFloat64(c3.vr(names), list(x))
            assert c3.fmu.getFloat64(c3.vr(["u"]))[0] == u
            c3.fmu.doStep(k * 1e-3, 1e-3)
    finally:
        c3.free()
        c2.free()


def test_the_single_run_cli_balances_under_the_limit_and_reports_the_solves(tmp_path):
    from rip.__main__ import main

    out = tmp_path / "mpc"
    main(["--design", "mpc", "--stop-time", "2", "--out", str(out)])
    report = (out / "report.md").read_text()
    assert "## MPC solves" in report
    assert "QP solved:" in report and "time per QP" in report
    assert "controller.u_max = 6 V" in report
    trajectory = np.genfromtxt(out / "trajectory_mpc.csv", delimiter=",", names=True)
    assert np.max(np.abs(trajectory["controlleru"])) <= 6.0
    assert "controllerqp_status" in trajectory.dtype.names


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--design", "dlqr", "--horizon", "30"], "--horizon is for --design mpc"),
        (["--horizon", "30"], "give --design too"),
        (["--design", "mpc", "--horizon", "0"], "--horizon 0: the MPC predicts 1 to 1000 steps"),
    ],
)
def test_the_cli_refuses_mpc_options_it_cannot_honour(argv, message, capsys):
    from rip.__main__ import parse_args

    with pytest.raises(SystemExit):
        parse_args(argv)
    assert message in capsys.readouterr().err


def test_the_cli_honours_a_given_voltage_limit_and_horizon():
    from rip.__main__ import parse_args

    given = parse_args(["--design", "mpc", "--horizon", "40", "--set", "controller.u_max=10"])
    assert given.controller_parameters == {"u_max": 10.0, "horizon": 40}
    assert given.warnings == []
    rig = parse_args(["--design", "mpc", "--rig", "qube-servo-2"])
    assert "u_max" not in rig.controller_parameters  # the rig's 10 V
    default = parse_args(["--design", "mpc"])
    assert default.controller_parameters == {"u_max": 6.0}
    assert any("u_max = 6 V" in w for w in default.warnings)
