"""The plant's Model Exchange interface.

- fmpy's own Model Exchange simulation (CVode, and its forward Euler) reproduces the
  Co-Simulation trajectory of the same FMU: the 2 s fall from theta2_0 = 0.1, and a run
  with the constant input u = 1 V;
- fmpy.validate_fmu finds no problem in either FMU;
- the Model Exchange state machine driven call by call through fmpy.fmi2.FMU2Model, with
  the state derivatives checked against an independent numpy right-hand side
  (docs/model.md section 3, conformance_support.rhs);
- wrong-interface calls: fmi2DoStep on a Model Exchange instance, the Model Exchange
  functions on a Co-Simulation instance, and the controller (Co-Simulation only) asked
  for a Model Exchange instance. These run in a child process (a crash fails the test).

Accuracy bounds. The Co-Simulation plant integrates with its internal Dormand-Prince
5(4) at tolerance 1e-12 (parameter `tolerance`): measured against a DOP853 reference at
1e-12 it is good to ~4e-11 over the fall. CVode at relative_tolerance = 1e-10 (fmpy sets
the absolute tolerance from it and the nominals, 1) accumulates a global error of up to
~3e-7 of the signal's peak over the 2 s fall (measured, scaled by max(1, max |y|):
theta1 3.3e-8, theta2 5.7e-8, omega1 2.6e-7, omega2 8.3e-8; with u = 1 V at most 1.1e-7),
so the difference ME - CS is CVode's error. The bound is 1e-6 * max(1, max |y|) per
variable (about 4x margin on the worst one, omega1), and the difference must shrink when
CVode's tolerance is tightened to 1e-12 (it does, by ~20x), which shows where it comes from.
"""

from __future__ import annotations

import math
from ctypes import c_double

import fmpy
import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Model, FMU2Slave
from fmpy.validation import validate_fmu

import conformance_support as cs

PLANT_OUTPUTS = list(cs.PLANT_OUTPUTS)
# fmpy's simulate_fmu(output_interval) grid
GRID = 1e-3
CVODE_BOUND = 1e-6


def plant_dir() -> str:
    return str(cs.unzipped("plant"))


def simulate(fmi_type, stop_time=2.0, **kwargs):
    return fmpy.simulate_fmu(
        plant_dir(),
        fmi_type=fmi_type,
        stop_time=stop_time,
        output_interval=GRID,
        output=PLANT_OUTPUTS,
        **kwargs,
    )


def scaled_differences(a, b, names=PLANT_OUTPUTS):
    """max |a - b| / max(1, max |b|) per variable, on the common time grid."""
    assert len(a) == len(b) and np.array_equal(a["time"], b["time"])
    return {n: float(np.max(np.abs(a[n] - b[n])) / max(1.0, float(np.max(np.abs(b[n]))))) for n in names}


@pytest.fixture(scope="module")
def co_simulation_fall():
    return simulate("CoSimulation")


def constant_input(u, stop_time=2.0):
    return np.array([(0.0, u), (stop_time, u)], dtype=[("time", np.float64), ("u", np.float64)])


def test_cvode_reproduces_the_co_simulation_fall(co_simulation_fall):
    me = simulate("ModelExchange", solver="CVode", relative_tolerance=1e-10)
    differences = scaled_differences(me, co_simulation_fall)
    print("ME(CVode 1e-10) - CS, scaled:", {k: f"{v:.2e}" for k, v in differences.items()})
    assert max(differences.values()) < CVODE_BOUND, differences
    # the fall of docs/model.md section 3.3: the pendulum passes the bottom and rises on the other side
    theta2 = co_simulation_fall["theta2"]
    assert 2 * math.pi - 0.2 < theta2.max() < 2 * math.pi, theta2.max()
    # the difference is CVode's: it shrinks when CVode's tolerance is tightened
    tighter = scaled_differences(simulate("ModelExchange", solver="CVode", relative_tolerance=1e-12),
                                 co_simulation_fall)
    print("ME(CVode 1e-12) - CS, scaled:", {k: f"{v:.2e}" for k, v in tighter.items()})
    assert max(tighter.values()) < max(differences.values()) / 5


