"""Misuse of the plant's FMI interface: every case must give the documented status,
log why, never crash, and leave the instance as it was.

Each test body runs in its own Python process (`fmi_raw.isolated`): a segfault
or abort in the FMU fails that test instead of killing pytest.

"Changes nothing" is checked against a control instance driven through the same
legal sequence without the bad call: both must end bit for bit equal.
"""

import ctypes
import math
import os
import random
from ctypes import byref, c_char_p, c_size_t, c_void_p
from pathlib import Path
from types import SimpleNamespace

import pytest

import fmi_raw
from fmi_raw import (
    CO_SIMULATION,
    DISCARD,
    ERROR,
    LAST_SUCCESSFUL_TIME,
    MODEL_EXCHANGE,
    OK,
    TERMINATED,
    LogRecorder,
    Plant,
    RawApi,
    isolated,
    vrs,
)

# --- a reference lifecycle: to reach a state, and to finish a run from it ---------------

PHASES = ["instantiated", "initialization", "stepComplete", "stepped", "terminated"]


def enter_phase(plant, phase):
    if phase == "initialization":
        plant.fmu.setupExperiment(startTime=0.0)
        plant.fmu.enterInitializationMode()
        plant.set(theta2_0=0.3, u=0.5)
    elif phase == "stepComplete":
        plant.fmu.exitInitializationMode()
        plant.run([1e-2] * 5)
    elif phase == "stepped":
        plant.set(u=-0.25)
        plant.run([7e-3] * 5)
    elif phase == "terminated":
        plant.fmu.terminate()


def reach(plant, state):
    for phase in PHASES[1 : PHASES.index(state) + 1]:
        enter_phase(plant, phase)
    return plant


def finish(plant, state):
    """Completes the lifecycle from `state`; returns every Real value at the end."""
    for phase in PHASES[PHASES.index(state) + 1 :]:
        enter_phase(plant, phase)
    return plant.snapshot()


def assert_unchanged(plant, state):
    """`plant`, in `state`, finishes exactly like a control instance that saw no bad call."""
    control = reach(Plant(name="control"), state)
    assert finish(plant, state) == finish(control, state)


def plant_in(state, **kwargs):
    return reach(Plant(**kwargs), state)


# --- fmi2Instantiate ----------------------------------------------------------------------


def raw_instantiate(log, guid=None, fmu_type=CO_SIMULATION, location=None, name=b"plant", logging_on=1):
    """fmi2Instantiate through ctypes; None for guid / location means the right one."""
    plant_dir = Path(os.environ[fmi_raw.DIR_ENV])
    md = fmi_raw.model_description(str(plant_dir))
    raw = RawApi()
    component = raw.fmi2Instantiate(
        name,
        fmu_type,
        md.guid.encode() if guid is None else guid,
        (plant_dir / "resources").as_uri().encode() if location is None else location,
        byref(log.callbacks),
        0,
        logging_on,
    )
    return raw, component


@isolated
def test_instantiate_rejects_a_wrong_guid():
    wrong = "{01234567-89ab-cdef-0123-456789abcdef}"
    log = LogRecorder()
    _, component = raw_instantiate(log, guid=wrong.encode())
    assert component is None
    assert wrong in log.expect("GUID")[2]
    # fmpy's own instantiate raises
    with pytest.raises(Exception, match="Failed to instantiate"):
        Plant(guid=wrong)


@isolated
def test_model_exchange_instantiation_follows_the_model_description():
    # a Co-Simulation-only FMU refuses fmuType = fmi2ModelExchange and says why;
    # one that declares <ModelExchange> must accept it
    md = fmi_raw.model_description(os.environ[fmi_raw.DIR_ENV])
    log = LogRecorder()
    raw, component = raw_instantiate(log, fmu_type=MODEL_EXCHANGE)
    if md.modelExchange is None:
        assert component is None
        log.expect("Co-Simulation")
    else:
        assert component is not None
        assert not [m for m in log.messages if m[0] >= ERROR], log.messages
        raw.fmi2FreeInstance(component)


