"""Warnings, discards and errors are always logged.

FMI 2.0 (2.1.3, "Status returned by functions"): when a function returns fmi2Warning or
fmi2Error, the FMU has called the logger with the reason, whatever fmi2SetDebugLogging says;
debug logging only governs the messages of calls that return fmi2OK. A discard says why as
well. The FMI 3.0 front end keeps the same policy. Every case runs an instance with logging
off (loggingOn = false), in a child process.
"""

from ctypes import byref, c_double

import pytest

import controller_helpers as ch
import conformance_support as cs
import fmi3_support as f3
from fmi_raw import DISCARD, ERROR, OK, WARNING, Plant

CATEGORY = {WARNING: "logStatusWarning", DISCARD: "logStatusDiscard", ERROR: "logStatusError"}


def controller_step_over_a_sample_instant():
    c = ch.Controller(logging_on=False)
    try:
        c.initialize()  # sample_period = 1 ms
        c.set_inputs([0.0, 0.1, 0.0, 0.0])
        c.messages.clear()
        status = c.step(0.0, 2.5e-3)  # steps over the sample instant t = 1 ms
        return status, list(c.messages)
    finally:
        c.free()


def out_args():
    from ctypes import c_bool

    from fmpy.fmi3 import fmi3Float64

    return byref(c_bool()), byref(c_bool()), byref(c_bool()), byref(fmi3Float64())


def fmi3_step_raw():
    """fmi3DoStep through the binary itself (fmpy's wrapper raises on warnings in some versions)."""
    log = []
    c = f3.Fmi3(f3.CONTROLLER_FMU3, name="ctl", log=log)
    c.initialize()
    log.clear()
    raw = c.fmu.dll.fmi3DoStep
    status = raw(c.fmu.component, c_double(0.0), c_double(2.5e-3), True, *out_args())
    c.free()
    return int(status), log


def plant_discarded_step():
    plant = Plant(logging_on=False)
    plant.initialize()
    plant.set(u=1e308)  # the derivative overflows: the solver cannot take any step
    plant.log.clear()
    status = plant.status("doStep", 0.0, 1e-3)
    return status, list(plant.log.messages)


@pytest.mark.parametrize("case, status, text", [
    (controller_step_over_a_sample_instant, WARNING, "steps over the sample instant"),
    (fmi3_step_raw, WARNING, "steps over the sample instant"),
    (plant_discarded_step, DISCARD, "fmi2DoStep"),
], ids=["fmi2 warning of doStep", "fmi3 warning of doStep", "fmi2 discarded step"])
def test_a_warning_or_discard_of_a_step_is_logged_once_in_its_category_with_logging_off(child, case, status, text):
    got, messages = child(case)
    assert got == status
    assert [(m[0], m[1]) for m in messages] == [(status, CATEGORY[status])], messages
    assert text in messages[0][2]


def plant_status_kind_not_provided():
    inst = cs.raw_library("plant").instantiate(cs.CO_SIMULATION)
    cs.drive(inst, "stepComplete", "plant")
    inst.log.clear()
    value = c_double()
    status = inst.call("fmi2GetRealStatus", 0, byref(value))  # fmi2DoStepStatus
    messages = list(inst.log.messages)
    inst.free()
    return int(status), messages


def test_fmi2_a_status_query_that_is_discarded_says_why_with_logging_off(child):
    status, messages = child(plant_status_kind_not_provided)
    assert status == DISCARD
    assert any(m[0] == DISCARD and "not provided" in m[2] for m in messages), messages


def instantiate_with_a_foreign_resource_location():
    lib = cs.raw_library("plant")
    log = cs.LogRecorder()
    c = lib.fmi2Instantiate(b"plant", cs.CO_SIMULATION, lib.md.guid.encode(), b"http://x/",
                            byref(log.callbacks), 0, 0)
    lib.fmi2FreeInstance(c)
    return bool(c), list(log.messages)


def test_fmi2_a_warning_at_instantiation_is_logged_with_logging_off(child):
    created, messages = child(instantiate_with_a_foreign_resource_location)
    assert created
    assert [(m[0], m[1]) for m in messages] == [(WARNING, CATEGORY[WARNING])], messages
    assert "fmuResourceLocation" in messages[0][2]


def ok_calls_stay_quiet():
    plant = Plant(logging_on=False)
    plant.initialize()
    statuses = [plant.status("doStep", 0.0, 1e-3), plant.status("doStep", 1e-3, 1e-3)]
    return statuses, list(plant.log.messages)


def test_fmi2_calls_that_return_ok_log_nothing_with_logging_off(child):
    statuses, messages = child(ok_calls_stay_quiet)
    assert statuses == [OK, OK]
    assert messages == [], "debug logging is off"


def controller_design_warning():
    with ch.Controller(logging_on=False) as c:
        c.setup()
        # poles this fast are reported with a relative error the design warns about
        c.set(**ch.design_params("pole_placement", poles=[-1e5, -1.1e5, -1.2e5, -1.3e5]))
        c.messages.clear()
        status = c.exit_init()
        return status, list(c.messages)


def test_fmi2_a_warning_of_exit_initialization_is_logged_with_logging_off(child):
    status, messages = child(controller_design_warning)
    assert status == WARNING
    warnings = [m for m in messages if m[0] == WARNING]
    assert warnings and all(m[1] == CATEGORY[WARNING] for m in warnings), messages
    assert any("relative error of about" in m[2] for m in warnings), messages