def test_cvode_reproduces_the_co_simulation_run_with_constant_input():
    u = 1.0
    co = simulate("CoSimulation", input=constant_input(u))
    me = simulate("ModelExchange", solver="CVode", relative_tolerance=1e-10, input=constant_input(u))
    p = cs.params()
    # the input reached both: the torque at release is Kt/Rm * u (omega1 = 0)
    for run in (co, me):
        assert run["tau1"][0] == pytest.approx(p["Kt"] / p["Rm"] * u, rel=1e-14)
    # and the run differs from the fall without input
    free = simulate("CoSimulation", stop_time=0.5)
    assert abs(co["theta1"][500] - free["theta1"][500]) > 1e-2
    differences = scaled_differences(me, co)
    print("ME(CVode 1e-10) - CS with u = 1 V, scaled:", {k: f"{v:.2e}" for k, v in differences.items()})
    assert max(differences.values()) < CVODE_BOUND, differences


def test_fmpy_forward_euler_converges_to_the_co_simulation_trajectory():
    # fmpy's Euler takes one step per output interval; first order: halving h halves the error.
    # Over 1 s (before the near-separatrix swing over the top amplifies errors).
    co = simulate("CoSimulation", stop_time=1.0)
    errors = []
    for h in (1e-3, 5e-4):
        euler = fmpy.simulate_fmu(
            plant_dir(), fmi_type="ModelExchange", solver="Euler", step_size=h, output_interval=h,
            stop_time=1.0, output=PLANT_OUTPUTS[:4],
        )
        k = round(GRID / h)
        sampled = {n: euler[n][::k] for n in PLANT_OUTPUTS[:4]}
        errors.append({n: float(np.max(np.abs(sampled[n] - co[n])) / max(1.0, float(np.max(np.abs(co[n])))))
                       for n in PLANT_OUTPUTS[:4]})
    print("Euler - CS, scaled, h = 1e-3 and 5e-4:", errors)
    for n in PLANT_OUTPUTS[:4]:
        assert errors[0][n] < 0.05, (n, errors[0][n])
        assert 1.7 < errors[0][n] / errors[1][n] < 2.3, (n, errors[0][n], errors[1][n])


@pytest.mark.parametrize("which", ["plant", "controller"])
def test_validate_fmu_finds_no_problem(which):
    assert validate_fmu(str(cs.FMU_FILES[which])) == []


# --- the Model Exchange state machine, call by call through fmpy -----------------------------


@pytest.fixture
def me_plant():
    recorder = cs.LogRecorder()
    md = cs.model_description("plant")
    fmu = FMU2Model(guid=md.guid, unzipDirectory=plant_dir(), modelIdentifier=md.modelExchange.modelIdentifier,
                    instanceName="me")
    fmu.instantiate(callbacks=recorder.callbacks, loggingOn=False)
    fmu.recorder = recorder
    yield fmu
    fmu.freeInstance()


def array(values):
    return (c_double * len(values))(*values)


def test_model_exchange_state_machine_and_derivatives(me_plant):
    fmu, vr = me_plant, cs.value_references("plant")
    p = cs.params()
    nx = 4
    nominals = (c_double * nx)()
    fmu.getNominalsOfContinuousStates(nominals, nx)  # allowed in instantiated
    assert list(nominals) == [1.0] * nx
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.setReal([vr["theta2_0"], vr["omega1_0"]], [0.2, -0.5])
    x = (c_double * nx)()
    fmu.getContinuousStates(x, nx)  # initialization mode shows the initial state
    assert list(x) == [0.0, 0.2, -0.5, 0.0]
    fmu.exitInitializationMode()  # -> event mode
    flags = fmu.newDiscreteStates()
    # newDiscreteStatesNeeded, terminateSimulation, nominalsChanged, valuesChanged, nextEventTimeDefined
    assert flags[:5] == (False, False, False, False, False), flags
    fmu.getEventIndicators((c_double * 1)(), 0)
    dx = (c_double * nx)()
    fmu.getDerivatives(dx, nx)  # event mode: at the initial state
    assert np.allclose(list(dx), cs.rhs([0.0, 0.2, -0.5, 0.0], 0.0, p), rtol=1e-12, atol=0)
    fmu.enterContinuousTimeMode()
    rng = np.random.default_rng(4)
    worst = 0.0
    for k in range(200):
        t = 0.01 * (k + 1)
        fmu.setTime(t)
        state = [rng.uniform(-10, 10), rng.uniform(-4 * math.pi, 4 * math.pi), rng.uniform(-20, 20),
                 rng.uniform(-30, 30)]
        u = float(rng.uniform(-12, 12))
        fmu.setContinuousStates(array(state), nx)
        fmu.setReal([vr["u"]], [u])
        fmu.getContinuousStates(x, nx)
        assert list(x) == state, "setContinuousStates / getContinuousStates round trip"
        assert fmu.getReal([vr[n] for n in cs.STATES]) == state
        fmu.getDerivatives(dx, nx)
        expected = cs.rhs(state, u, p)
        # relative to the size of the summed terms (cancellation makes a component small)
        error = float(np.max(np.abs(np.array(dx) - expected) / cs.rhs_magnitude(state, u, p)))
        worst = max(worst, error)
        # derivatives and the derivative variables agree
        assert fmu.getReal([vr[n] for n in cs.DERIVATIVES]) == list(dx)
        enter_event_mode, terminate = fmu.completedIntegratorStep()
        assert (enter_event_mode, terminate) == (False, False)
        fmu.getNominalsOfContinuousStates(nominals, nx)
        assert list(nominals) == [1.0] * nx
        fmu.getEventIndicators((c_double * 1)(), 0)
    print(f"getDerivatives vs numpy rhs at 200 random (x, u): max error {worst:.2e} relative to the terms")
    assert worst < 1e-12
    # an event iteration and back
    fmu.enterEventMode()
    assert fmu.newDiscreteStates()[0] is False
    fmu.enterContinuousTimeMode()
    fmu.terminate()
    fmu.getDerivatives(dx, nx)  # allowed in terminated
    assert not [m for m in fmu.recorder.messages if m[0] >= cs.WARNING], fmu.recorder.messages