@isolated
@pytest.mark.parametrize("spelling", ["file:/", "file:///"])
def test_instantiate_accepts_both_file_uri_spellings(spelling):
    path = (Path(os.environ[fmi_raw.DIR_ENV]) / "resources").resolve().as_posix().lstrip("/")
    log = LogRecorder()
    raw, component = raw_instantiate(log, location=(spelling + path).encode())
    assert component is not None
    assert not [m for m in log.messages if m[0] != OK], log.messages
    assert raw.fmi2SetupExperiment(component, 0, 0.0, 0.0, 0, 0.0) == OK
    assert raw.fmi2EnterInitializationMode(component) == OK
    assert raw.fmi2ExitInitializationMode(component) == OK
    assert raw.fmi2DoStep(component, 0.0, 1e-3, 1) == OK
    raw.fmi2FreeInstance(component)


@isolated
@pytest.mark.parametrize("null", ["instanceName", "fmuGUID"])
def test_instantiate_with_a_null_string_returns_null(null):
    log = LogRecorder()
    kwargs = {"name": None} if null == "instanceName" else {"guid": c_char_p()}
    _, component = raw_instantiate(log, **kwargs)
    assert component is None
    assert [m for m in log.messages if m[0] == ERROR], "the reason is logged"


@isolated
def test_instantiate_with_null_callbacks_returns_null():
    md = fmi_raw.model_description(os.environ[fmi_raw.DIR_ENV])
    raw = RawApi()
    assert raw.fmi2Instantiate(b"plant", CO_SIMULATION, md.guid.encode(), b"file:///tmp", None, 0, 0) is None


# --- call sequence ------------------------------------------------------------------------

ILLEGAL_CALLS = {
    "doStep before initialization": ("instantiated", "doStep", (0.0, 1e-3)),
    "getReal when instantiated": ("instantiated", "getReal", ([1],)),
    "exitInitializationMode when instantiated": ("instantiated", "exitInitializationMode", ()),
    "terminate when instantiated": ("instantiated", "terminate", ()),
    "getRealStatus when instantiated": ("instantiated", "getRealStatus", (LAST_SUCCESSFUL_TIME,)),
    "doStep in initialization mode": ("initialization", "doStep", (0.0, 1e-3)),
    "enterInitializationMode twice": ("initialization", "enterInitializationMode", ()),
    "setupExperiment in initialization mode": ("initialization", "setupExperiment", (None, 0.0)),
    "exitInitializationMode twice": ("stepComplete", "exitInitializationMode", ()),
    "enterInitializationMode after initialization": ("stepComplete", "enterInitializationMode", ()),
    "setReal after terminate": ("terminated", "setReal", ([0], [1.0])),
    "doStep after terminate": ("terminated", "doStep", None),
    "terminate twice": ("terminated", "terminate", ()),
}


@isolated
@pytest.mark.parametrize("case", list(ILLEGAL_CALLS))
def test_call_in_the_wrong_state_is_rejected_and_changes_nothing(case):
    state, method, args = ILLEGAL_CALLS[case]
    plant = plant_in(state)
    if args is None:  # doStep at the instance's own time: only the state is wrong
        args = (plant.time, 1e-3)
    assert plant.status(method, *args) == ERROR
    plant.log.expect("illegal call sequence")
    assert_unchanged(plant, state)


# --- value references, types and NULL arrays ---------------------------------------------


@isolated
def test_unknown_value_reference_is_an_error():
    plant = plant_in("stepComplete")
    n = len(plant.md.modelVariables)
    for method, args in [
        ("getReal", ([n],)),
        ("getReal", ([1, 2**31],)),
        ("setReal", ([n], [1.0])),
        ("getBoolean", ([n + 7],)),
        ("setBoolean", ([n], [True])),
    ]:
        plant.log.clear()
        assert plant.status(method, *args) == ERROR, method
        plant.log.expect("unknown value reference")
    assert_unchanged(plant, "stepComplete")


WRONG_TYPES = {
    "getInteger on Real": ("getInteger", "theta1", "Real"),
    "getBoolean on Real": ("getBoolean", "u", "Real"),
    "getReal on Boolean": ("getReal", "linear", "Boolean"),
    "setInteger on Real": ("setInteger", "u", "Real"),
    "setBoolean on Real": ("setBoolean", "m2", "Real"),
    "getString on Real": ("getString", "theta2", "Real"),
}


