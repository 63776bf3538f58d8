"""Messages of the FMI glue that name the cause (the part in fmu-core and the
two front ends): a string argument that is not UTF-8 is not reported as NULL (the message says
so and shows it lossily), a NaN stopTime is not "before startTime", and numbers are printed
short (1e-300, not 300 zeros). Every case runs in a child process."""

import ctypes
import math
from ctypes import byref, c_char_p, c_void_p

import pytest

import conformance_support as cs
import controller_helpers as ch
import fmi3_support as f3
from conformance_support import CO_SIMULATION, ERROR, WARNING
from fmi_raw import extracted

NOT_UTF8 = b"pend\xff\xfeulum"
LOSSY = "pend\ufffd\ufffdulum"  # what the message shows of it


# --- FMI 2.0 -----------------------------------------------------------------------------


def fmi2_instantiate(name, guid):
    lib = cs.raw_library("plant")
    log = cs.LogRecorder()
    guid = lib.md.guid.encode() if guid is None else guid
    c = lib.fmi2Instantiate(name, CO_SIMULATION, guid, None, byref(log.callbacks), 0, 0)
    if c:
        lib.fmi2FreeInstance(c)
    return bool(c), [(m[0], m[2]) for m in log.messages]


@pytest.mark.parametrize("argument", ["instanceName", "fmuGUID"])
def test_fmi2_a_non_utf8_string_is_not_called_null(child, argument):
    args = (NOT_UTF8, None) if argument == "instanceName" else (b"plant", NOT_UTF8)
    created, messages = child(fmi2_instantiate, *args)
    assert not created
    errors = [m for s, m in messages if s == ERROR]
    assert any(f"{argument} is not valid UTF-8" in m and LOSSY in m for m in errors), messages
    assert not any("NULL" in m for _, m in messages), messages


def fmi2_debug_logging_with(category):
    inst = cs.raw_library("plant").instantiate(CO_SIMULATION)
    categories = (c_char_p * 2)(b"logStatusError", category)
    status = inst.call("fmi2SetDebugLogging", 1, 2, categories)
    messages = [m[2] for m in inst.log.messages if m[0] == ERROR]
    inst.free()
    return status, messages


def test_fmi2_a_non_utf8_log_category_is_not_called_null(child):
    status, messages = child(fmi2_debug_logging_with, NOT_UTF8)
    assert status == ERROR
    assert any("categories[1] is not valid UTF-8" in m and LOSSY in m for m in messages), messages
    assert not any("NULL" in m for m in messages), messages


def test_fmi2_a_null_log_category_is_named_by_its_index(child):
    status, messages = child(fmi2_debug_logging_with, None)
    assert status == ERROR
    assert any("categories[1] is NULL" in m for m in messages), messages


def fmi2_setup_with_stop_time(stop):
    inst = cs.raw_library("plant").instantiate(CO_SIMULATION)
    status = inst.call("fmi2SetupExperiment", 0, 0.0, 0.0, 1, stop)
    messages = [m[2] for m in inst.log.messages if m[0] == ERROR]
    inst.free()
    return status, messages


def test_fmi2_a_nan_stop_time_is_not_called_before_the_start_time(child):
    status, messages = child(fmi2_setup_with_stop_time, math.nan)
    assert status == ERROR
    assert any("stopTime NaN is not a number" in m for m in messages), messages
    assert not any("before" in m for m in messages), messages


def test_fmi2_a_stop_time_before_the_start_is_called_so(child):
    status, messages = child(fmi2_setup_with_stop_time, -1.0)
    assert status == ERROR
    assert any("stopTime -1 is before startTime 0" in m for m in messages), messages


def fmi2_step_with(h):
    inst = cs.raw_library("plant").instantiate(CO_SIMULATION)
    cs.drive(inst, "stepComplete", "plant")
    inst.log.clear()
    status = inst.call("fmi2DoStep", inst.time, h, 1)
    messages = [m[2] for m in inst.log.messages if m[0] == ERROR]
    inst.free()
    return status, messages


@pytest.mark.parametrize("h, shown", [(-1e-300, "-1e-300"), (-1e300, "-1e300"), (-0.25, "-0.25")])
def test_fmi2_numbers_in_messages_are_short(child, h, shown):
    status, messages = child(fmi2_step_with, h)
    assert status == ERROR
    assert any(f"communicationStepSize = {shown})" in m for m in messages), messages
    assert not any("00000000" in m for m in messages), messages


# --- FMI 3.0 -----------------------------------------------------------------------------

LOG_MESSAGE = ctypes.CFUNCTYPE(None, c_void_p, ctypes.c_int, c_char_p, c_char_p)