def test_array_lengths_other_than_the_models_are_refused_naming_the_length(me_plant):
    fmu = me_plant
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    for call, refusal in [(lambda: fmu.getContinuousStates((c_double * 4)(), 3),
                           "fmi2GetContinuousStates: nx = 3, expected 4 (the model's continuous states)"),
                          (lambda: fmu.getEventIndicators((c_double * 1)(), 1),
                           "fmi2GetEventIndicators: ni = 1, expected 0 (the model has no event indicators)")]:
        with pytest.raises(FMICallException):
            call()
        assert fmu.recorder.messages[-1][0] == cs.ERROR and fmu.recorder.messages[-1][2] == refusal


def test_model_exchange_outputs_follow_the_states(me_plant):
    fmu, vr = me_plant, cs.value_references("plant")
    p = cs.params()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    fmu.newDiscreteStates()
    fmu.enterContinuousTimeMode()
    rng = np.random.default_rng(7)
    for _ in range(50):
        state = list(rng.uniform(-3, 3, 4))
        u = float(rng.uniform(-10, 10))
        fmu.setContinuousStates(array(state), 4)
        fmu.setReal([vr["u"]], [u])
        expected = cs.plant_outputs(state, u, p)
        got = dict(zip(cs.PLANT_OUTPUTS, fmu.getReal([vr[n] for n in cs.PLANT_OUTPUTS])))
        for name in cs.PLANT_OUTPUTS:
            assert got[name] == pytest.approx(expected[name], rel=1e-12, abs=1e-15), name