@isolated
@pytest.mark.parametrize("case", list(WRONG_TYPES))
def test_accessor_of_the_wrong_type_is_an_error_naming_the_type(case):
    method, name, type_name = WRONG_TYPES[case]
    plant = plant_in("initialization")
    args = ([plant.vr[name]],) if method.startswith("get") else ([plant.vr[name]], [1])
    assert plant.status(method, *args) == ERROR
    (_, _, message) = plant.log.expect(name)
    assert type_name in message
    assert_unchanged(plant, "initialization")


ACCESSORS = [f"fmi2{d}{t}" for d in ("Get", "Set") for t in ("Real", "Integer", "Boolean", "String")]


@isolated
def test_zero_values_with_null_arrays_is_ok():
    plant = plant_in("stepComplete")
    raw = RawApi()
    for name in ACCESSORS:
        assert getattr(raw, name)(plant.component, None, 0, None) == OK, name
    assert plant.log.messages == []
    assert_unchanged(plant, "stepComplete")


@isolated
@pytest.mark.parametrize("function", ACCESSORS)
@pytest.mark.parametrize("null", ["vr", "value"])
def test_null_array_with_values_is_an_error(function, null):
    plant = plant_in("initialization")
    raw = RawApi()
    value_type = getattr(raw, function).argtypes[3]._type_
    values = (value_type * 1)()
    args = (None, values) if null == "vr" else (vrs(plant.vr["u"]), None)
    assert getattr(raw, function)(plant.component, args[0], 1, args[1]) == ERROR
    plant.log.expect(f"argument {null} is NULL")
    assert_unchanged(plant, "initialization")


@isolated
def test_null_component_is_an_error_in_every_function():
    raw = RawApi()
    for name in raw.functions_with_component():
        if name != "fmi2FreeInstance":
            assert raw.call_with_nulls(name) == ERROR, name
    raw.fmi2FreeInstance(None)  # must simply return
    # and a live instance is not disturbed by them
    plant = plant_in("stepComplete")
    for name in ("fmi2DoStep", "fmi2SetReal", "fmi2Reset", "fmi2Terminate"):
        raw.call_with_nulls(name)
    assert_unchanged(plant, "stepComplete")


def valid_pointers(raw, c):
    """Valid arguments for the pointers of the calls below that are not NULL: an FMU state of
    the live instance `c`, a size and a buffer of 4096 bytes."""
    state = c_void_p()
    assert raw.fmi2GetFMUstate(c, byref(state)) == OK and state
    return SimpleNamespace(state=state, size=c_size_t(), buffer=ctypes.create_string_buffer(4096))


# fmi2 calls on a live instance `c` with one required pointer NULL, the others from valid_pointers
NULL_POINTER_CALLS = {
    "GetFMUstate state": lambda raw, c, p: raw.fmi2GetFMUstate(c, None),
    "SetFMUstate state": lambda raw, c, p: raw.fmi2SetFMUstate(c, None),
    "FreeFMUstate state": lambda raw, c, p: raw.fmi2FreeFMUstate(c, None),
    "SerializedFMUstateSize state": lambda raw, c, p: raw.fmi2SerializedFMUstateSize(c, None, byref(p.size)),
    "SerializedFMUstateSize size": lambda raw, c, p: raw.fmi2SerializedFMUstateSize(c, p.state, None),
    "SerializeFMUstate state": lambda raw, c, p: raw.fmi2SerializeFMUstate(c, None, p.buffer, 4096),
    "SerializeFMUstate buffer": lambda raw, c, p: raw.fmi2SerializeFMUstate(c, p.state, None, 4096),
    "DeSerializeFMUstate buffer": lambda raw, c, p: raw.fmi2DeSerializeFMUstate(c, None, 100, byref(c_void_p())),
    "DeSerializeFMUstate state": lambda raw, c, p: raw.fmi2DeSerializeFMUstate(c, p.buffer, 100, None),
    "GetRealStatus value": lambda raw, c, p: raw.fmi2GetRealStatus(c, LAST_SUCCESSFUL_TIME, None),
    "GetBooleanStatus value": lambda raw, c, p: raw.fmi2GetBooleanStatus(c, TERMINATED, None),
    "SetDebugLogging categories": lambda raw, c, p: raw.fmi2SetDebugLogging(c, 1, 2, None),
}


