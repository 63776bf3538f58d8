"""No Inf or NaN behind fmi2OK.

A parameter set that makes a calculated value non-finite is refused at exit of
initialization with the parameter named; an output that overflows at run time is an error
(fmi2Error, or fmi2Discard for a step) with a log line; a NaN seed of
fmi2GetDirectionalDerivative is an error; the run-time cases also through FMI 3.0. Every case
runs in a child process.
"""

import math

import pytest

import controller_helpers as ch
from fmi_raw import DISCARD, ERROR, OK, Plant, extracted, status_of

# Plant parameters at which the linearization (A_i_j, B_i) or a derivative overflows or
# becomes NaN, although each value alone passes the setter's range check.
PLANT_EXTREMES = [
    ("Rm", 5e-324),
    ("Rm", 1e-300),
    ("J1", 5e-324),
    ("J2", 5e-324),
    ("l1", 1e300),
    ("m2", 1e300),
]


def plant_exit_with(name, value):
    plant = Plant()
    plant.fmu.setupExperiment(startTime=0.0)
    plant.fmu.enterInitializationMode()
    set_status = status_of(plant.fmu.setReal, [plant.vr[name]], [value])
    status = status_of(plant.fmu.exitInitializationMode) if set_status == OK else None
    values = {}
    if status == OK:
        values = dict(zip(plant.real_names(), plant.snapshot()))
        # a limit whose start value is INF means "no limit" (u_sat): not a computed value
        values = {k: v for k, v in values.items() if plant.variables[k].start != "INF"}
    return set_status, status, values, [m[2] for m in plant.log.messages]


@pytest.mark.parametrize("name, value", PLANT_EXTREMES)
def test_plant_refuses_parameters_that_make_a_value_non_finite(child, name, value):
    set_status, status, values, messages = child(plant_exit_with, name, value)
    if set_status != OK:  # refused by the setter already: it must say why
        assert any(name in m for m in messages), messages
        return
    if status == OK:
        bad = {k: v for k, v in values.items() if not math.isfinite(v)}
        assert not bad, f"{name} = {value:g}: non-finite values behind fmi2OK: {bad}"
        return
    assert status == ERROR, status
    assert any(name in m and "finite" in m for m in messages), messages


def controller_step_with(theta2):
    # Logging on: that a Discard is logged with logging off too is test_warnings_logged's case.
    with ch.Controller(logging_on=True) as c:
        c.initialize(design=ch.DESIGN["dlqr"])
        c.set_inputs([0.0, theta2, 0.0, 0.0])
        status = c.step(0.0, 1e-3)
        try:
            values = dict(zip(("u", "effort", "cost"), c.real("u", "effort", "cost")))
        except Exception:  # fmpy raises for fmi2Error: reading an overflowed u is refused
            values = {}
        return status, values, [m[2] for m in c.messages]


@pytest.mark.parametrize("theta2", [1e308, 1e154])
def test_controller_output_overflow_is_an_error(child, theta2):
    status, values, messages = child(controller_step_with, theta2)
    if status == OK:
        bad = {k: v for k, v in values.items() if not math.isfinite(v)}
        assert not bad, f"theta2 = {theta2:g}: non-finite outputs behind fmi2OK: {bad}"
        return
    assert status in (DISCARD, ERROR), status
    assert any("finite" in m or "overflow" in m for m in messages), messages
    assert all(math.isfinite(x) for x in values.values()), values


def nan_seed(kind, standard):
    if standard == 3:
        name = "RotaryInvertedPendulum" if kind == "plant" else "StateFeedbackController"
        fmu, vr = fmi3_instance(name)
    elif kind == "plant":
        plant = Plant()
        plant.initialize()
        fmu, vr = plant.fmu, plant.vr
    else:
        c = ch.Controller()
        c.initialize()
        fmu, vr = c.fmu, c.vr
    unknowns, knowns = [vr["alpha2" if kind == "plant" else "u"]], [vr["theta2"]]
    try:
        result = fmu.getDirectionalDerivative(unknowns, knowns, [math.nan])
    except Exception as error:  # fmpy raises for fmi2Error and fmi3Error
        return getattr(error, "status", -1), None
    return OK, list(result)


@pytest.mark.parametrize("standard", [2, 3])
@pytest.mark.parametrize("kind", ["plant", "controller"])
def test_nan_seed_of_a_directional_derivative_is_an_error(child, kind, standard):
    status, result = child(nan_seed, kind, standard)
    assert status == ERROR, f"NaN seed accepted with status {status}: {result}"


def fmi3_instance(name):
    """An FMI 3.0 Co-Simulation instance of the plant or controller, initialized, and its
    variables by name."""
    from pathlib import Path

    from fmpy.fmi3 import FMU3Slave

    path = Path(__file__).resolve().parents[2] / "dist" / "fmi3" / f"{name}.fmu"
    unzipdir, md = extracted(path)
    fmu = FMU3Slave(guid=md.guid, unzipDirectory=unzipdir,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="hostile")
    fmu.instantiate(loggingOn=False)
    fmu.enterInitializationMode(startTime=0.0)
    fmu.exitInitializationMode()
    return fmu, {v.name: v.valueReference for v in md.modelVariables}


def controller_step3_with(theta2):
    fmu, vr = fmi3_instance("StateFeedbackController")
    fmu.setFloat64([vr["theta2"]], [theta2])
    try:
        fmu.doStep(0.0, 1e-3)
        status = OK
    except Exception as error:
        status = getattr(error, "status", -1)
    try:
        values = fmu.getFloat64([vr["u"], vr["effort"], vr["cost"]])
    except Exception:  # reading an overflowed u is refused
        values = []
    return status, list(values)


@pytest.mark.parametrize("theta2", [1e308, 1e154])
def test_fmi3_controller_output_overflow_is_an_error(child, theta2):
    status, values = child(controller_step3_with, theta2)
    if status == OK:
        assert all(math.isfinite(x) for x in values), f"theta2 = {theta2:g}: {values} behind fmi3OK"
        return
    assert status in (DISCARD, ERROR), status
    assert all(math.isfinite(x) for x in values), values