def test_reset_returns_to_instantiated_and_a_new_run_starts_from_new_parameters(me_plant):
    fmu, vr = me_plant, cs.value_references("plant")
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    fmu.newDiscreteStates()
    fmu.enterContinuousTimeMode()
    fmu.setContinuousStates(array([1.0, 2.0, 3.0, 4.0]), 4)
    fmu.reset()
    fmu.setReal([vr["theta2_0"], vr["m2"]], [-0.3, 0.03])
    fmu.setupExperiment(startTime=1.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    fmu.newDiscreteStates()
    fmu.enterContinuousTimeMode()
    x, dx = (c_double * 4)(), (c_double * 4)()
    fmu.getContinuousStates(x, 4)
    assert list(x) == [0.0, -0.3, 0.0, 0.0]
    fmu.getDerivatives(dx, 4)
    assert np.allclose(list(dx), cs.rhs(list(x), 0.0, cs.params(m2=0.03)), rtol=1e-12, atol=0)


def test_linear_model_exchange_derivatives_are_a_x_plus_b_u(me_plant):
    fmu, vr = me_plant, cs.value_references("plant")
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.setBoolean([vr["linear"]], [True])
    fmu.exitInitializationMode()
    fmu.newDiscreteStates()
    fmu.enterContinuousTimeMode()
    a = np.array(fmu.getReal([vr[f"A_{i}_{j}"] for i in range(1, 5) for j in range(1, 5)])).reshape(4, 4)
    b = np.array(fmu.getReal([vr[f"B_{i}"] for i in range(1, 5)]))
    rng = np.random.default_rng(3)
    dx = (c_double * 4)()
    for _ in range(20):
        state = rng.uniform(-5, 5, 4)
        u = float(rng.uniform(-10, 10))
        fmu.setContinuousStates(array(list(state)), 4)
        fmu.setReal([vr["u"]], [u])
        fmu.getDerivatives(dx, 4)
        assert np.allclose(list(dx), a @ state + b * u, rtol=1e-13, atol=1e-13)


# --- calls of the wrong interface (in a child process) ---------------------------------------


def check_do_step_on_model_exchange(batch):
    lib = cs.raw_library("plant")
    for state in ("eventMode", "continuousTimeMode", "terminated"):
        inst = lib.instantiate(cs.MODEL_EXCHANGE)

        def body(inst=inst, state=state):
            cs.drive(inst, state, "plant")
            before = inst.serialized_now()
            assert inst.call("fmi2DoStep", 0.01 if state != "eventMode" else 0.0, 1e-3, 1) == cs.ERROR
            assert inst.error_logged("illegal call sequence"), inst.log.messages
            assert inst.serialized_now() == before

        batch.case(f"fmi2DoStep on ME in {state}", body)
        inst.free()


def check_me_functions_on_co_simulation(batch):
    from test_conformance_matrix import valid_call

    for which in ("plant", "controller"):
        for state in ("instantiated", "initializationMode", "stepComplete", "terminated"):
            for function in cs.ME_FUNCTIONS:
                def body(which=which, state=state, function=function):
                    inst = cs.raw_library(which).instantiate(cs.CO_SIMULATION)
                    try:
                        cs.drive(inst, state, which)
                        before = inst.serialized_now()
                        status = valid_call(inst, function, which, state)
                        assert status == cs.ERROR, f"status {status}"
                        assert inst.error_logged("illegal call sequence"), inst.log.messages
                        assert inst.serialized_now() == before
                    finally:
                        inst.free()

                batch.case(f"{which} CS {state}: {function}", body)


def check_controller_refuses_model_exchange(batch):
    def raw():
        lib = cs.raw_library("controller")
        log = cs.LogRecorder()
        resources = (cs.unzipped("controller") / "resources").as_uri().encode()
        guid = lib.md.guid.encode()
        c = lib.fmi2Instantiate(b"me", cs.MODEL_EXCHANGE, guid, resources, cs.byref(log.callbacks), 0, 0)
        assert c is None, "a Co-Simulation-only FMU must refuse fmuType = fmi2ModelExchange"
        assert [m for m in log.messages if m[0] == cs.ERROR and "Co-Simulation only" in m[2]], log.messages

    def through_fmpy():
        md = cs.model_description("controller")
        assert md.modelExchange is None
        log = cs.LogRecorder()
        fmu = FMU2Model(guid=md.guid, unzipDirectory=str(cs.unzipped("controller")),
                        modelIdentifier=md.coSimulation.modelIdentifier, instanceName="me")
        with pytest.raises(Exception, match="Failed to instantiate"):
            fmu.instantiate(callbacks=log.callbacks)
        assert [m for m in log.messages if m[0] == cs.ERROR and "ModelExchange" in m[2]], log.messages
        fmu.freeLibrary()
        # and Co-Simulation still works
        slave = FMU2Slave(guid=md.guid, unzipDirectory=str(cs.unzipped("controller")),
                          modelIdentifier=md.coSimulation.modelIdentifier, instanceName="cs")
        slave.instantiate(callbacks=log.callbacks)
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        slave.exitInitializationMode()
        slave.doStep(0.0, 1e-3)
        slave.terminate()
        slave.freeInstance()

    batch.case("controller raw fmi2Instantiate(fmi2ModelExchange)", raw)
    batch.case("controller FMU2Model.instantiate", through_fmpy)


def test_do_step_on_a_model_exchange_instance_is_an_error():
    cs.assert_batch(cs.run_child("test_model_exchange", "check_do_step_on_model_exchange"), 3)


def test_model_exchange_functions_on_a_co_simulation_instance_are_errors():
    result = cs.run_child("test_model_exchange", "check_me_functions_on_co_simulation")
    cs.assert_batch(result, 2 * 4 * len(cs.ME_FUNCTIONS))


def test_the_controller_refuses_model_exchange():
    cs.assert_batch(cs.run_child("test_model_exchange", "check_controller_refuses_model_exchange"), 2)