@isolated
@pytest.mark.parametrize("case", list(NULL_POINTER_CALLS))
def test_null_pointer_argument_is_an_error(case):
    plant = plant_in("stepComplete")
    raw = RawApi()
    assert NULL_POINTER_CALLS[case](raw, plant.component, valid_pointers(raw, plant.component)) == ERROR
    plant.log.expect("NULL")
    assert_unchanged(plant, "stepComplete")


# --- values that must be refused -----------------------------------------------------------


@isolated
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf], ids=["nan", "inf", "-inf"])
@pytest.mark.parametrize(
    "state, name", [("stepComplete", "u"), ("initialization", "J1"), ("initialization", "theta2_0")]
)
def test_non_finite_value_is_refused_and_nothing_is_set(value, state, name):
    plant = plant_in(state)
    before = plant.snapshot()
    assert plant.status("setReal", [plant.vr[name]], [value]) == ERROR
    plant.log.expect("not a finite number")
    assert plant.snapshot() == before
    assert_unchanged(plant, state)  # and the simulation continues as if nothing happened


@isolated
@pytest.mark.parametrize(
    "name, value, text",
    [("J1", -1.0, "below the minimum"), ("m2", -1e-9, "below the minimum"), ("tolerance", 1e-15, "below the minimum"),
     ("tolerance", 0.1, "above the maximum")],
)
def test_value_outside_its_declared_range_is_refused(name, value, text):
    plant = plant_in("initialization")
    before = plant.snapshot()
    assert plant.status("setReal", [plant.vr[name]], [value]) == ERROR
    plant.log.expect(text)
    assert plant.snapshot() == before
    assert_unchanged(plant, "initialization")


@isolated
def test_a_refused_value_in_a_multi_value_set_sets_none_of_them():
    plant = plant_in("initialization")
    before = plant.snapshot()
    assert plant.status("setReal", [plant.vr["u"], plant.vr["m2"], plant.vr["J1"]], [9.0, 0.03, -1.0]) == ERROR
    assert plant.snapshot() == before
    assert_unchanged(plant, "initialization")


@isolated
@pytest.mark.parametrize("name", ["m2", "theta2_0", "tolerance", "linear"])
def test_fixed_parameter_cannot_be_set_after_initialization(name):
    plant = plant_in("stepComplete")
    before = plant.snapshot()
    method, value = ("setBoolean", [True]) if name == "linear" else ("setReal", [0.03])
    assert plant.status(method, [plant.vr[name]], value) == ERROR
    plant.log.expect("fixed parameter")
    assert plant.snapshot() == before
    assert_unchanged(plant, "stepComplete")


@isolated
@pytest.mark.parametrize("state", ["initialization", "stepComplete"])
@pytest.mark.parametrize("name", ["theta1", "energy", "tau1", "A_3_2", "B_4"])
def test_output_or_calculated_parameter_cannot_be_set(state, name):
    plant = plant_in(state)
    before = plant.snapshot()
    assert plant.status("setReal", [plant.vr[name]], [1.0]) == ERROR
    plant.log.expect(name)
    assert plant.snapshot() == before
    assert_unchanged(plant, state)


@isolated
@pytest.mark.parametrize("name", ["J1", "Rm"])
def test_invalid_parameter_combination_keeps_initialization_mode(name):
    plant = plant_in("initialization")
    good = plant.get1(name)
    plant.set(**{name: 0.0})  # passes the min = 0 check ...
    assert plant.status("exitInitializationMode") == ERROR  # ... but not the physics
    plant.log.expect(f"parameter {name} = 0 is invalid")
    # still in initialization mode: parameters readable, calculated values refused with
    # the reason, no stepping, the call can be repeated
    assert plant.get1(name) == 0.0
    plant.log.clear()
    assert plant.status("getReal", [plant.vr["theta2"]]) == ERROR
    plant.log.expect(f"parameter {name} = 0 is invalid")
    plant.log.clear()
    assert plant.status("doStep", 0.0, 1e-3) == ERROR
    plant.log.expect("illegal call sequence")
    plant.set(**{name: good})
    assert_unchanged(plant, "initialization")


# --- fmi2DoStep -----------------------------------------------------------------------------