def fmi3_library():
    unzipdir, md = extracted(f3.PLANT_FMU3)
    name = md.coSimulation.modelIdentifier
    lib = ctypes.CDLL(f"{unzipdir}/binaries/x86_64-linux/{name}.so")
    lib.fmi3InstantiateCoSimulation.restype = c_void_p
    lib.fmi3InstantiateCoSimulation.argtypes = [
        c_char_p, c_char_p, c_char_p, ctypes.c_bool, ctypes.c_bool, ctypes.c_bool,
        ctypes.c_bool, c_void_p, ctypes.c_size_t, c_void_p, LOG_MESSAGE, c_void_p]
    lib.fmi3FreeInstance.argtypes = [c_void_p]
    lib.fmi3SetDebugLogging.argtypes = [c_void_p, ctypes.c_bool, ctypes.c_size_t, c_void_p]
    return lib, md.instantiationToken.encode()


def fmi3_instantiate(lib, name, token, log):
    callback = LOG_MESSAGE(lambda _env, status, _category, message: log.append(
        (status, message.decode(errors="replace"))))
    c = lib.fmi3InstantiateCoSimulation(name, token, None, False, False, False, False, None, 0,
                                        None, callback, None)
    return c, callback


def fmi3_instantiate_with(argument):
    lib, token = fmi3_library()
    log = []
    name, token = (NOT_UTF8, token) if argument == "instanceName" else (b"plant", NOT_UTF8)
    c, _keep = fmi3_instantiate(lib, name, token, log)
    if c:
        lib.fmi3FreeInstance(c)
    return bool(c), log


@pytest.mark.parametrize("argument", ["instanceName", "instantiationToken"])
def test_fmi3_a_non_utf8_string_is_not_called_null(child, argument):
    created, messages = child(fmi3_instantiate_with, argument)
    assert not created
    assert any(s == ERROR and f"{argument} is not valid UTF-8" in m and LOSSY in m
               for s, m in messages), messages
    assert not any("NULL" in m for _, m in messages), messages


def fmi3_debug_logging_with_non_utf8_category():
    lib, token = fmi3_library()
    log = []
    c, _keep = fmi3_instantiate(lib, b"plant", token, log)
    categories = (c_char_p * 1)(NOT_UTF8)
    status = lib.fmi3SetDebugLogging(c, True, 1, ctypes.cast(categories, c_void_p))
    lib.fmi3FreeInstance(c)
    return status, log


def test_fmi3_a_non_utf8_log_category_is_not_called_null(child):
    status, messages = child(fmi3_debug_logging_with_non_utf8_category)
    assert status == ERROR
    assert any("categories[0] is not valid UTF-8" in m and LOSSY in m for _, m in messages), messages
    assert not any("NULL" in m for _, m in messages), messages


def fmi3_enter_initialization_with_stop_time(stop):
    lib, token = fmi3_library()
    lib.fmi3EnterInitializationMode.argtypes = [
        c_void_p, ctypes.c_bool, ctypes.c_double, ctypes.c_double, ctypes.c_bool, ctypes.c_double]
    log = []
    c, _keep = fmi3_instantiate(lib, b"plant", token, log)
    status = lib.fmi3EnterInitializationMode(c, False, 0.0, 0.0, True, stop)
    lib.fmi3FreeInstance(c)
    return status, log


def test_fmi3_a_nan_stop_time_is_not_called_before_the_start_time(child):
    status, messages = child(fmi3_enter_initialization_with_stop_time, math.nan)
    assert status == ERROR
    assert any("stopTime NaN is not a number" in m for _, m in messages), messages
    assert not any("before" in m for _, m in messages), messages


# --- the plant's own messages use the same number form ----------------------------------


def plant_refusal(name, value):
    inst = cs.raw_library("plant").instantiate(CO_SIMULATION)
    status = inst.set_real(**{name: value})
    messages = [m[2] for m in inst.log.messages if m[0] in (ERROR, WARNING)]
    inst.free()
    return status, messages


def test_a_refused_value_is_printed_short(child):
    status, messages = child(plant_refusal, "Rm", -1e-300)
    assert status == ERROR
    assert any("-1e-300" in m for m in messages), messages
    assert not any("00000000" in m for m in messages), messages


def controller_refusal(params):
    c = ch.Controller(logging_on=False)
    try:
        c.setup()
        c.set(**params)
        status = c.exit_init()
        return status, [m[2] for m in c.messages if m[0] == ERROR]
    finally:
        c.free()


def test_a_refused_parameter_of_the_controller_is_printed_short(child):
    status, messages = child(controller_refusal,
                             {"strategy": 1, "u_max": 10.0, "swing_accel_max": -1e-300})
    assert status == ERROR
    assert any("swing_accel_max = -1e-300 is invalid" in m for m in messages), messages
    assert not any("00000000" in m for m in messages), messages