@isolated
@pytest.mark.parametrize("h", [0.0, -1e-3, math.nan, math.inf], ids=["0", "negative", "nan", "inf"])
def test_bad_step_size_is_an_error(h):
    plant = plant_in("stepComplete")
    assert plant.status("doStep", plant.time, h) == ERROR
    assert [m for m in plant.log.messages if m[0] == ERROR]
    assert_unchanged(plant, "stepComplete")


@isolated
@pytest.mark.parametrize("offset", [1e-3, -1e-2, -0.05, math.nan], ids=["gap", "repeat", "start", "nan"])
def test_communication_point_other_than_the_current_time_is_an_error(offset):
    plant = plant_in("stepComplete")
    assert plant.status("doStep", plant.time + offset, 1e-3) == ERROR
    assert [m for m in plant.log.messages if m[0] == ERROR]
    assert_unchanged(plant, "stepComplete")


@isolated
def test_status_queries_after_normal_steps():
    plant = plant_in("initialization")
    plant.fmu.exitInitializationMode()
    t = 0.0
    for h in (1e-3, 0.02, 3e-4):
        plant.step(h)
        t += h
        assert plant.fmu.getRealStatus(LAST_SUCCESSFUL_TIME) == t
        assert plant.fmu.getBooleanStatus(TERMINATED) is False


@isolated
def test_do_step_past_the_defined_stop_time_is_an_error():
    # FMI 2.0, fmi2SetupExperiment: "if the environment tries to compute past stopTime
    # the FMU has to return fmi2Status = fmi2Error"
    plant = Plant().initialize(stop_time=0.01)
    plant.run([1e-3] * 10)
    assert plant.status("doStep", plant.time, 1e-3) == ERROR


@isolated
def test_solver_failure_discards_the_step_and_keeps_the_state():
    # an input so large that the derivative overflows: the solver cannot take any step
    plant = Plant(logging_on=True).initialize()
    plant.run([1e-2] * 3)
    t_start = plant.time
    saved = plant.fmu.getFMUstate()
    before = plant.get("theta1", "theta2", "omega1", "omega2")
    plant.set(u=1e308)
    assert plant.status("doStep", t_start, 1e-2) == DISCARD
    plant.log.expect("fmi2DoStep", status=DISCARD)
    assert plant.fmu.getRealStatus(LAST_SUCCESSFUL_TIME) == t_start
    assert plant.get("theta1", "theta2", "omega1", "omega2") == before
    # stepFailed: no further step, but the master can roll back and go on
    assert plant.status("doStep", t_start, 1e-2) == ERROR
    plant.fmu.setFMUstate(saved)
    plant.time = t_start
    _, after = plant.run([1e-2] * 3)
    control = Plant(name="control").initialize()
    _, expected = control.run([1e-2] * 6)
    assert after.tolist() == expected[3:].tolist()


# --- FMU state deserialization ------------------------------------------------------------


def corrupted(data, kind):
    rng = random.Random(kind)
    if kind == "empty":
        return b""
    if kind == "truncated by one byte":
        return data[:-1]
    if kind == "truncated to half":
        return data[: len(data) // 2]
    if kind == "random bytes":
        return bytes(rng.randrange(256) for _ in range(len(data)))
    if kind == "header only":
        return data[:16]
    position = {"flip in header": 3, "flip in values": len(data) // 2, "flip in checksum": len(data) - 1}[kind]
    flipped = bytearray(data)
    flipped[position] ^= 0x10
    return bytes(flipped)


BAD_BUFFERS = [
    "empty",
    "truncated by one byte",
    "truncated to half",
    "random bytes",
    "header only",
    "flip in header",
    "flip in values",
    "flip in checksum",
]


@isolated
@pytest.mark.parametrize("kind", BAD_BUFFERS)
def test_bad_serialized_state_is_an_error_and_changes_nothing(kind):
    plant = plant_in("stepComplete")
    t_saved = plant.time
    state = plant.fmu.getFMUstate()
    data = plant.fmu.serializeFMUstate(state)
    bad = corrupted(data, kind)
    assert bad != data
    raw = RawApi()
    buffer = ctypes.create_string_buffer(bad, max(len(bad), 1))
    # into a new state: nothing may be created
    new = c_void_p()
    assert raw.fmi2DeSerializeFMUstate(plant.component, buffer, len(bad), byref(new)) == ERROR
    assert not new.value
    plant.log.expect("fmi2DeSerializeFMUstate")
    # into an existing state: it must keep what it held
    assert raw.fmi2DeSerializeFMUstate(plant.component, buffer, len(bad), byref(state)) == ERROR
    plant.run([1e-3] * 3)  # move on, then come back through the kept state
    plant.fmu.setFMUstate(state)
    plant.time = t_saved
    assert_unchanged(plant, "stepComplete")


@isolated
def test_serialize_into_a_too_small_buffer_is_an_error_and_writes_nothing():
    plant = plant_in("stepComplete")
    raw = RawApi()
    state = plant.fmu.getFMUstate()
    size = c_size_t()
    assert raw.fmi2SerializedFMUstateSize(plant.component, state, byref(size)) == OK
    buffer = ctypes.create_string_buffer(b"\xaa" * (size.value + 64), size.value + 64)
    assert raw.fmi2SerializeFMUstate(plant.component, state, buffer, size.value - 1) == ERROR
    assert buffer.raw == b"\xaa" * (size.value + 64)
    assert [m for m in plant.log.messages if m[0] == ERROR]


# --- logging ---------------------------------------------------------------------------------


@isolated
def test_unknown_log_category_is_an_error_and_enables_nothing():
    plant = Plant()
    assert plant.status("setDebugLogging", True, ["logCalls", "logNoSuchThing"]) == ERROR
    plant.log.expect("logNoSuchThing")
    plant.log.clear()
    reach(plant, "stepComplete")
    assert plant.log.messages == [], "logCalls must not have been switched on"


@isolated
@pytest.mark.parametrize("category, function", [("logCalls", "fmi2DoStep"), ("logEvents", None)])
def test_known_log_category_is_honoured(category, function):
    plant = Plant(logging_on=False)
    plant.fmu.setDebugLogging(True, [category])
    reach(plant, "stepComplete")
    logged = [m for m in plant.log.messages if m[1] == category]
    assert logged, f"{category} on: messages expected"
    assert {m[1] for m in plant.log.messages} == {category}, "only the enabled category"
    if function:
        assert any(function in m[2] for m in logged)
    plant.fmu.setDebugLogging(False, [category])
    plant.log.clear()
    plant.run([1e-3] * 3)
    plant.fmu.terminate()
    assert plant.log.messages == []


@isolated
def test_logging_on_with_no_categories_means_all_and_off_means_none():
    plant = Plant(logging_on=False)
    plant.fmu.setDebugLogging(True, [])
    reach(plant, "stepComplete")
    assert {"logCalls", "logEvents"} <= {m[1] for m in plant.log.messages}
    plant.fmu.setDebugLogging(False, [])
    plant.log.clear()
    plant.run([1e-3] * 3)
    assert plant.log.messages == []


@isolated
def test_errors_are_logged_even_with_logging_off():
    plant = Plant(logging_on=False)
    reach(plant, "stepComplete")
    assert plant.log.messages == [], "a normal run is silent with logging off"
    assert plant.status("getInteger", [plant.vr["theta1"]]) == ERROR
    assert plant.status("doStep", plant.time, -1.0) == ERROR
    assert [m[0] for m in plant.log.messages] == [ERROR, ERROR]
    assert {m[1] for m in plant.log.messages} == {"logStatusError"}


@isolated
def test_percent_signs_in_messages_are_escaped_for_printf():
    # the text of an unknown category comes back in the message; a host logger that
    # formats with printf (fmpy's native proxy does) must print it verbatim
    name = "cat%s%n%d%%"
    raw_log = Plant(name="raw")
    assert raw_log.status("setDebugLogging", True, [name]) == ERROR
    (_, _, raw_message) = raw_log.log.expect("unknown log category")
    assert name.replace("%", "%%") in raw_message
    formatted = Plant(name="printf", printf=True)
    assert formatted.status("setDebugLogging", True, [name]) == ERROR
    (_, _, message) = formatted.log.expect("unknown log category")
    assert name in message
    # also through fmi2Instantiate's messages
    log = LogRecorder(printf=True)
    _, component = raw_instantiate(log, guid=b"{%s%n%s}")
    assert component is None
    assert "{%s%n%s}" in log.expect("GUID")[2]
