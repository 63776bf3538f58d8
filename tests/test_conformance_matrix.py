"""The robustness matrix of both FMUs' FMI 2.0 interfaces.

Every batch runs in a child process (conformance_support.run_child, on isolation.in_child):
the child announces each case before running it, so a crash (segfault, abort) fails the
test and the message names the last case reached; failures of single cases are collected
and reported together.

Interfaces: the plant as Co-Simulation (plant-CS) and as Model Exchange (plant-ME), the
controller as Co-Simulation (controller-CS). States (conformance_support.drive):
instantiated, initializationMode, stepComplete / eventMode + continuousTimeMode,
stepFailed (CS), terminated, error.

How the states are reached: all by legal calls, except
- 'error' (every interface): the glue enters it only when it catches a panic, which
  no call sequence triggers; it is reached by restoring an FMU state whose serialized
  machine state was changed to 'error' (conformance_support.craft_machine_state);
- 'stepFailed' of the controller: its doStep never discards; reached the same way.
  (The plant reaches 'stepFailed' legally: a step whose derivatives overflow is discarded.)
Not reachable at all: stepInProgress and stepCanceled (doStep is synchronous,
canRunAsynchronuously = false) and fatal.

The expected status of every call comes from the FMI 2.0 tables of allowed calls
(conformance_support.CS_ALLOWED / ME_ALLOWED): fmi2OK for an allowed call with valid
arguments, fmi2Error with a logged "illegal call sequence" for an illegal one, and a
rejected call must leave the instance bit for bit as it was (compared through its
serialized FMU state).
"""

from __future__ import annotations

import contextlib
import ctypes
import math
import os
import random
import signal
import struct
from ctypes import byref, c_char_p, c_double, c_int, c_size_t, c_void_p

import pytest

import conformance_support as cs
import isolation
from conformance_support import (
    CO_SIMULATION,
    DISCARD,
    ERROR,
    INTERFACES,
    MODEL_EXCHANGE,
    OK,
    EventInfo,
    drive,
    ints,
    raw_library,
    reals,
    vrs,
)

MODULE = "test_conformance_matrix"

# Cells of the matrix where the FMUs deviate from the FMI 2.0 tables: none today. A
# deviation found later is listed here as (interface, state, function) -> reason and
# checked by a strict xfail test of its own, so that a fix shows up as XPASS.
KNOWN_DEVIATIONS = {}

# Variables used for calls "with valid arguments", per model.
ROLES = {
    "plant": {
        "output": "theta2",
        "input": "u",
        "parameter": "J1",
        "boolean_parameter": "linear",
        "integer": None,
        "dd": ("tau1", "u"),
        "dd_me": ("alpha1", "theta2"),
    },
    "controller": {
        "output": "u",
        "input": "theta2",
        "parameter": "q1",
        "boolean_parameter": None,
        "integer": "design",
        "dd": ("u", "theta2"),
    },
}
BEFORE_INIT = ("instantiated", "initializationMode")


def _new(which, fmu_type):
    return raw_library(which).instantiate(fmu_type, name=b"matrix")


def running_state(fmu_type):
    """The state a running instance of `fmu_type` is in between its steps."""
    return "eventMode" if fmu_type == MODEL_EXCHANGE else "stepComplete"


@contextlib.contextmanager
def instance_in(which, fmu_type, state=None):
    """A fresh instance, driven to `state` if one is named, freed when the block ends."""
    inst = _new(which, fmu_type)
    try:
        if state is not None:
            drive(inst, state, which)
        yield inst
    finally:
        inst.free()


def _start_value(which, name):
    v = cs.variables(which)[name]
    return float(v.start) if v.type == "Real" else int(v.start)


def valid_call(inst, function, which, state):
    """Calls `function` on `inst` (in `state`) with valid arguments; returns the status.

    Functions without a status (fmi2GetTypesPlatform, fmi2GetVersion, fmi2FreeInstance)
    map a correct result to fmi2OK. Setters use a variable that the footnotes of the
    tables allow in that state if there is one, otherwise nvr = 0 (the call itself is
    then only a question of the state machine).
    """
    lib, roles, vr = inst.lib, ROLES[which], inst.vr
    c = inst.c
    f = lib.functions[function]
    if function == "fmi2GetTypesPlatform":
        return OK if f() == b"default" else ERROR
    if function == "fmi2GetVersion":
        return OK if f() == b"2.0" else ERROR
    if function == "fmi2FreeInstance":
        f(c)
        inst.c = None
        return OK
    if function == "fmi2SetDebugLogging":
        return f(c, 0, 1, (c_char_p * 1)(b"logEvents"))
    if function == "fmi2SetupExperiment":
        return f(c, 0, 0.0, 0.0, 0, 0.0)
    if function in ("fmi2EnterInitializationMode", "fmi2ExitInitializationMode", "fmi2Terminate",
                    "fmi2Reset", "fmi2EnterEventMode", "fmi2EnterContinuousTimeMode", "fmi2CancelStep"):
        return f(c)
    if function == "fmi2GetReal":
        return f(c, vrs(vr[roles["output"]]), 1, (c_double * 1)())
    if function == "fmi2GetInteger":
        if roles["integer"]:
            return f(c, vrs(vr[roles["integer"]], vr["ctrb_rank"]), 2, (c_int * 2)())
        return f(c, vrs(0), 0, (c_int * 1)())
    if function == "fmi2GetBoolean":
        if roles["boolean_parameter"]:
            return f(c, vrs(vr[roles["boolean_parameter"]]), 1, (c_int * 1)())
        return f(c, vrs(0), 0, (c_int * 1)())
    if function == "fmi2GetString":
        return f(c, vrs(0), 0, (c_char_p * 1)())
    if function == "fmi2SetReal":
        name = roles["parameter"] if state in BEFORE_INIT else roles["input"]
        value = _start_value(which, name) if state in BEFORE_INIT else 0.01
        return f(c, vrs(vr[name]), 1, reals(value))
    if function == "fmi2SetInteger":
        if roles["integer"] and state in BEFORE_INIT:
            return f(c, vrs(vr[roles["integer"]]), 1, ints(_start_value(which, roles["integer"])))
        return f(c, vrs(0), 0, ints(0))
    if function == "fmi2SetBoolean":
        if roles["boolean_parameter"] and state in BEFORE_INIT:
            return f(c, vrs(vr[roles["boolean_parameter"]]), 1, ints(0))
        return f(c, vrs(0), 0, ints(0))
    if function == "fmi2SetString":
        return f(c, vrs(0), 0, (c_char_p * 1)(b""))
    if function == "fmi2GetFMUstate":
        state_ptr = c_void_p()
        status = f(c, byref(state_ptr))
        if state_ptr.value:
            lib.fmi2FreeFMUstate(c, byref(state_ptr))
        return status
    if function in ("fmi2SetFMUstate", "fmi2FreeFMUstate", "fmi2SerializedFMUstateSize",
                    "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate"):
        snapshot = c_void_p()
        assert lib.fmi2GetFMUstate(c, byref(snapshot)) == OK
        try:
            if function == "fmi2SetFMUstate":
                return f(c, snapshot)
            if function == "fmi2FreeFMUstate":
                return f(c, byref(snapshot))
            size = c_size_t()
            if function == "fmi2SerializedFMUstateSize":
                return f(c, snapshot, byref(size))
            assert lib.fmi2SerializedFMUstateSize(c, snapshot, byref(size)) == OK
            buffer = ctypes.create_string_buffer(size.value)
            if function == "fmi2SerializeFMUstate":
                return f(c, snapshot, buffer, size.value)
            assert lib.fmi2SerializeFMUstate(c, snapshot, buffer, size.value) == OK
            new = c_void_p()
            status = f(c, buffer, size.value, byref(new))
            if new.value:
                lib.fmi2FreeFMUstate(c, byref(new))
            return status
        finally:
            if snapshot.value:
                lib.fmi2FreeFMUstate(c, byref(snapshot))
    if function == "fmi2GetDirectionalDerivative":
        unknown, known = roles["dd_me"] if inst.fmu_type == MODEL_EXCHANGE else roles["dd"]
        return f(c, vrs(vr[unknown]), 1, vrs(vr[known]), 1, reals(1.0), (c_double * 1)())
    # Model Exchange
    if function == "fmi2NewDiscreteStates":
        return f(c, byref(EventInfo()))
    if function == "fmi2CompletedIntegratorStep":
        return f(c, 1, byref(c_int()), byref(c_int()))
    if function == "fmi2SetTime":
        return f(c, 0.02)
    if function == "fmi2SetContinuousStates":
        return f(c, reals(0.01, 0.2, -0.3, 0.4), 4)
    if function in ("fmi2GetDerivatives", "fmi2GetContinuousStates", "fmi2GetNominalsOfContinuousStates"):
        return f(c, (c_double * 4)(), 4)
    if function == "fmi2GetEventIndicators":
        return f(c, (c_double * 1)(), 0)  # numberOfEventIndicators = 0
    # Co-Simulation
    if function in ("fmi2SetRealInputDerivatives", "fmi2GetRealOutputDerivatives"):
        # canInterpolateInputs = false, maxOutputDerivativeOrder = 0: only nvr = 0 is valid
        return f(c, vrs(0), 0, ints(1), (c_double * 1)())
    if function == "fmi2DoStep":
        return f(c, inst.time, 1e-3, 1)
    if function == "fmi2GetStatus":
        return f(c, cs.DO_STEP_STATUS, byref(c_int()))
    if function == "fmi2GetRealStatus":
        return f(c, cs.LAST_SUCCESSFUL_TIME, byref(c_double()))
    if function == "fmi2GetIntegerStatus":
        return f(c, cs.DO_STEP_STATUS, byref(c_int()))
    if function == "fmi2GetBooleanStatus":
        return f(c, cs.TERMINATED_KIND, byref(c_int()))
    if function == "fmi2GetStringStatus":
        return f(c, cs.PENDING_STATUS, byref(c_char_p()))
    raise KeyError(function)


def expected_status(interface, state, function):
    _, _, _, allowed = INTERFACES[interface]
    if state in allowed[function]:
        return cs.ALLOWED_RESULT.get(function, {OK})
    return {ERROR}


def check_cell(interface, state, function):
    """One cell of the matrix: fresh instance, drive to `state`, call, compare."""
    which, fmu_type, _, _ = INTERFACES[interface]
    with instance_in(which, fmu_type, state) as inst:
        before = inst.serialized_now()
        inst.log.clear()
        status = valid_call(inst, function, which, state)
        expected = expected_status(interface, state, function)
        assert status in expected, (
            f"status {cs.STATUS_NAMES[status]}, expected {[cs.STATUS_NAMES[s] for s in sorted(expected)]};"
            f" log {inst.log.messages[-2:]}"
        )
        if expected == {ERROR}:
            assert inst.error_logged("illegal call sequence"), f"no 'illegal call sequence' line: {inst.log.messages}"
            assert inst.serialized_now() == before, "the rejected call changed the instance"
        elif status == OK and function not in ("fmi2FreeInstance",):
            assert not inst.error_logged(), f"allowed call logged an error: {inst.log.messages}"
        return status


def batch_state_machine(batch, interface, deviations):
    """Every function of PROTOTYPES (but fmi2Instantiate) in every state of `interface`."""
    _, _, states, allowed = INTERFACES[interface]
    wanted = {tuple(k) for k in deviations}
    for state in states:
        for function in allowed:
            key = (interface, state, function)
            if deviations and key not in wanted:
                continue
            if not deviations and key in KNOWN_DEVIATIONS:
                continue
            batch.case(f"{interface}/{state}/{function}", check_cell, interface, state, function)


@pytest.mark.parametrize("interface", list(INTERFACES))
def test_every_function_in_every_state_follows_the_fmi2_tables(interface):
    result = cs.run_child(MODULE, "batch_state_machine", interface=interface, deviations=[])
    print(f"{interface}: {result['count']} cells in {result['seconds']:.2f} s")
    cs.assert_batch(result, minimum_checks=200)


# --- NULL pointers -----------------------------------------------------------------------------


def null_cases(which, fmu_type):
    """(name, state, call(inst) -> status, message must say NULL) for every pointer argument."""
    vr = cs.value_references(which)
    output = vr[ROLES[which]["output"]]
    known = vr[(ROLES[which]["dd_me"] if fmu_type == MODEL_EXCHANGE else ROLES[which]["dd"])[1]]
    unknown = vr[(ROLES[which]["dd_me"] if fmu_type == MODEL_EXCHANGE else ROLES[which]["dd"])[0]]
    running = "eventMode" if fmu_type == MODEL_EXCHANGE else "stepComplete"
    settable = vr[ROLES[which]["input"]]
    cases = []

    def add(name, state, call, says_null=True):
        cases.append((name, state, call, says_null))

    for t, ctype in (("Real", c_double), ("Integer", c_int), ("Boolean", c_int), ("String", c_char_p)):
        add(f"fmi2Get{t} vr", running, lambda i, t=t, ct=ctype: i.call(f"fmi2Get{t}", None, 1, (ct * 1)()))
        add(f"fmi2Get{t} value", running, lambda i, t=t: i.call(f"fmi2Get{t}", vrs(output), 1, None))
        add(f"fmi2Set{t} vr", running, lambda i, t=t, ct=ctype: i.call(f"fmi2Set{t}", None, 1, (ct * 1)()))
        add(f"fmi2Set{t} value", running, lambda i, t=t: i.call(f"fmi2Set{t}", vrs(settable), 1, None))
    add("fmi2SetDebugLogging categories", running, lambda i: i.call("fmi2SetDebugLogging", 1, 2, None))
    add("fmi2SetDebugLogging categories[1]", running,
        lambda i: i.call("fmi2SetDebugLogging", 1, 2, (c_char_p * 2)(b"logEvents", None)))
    add("fmi2GetFMUstate FMUstate", running, lambda i: i.call("fmi2GetFMUstate", None))
    add("fmi2SetFMUstate FMUstate", running, lambda i: i.call("fmi2SetFMUstate", None))
    add("fmi2FreeFMUstate FMUstate", running, lambda i: i.call("fmi2FreeFMUstate", None))
    add("fmi2SerializedFMUstateSize FMUstate", running,
        lambda i: i.call("fmi2SerializedFMUstateSize", None, byref(c_size_t())))

    def with_state(body):
        def call(i):
            state = i.get_fmu_state()
            try:
                return body(i, state)
            finally:
                i.call("fmi2FreeFMUstate", byref(state))

        return call

    add("fmi2SerializedFMUstateSize size", running,
        with_state(lambda i, s: i.call("fmi2SerializedFMUstateSize", s, None)))
    add("fmi2SerializeFMUstate FMUstate", running,
        lambda i: i.call("fmi2SerializeFMUstate", None, ctypes.create_string_buffer(4096), 4096))
    add("fmi2SerializeFMUstate serializedState", running,
        with_state(lambda i, s: i.call("fmi2SerializeFMUstate", s, None, 4096)))

    def deserialize_null(argument):
        def call(i):
            data = i.serialized_now()
            buffer = ctypes.create_string_buffer(data, len(data))
            if argument == "serializedState":
                return i.call("fmi2DeSerializeFMUstate", None, len(data), byref(c_void_p()))
            return i.call("fmi2DeSerializeFMUstate", buffer, len(data), None)

        return call

    add("fmi2DeSerializeFMUstate serializedState", running, deserialize_null("serializedState"))
    # size 0 with NULL is not a NULL-pointer case (nothing to read), but no state either
    add("fmi2DeSerializeFMUstate serializedState, size 0", running,
        lambda i: i.call("fmi2DeSerializeFMUstate", None, 0, byref(c_void_p())), False)
    add("fmi2DeSerializeFMUstate FMUstate", running, deserialize_null("FMUstate"))
    dd_args = lambda: [vrs(unknown), 1, vrs(known), 1, reals(1.0), (c_double * 1)()]  # noqa: E731
    for index, argument in ((0, "vUnknown_ref"), (2, "vKnown_ref"), (4, "dvKnown"), (5, "dvUnknown")):
        def call(i, index=index):
            args = dd_args()
            args[index] = None
            return i.call("fmi2GetDirectionalDerivative", *args)

        add(f"fmi2GetDirectionalDerivative {argument}", running, call)
    if fmu_type == MODEL_EXCHANGE:
        add("fmi2NewDiscreteStates eventInfo", "eventMode", lambda i: i.call("fmi2NewDiscreteStates", None))
        ct = "continuousTimeMode"
        add("fmi2CompletedIntegratorStep enterEventMode", ct,
            lambda i: i.call("fmi2CompletedIntegratorStep", 1, None, byref(c_int())))
        add("fmi2CompletedIntegratorStep terminateSimulation", ct,
            lambda i: i.call("fmi2CompletedIntegratorStep", 1, byref(c_int()), None))
        for function in ("fmi2SetContinuousStates", "fmi2GetDerivatives", "fmi2GetContinuousStates",
                         "fmi2GetNominalsOfContinuousStates"):
            add(f"{function} array", ct, lambda i, function=function: i.call(function, None, 4))
        # ni > 0 is an error of its own (the model has no event indicators): any fmi2Error with a line
        add("fmi2GetEventIndicators eventIndicators", ct,
            lambda i: i.call("fmi2GetEventIndicators", None, 1), False)
    else:
        for kind, function, ctype in (
            (cs.DO_STEP_STATUS, "fmi2GetStatus", c_int),
            (cs.LAST_SUCCESSFUL_TIME, "fmi2GetRealStatus", c_double),
            (cs.DO_STEP_STATUS, "fmi2GetIntegerStatus", c_int),
            (cs.TERMINATED_KIND, "fmi2GetBooleanStatus", c_int),
            (cs.PENDING_STATUS, "fmi2GetStringStatus", c_char_p),
        ):
            add(f"{function} value", "stepComplete", lambda i, f=function, k=kind: i.call(f, k, None))
        # nvr > 0 is refused before any pointer is read (not supported): fmi2Error with a line
        for function in ("fmi2SetRealInputDerivatives", "fmi2GetRealOutputDerivatives"):
            for argument in ("vr", "order", "value"):
                def call(i, function=function, argument=argument):
                    args = {"vr": vrs(output), "order": ints(1), "value": (c_double * 1)()}
                    args[argument] = None
                    return i.call(function, args["vr"], 1, args["order"], args["value"])

                add(f"{function} {argument}", "stepComplete", call, False)
    return cases


def check_null(which, fmu_type, state, call, says_null):
    with instance_in(which, fmu_type, state) as inst:
        before = inst.serialized_now()
        inst.log.clear()
        status = call(inst)
        assert status == ERROR, f"status {status}; log {inst.log.messages}"
        lines = inst.error_logged("NULL" if says_null else "")
        assert lines, f"no error line{' mentioning NULL' if says_null else ''}: {inst.log.messages}"
        assert inst.serialized_now() == before, "the rejected call changed the instance"


def check_null_component(which, fmu_type):
    """fmi2Error from every function given a NULL component (there is no logger to call)."""
    lib = raw_library(which)
    for function, (restype, argtypes) in cs.PROTOTYPES.items():
        if not argtypes or argtypes[0] is not c_void_p or function == "fmi2Instantiate":
            continue
        args = [None] + [0 if t in (c_int, c_size_t, c_double) else None for t in argtypes[1:]]
        if function == "fmi2FreeInstance":
            lib.functions[function](*args)  # must simply return
            continue
        status = lib.functions[function](*args)
        assert status == ERROR, f"{function}(NULL, ...) returned {status}"
    # and with otherwise valid arrays
    assert lib.fmi2GetReal(None, vrs(0), 1, (c_double * 1)()) == ERROR


def check_instantiate_nulls(which):
    lib = raw_library(which)
    md = lib.md
    location = (cs.unzipped(which) / "resources").as_uri().encode()
    guid = md.guid.encode()

    log = cs.LogRecorder()
    assert lib.fmi2Instantiate(None, CO_SIMULATION, guid, location, byref(log.callbacks), 0, 0) is None
    assert [m for m in log.messages if m[0] == ERROR and "instanceName" in m[2]], log.messages
    log = cs.LogRecorder()
    assert lib.fmi2Instantiate(b"x", CO_SIMULATION, None, location, byref(log.callbacks), 0, 0) is None
    assert [m for m in log.messages if m[0] == ERROR and "GUID" in m[2]], log.messages
    # no callbacks at all: nothing to log with, NULL is the only answer
    assert lib.fmi2Instantiate(b"x", CO_SIMULATION, guid, location, None, 0, 0) is None
    # a callbacks struct without a logger: a wrong GUID must still give NULL, silently
    empty = cs.CallbackFunctions()
    assert lib.fmi2Instantiate(b"x", CO_SIMULATION, b"{wrong}", location, byref(empty), 0, 0) is None
    # fmuResourceLocation NULL: the models use no resources; either answer is conformant,
    # but an instance, if returned, must work
    log = cs.LogRecorder()
    c = lib.fmi2Instantiate(b"x", CO_SIMULATION, guid, None, byref(log.callbacks), 0, 0)
    if c:
        assert lib.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) == OK
        assert lib.fmi2EnterInitializationMode(c) == OK
        assert lib.fmi2ExitInitializationMode(c) == OK
        assert lib.fmi2DoStep(c, 0.0, 1e-3, 1) == OK
        lib.fmi2FreeInstance(c)
    else:
        assert [m for m in log.messages if m[0] == ERROR], log.messages
    # FreeFMUstate of a NULL FMUstate (not a NULL pointer to it): "the call is ignored"
    inst = _new(which, CO_SIMULATION)
    nothing = c_void_p()
    assert inst.call("fmi2FreeFMUstate", byref(nothing)) == OK
    inst.free()


def batch_null_pointers(batch, interface):
    which, fmu_type, _, _ = INTERFACES[interface]
    for name, state, call, says_null in null_cases(which, fmu_type):
        batch.case(f"{interface}/{name} NULL", check_null, which, fmu_type, state, call, says_null)
    batch.case(f"{interface}/NULL component in every function", check_null_component, which, fmu_type)
    if fmu_type == CO_SIMULATION:
        batch.case(f"{which}/fmi2Instantiate NULL arguments", check_instantiate_nulls, which)


@pytest.mark.parametrize("interface", list(INTERFACES))
def test_null_pointer_arguments_are_errors_never_crashes(interface):
    result = cs.run_child(MODULE, "batch_null_pointers", interface=interface)
    print(f"{interface}: {result['count']} NULL cases in {result['seconds']:.2f} s")
    cs.assert_batch(result, minimum_checks=20)


# --- value references and types ---------------------------------------------------------------


def running_instance(which, fmu_type, state=None):
    inst = _new(which, fmu_type)
    drive(inst, state or running_state(fmu_type), which)
    return inst


def rejected(inst, status, text):
    """The call returned fmi2Error and logged `text`; nothing changed is checked by callers."""
    assert status == ERROR, f"status {status}; log {inst.log.messages[-2:]}"
    assert inst.error_logged(text), f"no error line with {text!r}: {inst.log.messages[-3:]}"


def check_unknown_value_references(which, fmu_type):
    with instance_in(which, fmu_type, running_state(fmu_type)) as inst:
        n = len(inst.lib.md.modelVariables)
        before = inst.serialized_now()
        good = inst.vr[ROLES[which]["output"]]
        for bad in (n, n + 7, 2**31, 2**32 - 1):
            for t, ctype in (("Real", c_double), ("Integer", c_int), ("Boolean", c_int), ("String", c_char_p)):
                for direction in ("Get", "Set"):
                    inst.log.clear()
                    values = (ctype * 2)() if ctype is not c_char_p else (c_char_p * 2)(b"", b"")
                    status = inst.call(f"fmi2{direction}{t}", vrs(good if t == "Real" else bad, bad), 2, values)
                    rejected(inst, status, "unknown value reference")
            inst.log.clear()
            unknown, known = (ROLES[which]["dd_me"] if fmu_type == MODEL_EXCHANGE else ROLES[which]["dd"])
            rejected(inst, inst.directional([bad], [known], [1.0])[0], "unknown value reference")
            inst.log.clear()
            rejected(inst, inst.directional([unknown], [bad], [1.0])[0], "unknown value reference")
        assert inst.serialized_now() == before


def check_repeated_value_references(which, fmu_type):
    # get [vr, vr] gives the value twice; set [vr, vr] takes the last
    with instance_in(which, fmu_type, "initializationMode") as inst:
        vr = inst.vr
        if which == "plant":
            assert inst.call("fmi2SetReal", vrs(vr["theta2_0"], vr["theta2_0"]), 2, reals(0.2, 0.3)) == OK
            assert inst.get_real("theta2_0", "theta2_0") == [0.3, 0.3]
            assert inst.call("fmi2SetBoolean", vrs(vr["linear"], vr["linear"]), 2, ints(1, 0)) == OK
            out = (c_int * 2)()
            assert inst.call("fmi2GetBoolean", vrs(vr["linear"], vr["linear"]), 2, out) == OK
            assert list(out) == [0, 0]
        else:
            assert inst.call("fmi2SetInteger", vrs(vr["design"], vr["design"]), 2, ints(1, 3)) == OK
            out = (c_int * 2)()
            assert inst.call("fmi2GetInteger", vrs(vr["design"], vr["design"]), 2, out) == OK
            assert list(out) == [3, 3]
            assert inst.call("fmi2GetInteger", vrs(vr["ctrb_rank"], vr["ctrb_rank"]), 2, out) == OK
            assert list(out) == [4, 4]
        assert inst.call("fmi2ExitInitializationMode") == OK
        if fmu_type == MODEL_EXCHANGE:
            assert inst.call("fmi2NewDiscreteStates", byref(EventInfo())) == OK
            assert inst.call("fmi2EnterContinuousTimeMode") == OK
        name = ROLES[which]["input"]
        assert inst.call("fmi2SetReal", vrs(vr[name], vr[name]), 2, reals(0.25, -0.5)) == OK
        assert inst.get_real(name, name) == [-0.5, -0.5]
        output = ROLES[which]["output"]
        a, b = inst.get_real(output, output)
        assert a == b
        # and a repeated known in a directional derivative counts once per occurrence
        unknown, known = (ROLES[which]["dd_me"] if fmu_type == MODEL_EXCHANGE else ROLES[which]["dd"])
        status, single = inst.directional([unknown], [known], [1.0])
        assert status == OK
        status, double = inst.directional([unknown, unknown], [known, known], [1.0, 2.0])
        assert status == OK and double[0] == double[1]
        assert double[0] == pytest.approx(3 * single[0], rel=1e-15, abs=0)


def check_wrong_types(which, fmu_type):
    with instance_in(which, fmu_type, "initializationMode") as inst:
        vr = inst.vr
        before = inst.serialized_now()
        real = vr[ROLES[which]["output"]]
        real_param = vr[ROLES[which]["parameter"]]
        cases = [
            ("fmi2GetInteger", real, c_int, "Real"),
            ("fmi2GetBoolean", real, c_int, "Real"),
            ("fmi2GetString", real, c_char_p, "String"),
            ("fmi2SetInteger", real_param, c_int, "Real"),
            ("fmi2SetBoolean", real_param, c_int, "Real"),
            ("fmi2SetString", real_param, c_char_p, "String"),
        ]
        if which == "plant":
            cases += [("fmi2GetReal", vr["linear"], c_double, "Boolean"),
                      ("fmi2SetReal", vr["linear"], c_double, "Boolean"),
                      ("fmi2GetInteger", vr["linear"], c_int, "Boolean")]
        else:
            cases += [("fmi2GetReal", vr["design"], c_double, "Enumeration"),
                      ("fmi2SetReal", vr["design"], c_double, "Enumeration"),
                      ("fmi2GetBoolean", vr["ctrb_rank"], c_int, "Integer"),
                      ("fmi2GetReal", vr["ctrb_rank"], c_double, "Integer")]
        for function, ref, ctype, type_name in cases:
            inst.log.clear()
            values = (ctype * 1)() if ctype is not c_char_p else (c_char_p * 1)(b"1")
            status = inst.call(function, vrs(ref), 1, values)
            assert status == ERROR, (function, ref, status)
            assert inst.error_logged("type"), (function, inst.log.messages)
            assert inst.error_logged(type_name) or type_name == "Enumeration", (function, inst.log.messages)
        assert inst.serialized_now() == before
        # the right accessors work
        if which == "plant":
            out = (c_int * 1)()
            assert inst.call("fmi2GetBoolean", vrs(vr["linear"]), 1, out) == OK and out[0] == 0
        else:
            out = (c_int * 2)()
            assert inst.call("fmi2GetInteger", vrs(vr["design"], vr["ctrb_rank"]), 2, out) == OK
            assert list(out) == [3, 4]
        # a known that is not Real
        if which == "plant":
            unknown = ROLES[which]["dd_me"][0] if fmu_type == MODEL_EXCHANGE else "tau1"
            inst.log.clear()
            rejected(inst, inst.directional([unknown], [vr["linear"]], [1.0])[0], "Boolean")


def batch_value_references(batch, interface):
    which, fmu_type, _, _ = INTERFACES[interface]
    batch.case(f"{interface}/unknown value references", check_unknown_value_references, which, fmu_type)
    batch.case(f"{interface}/repeated value references", check_repeated_value_references, which, fmu_type)
    batch.case(f"{interface}/accessors of the wrong type", check_wrong_types, which, fmu_type)


@pytest.mark.parametrize("interface", list(INTERFACES))
def test_value_references_and_types(interface):
    result = cs.run_child(MODULE, "batch_value_references", interface=interface)
    cs.assert_batch(result, minimum_checks=3)


# --- values: fixed parameters after initialization, non-finite numbers ------------------------


def start_value_array(v):
    """The start value of variable `v` as a one-element ctypes array of its C type."""
    if v.type == "Real":
        return reals(float(v.start))
    if v.type == "Boolean":
        return ints(1 if str(v.start).lower() in ("true", "1") else 0)
    return ints(int(v.start))


def setter_of(v):
    return {"Real": "fmi2SetReal", "Boolean": "fmi2SetBoolean"}.get(v.type, "fmi2SetInteger")


def check_set_after_initialization(which, fmu_type, state, name):
    """Parameters are fixed: refused once initialization is over, even with their own value."""
    with instance_in(which, fmu_type, state) as inst:
        before = inst.serialized_now()
        v = cs.variables(which)[name]
        status = inst.call(setter_of(v), vrs(v.valueReference), 1, start_value_array(v))
        assert status == ERROR, f"{name} set in {state}: status {status}"
        # Non-Real setters are not callable at all in continuous-time mode.
        illegal_call = state == "continuousTimeMode" and v.type != "Real"
        assert inst.error_logged("illegal call sequence" if illegal_call else name), inst.log.messages
        assert inst.serialized_now() == before


def check_set_before_initialization(which, fmu_type, state, name):
    with instance_in(which, fmu_type, state) as inst:
        v = cs.variables(which)[name]
        status = inst.call(setter_of(v), vrs(v.valueReference), 1, start_value_array(v))
        assert status == OK, (name, state, inst.log.messages[-2:])


def check_calculated_cannot_be_set(which, fmu_type, state, names):
    with instance_in(which, fmu_type, state) as inst:
        before = inst.serialized_now()
        for name in names:
            v = cs.variables(which)[name]
            function = "fmi2SetReal" if v.type == "Real" else "fmi2SetInteger"
            inst.log.clear()
            status = inst.call(function, vrs(v.valueReference), 1, (reals if v.type == "Real" else ints)(1))
            assert status == ERROR, (name, state, status)
            assert inst.error_logged(), (name, inst.log.messages)
        assert inst.serialized_now() == before


def check_non_finite(which, fmu_type, state, name, value):
    with instance_in(which, fmu_type, state) as inst:
        before = inst.serialized_now()
        status = inst.call("fmi2SetReal", vrs(inst.vr[name]), 1, reals(value))
        if (which, name) in (("controller", "u_max"), ("controller", "theta1_max"), ("plant", "u_sat")) and value == math.inf:
            assert status == OK, f"{name} = INF means no limit"
            return
        assert status == ERROR, f"{name} = {value}: status {status}"
        assert inst.error_logged("not a finite number"), inst.log.messages
        assert inst.serialized_now() == before


def check_non_finite_me(which):
    """States, time and start time: non-finite values are refused, nothing changes."""
    with instance_in(which, MODEL_EXCHANGE, "continuousTimeMode") as inst:
        before = inst.serialized_now()
        for bad in (math.nan, math.inf, -math.inf):
            for i in range(4):
                x = cs.plant_me_state()
                x[i] = bad
                inst.log.clear()
                rejected(inst, inst.set_states(x), "not a finite number")
            inst.log.clear()
            rejected(inst, inst.call("fmi2SetTime", bad), "not finite")
        assert inst.serialized_now() == before


def check_setup_experiment_values(which, fmu_type):
    for start, stop_defined, stop in ((math.nan, 0, 0.0), (math.inf, 0, 0.0), (-math.inf, 0, 0.0),
                                      (1.0, 1, 0.5), (0.0, 1, math.nan)):
        with instance_in(which, fmu_type) as inst:
            before = inst.serialized_now()
            status = inst.call("fmi2SetupExperiment", 0, 0.0, start, stop_defined, stop)
            assert status == ERROR, (start, stop, status)
            assert inst.error_logged(), inst.log.messages
            assert inst.serialized_now() == before


def batch_values(batch, interface):
    which, fmu_type, _, _ = INTERFACES[interface]
    md_vars = cs.variables(which)
    parameters = [n for n, v in md_vars.items() if v.causality == "parameter"]
    calculated = [n for n, v in md_vars.items() if v.causality in ("calculatedParameter", "output", "local")]
    reals_settable = [n for n, v in md_vars.items() if v.type == "Real" and v.causality in ("parameter", "input")]
    inputs = [n for n, v in md_vars.items() if v.causality == "input"]
    after = ("eventMode", "continuousTimeMode") if fmu_type == MODEL_EXCHANGE else ("stepComplete",)
    for state in after:
        for name in parameters:
            batch.case(f"{interface}/{state}/set fixed parameter {name}", check_set_after_initialization,
                       which, fmu_type, state, name)
    for state in ("instantiated", "initializationMode"):
        for name in parameters:
            batch.case(f"{interface}/{state}/set parameter {name}", check_set_before_initialization,
                       which, fmu_type, state, name)
    for state in ("initializationMode",) + after:
        batch.case(f"{interface}/{state}/set calculated values", check_calculated_cannot_be_set,
                   which, fmu_type, state, calculated)
    for value in (math.nan, math.inf, -math.inf):
        for name in reals_settable:
            state = "initializationMode" if name not in inputs else after[-1]
            batch.case(f"{interface}/{state}/set {name} = {value}", check_non_finite, which, fmu_type, state,
                       name, value)
    if fmu_type == MODEL_EXCHANGE:
        batch.case(f"{interface}/non-finite states and time", check_non_finite_me, which)
    batch.case(f"{interface}/setupExperiment non-finite or reversed times", check_setup_experiment_values,
               which, fmu_type)


@pytest.mark.parametrize("interface", list(INTERFACES))
def test_parameter_and_non_finite_values(interface):
    result = cs.run_child(MODULE, "batch_values", interface=interface)
    print(f"{interface}: {result['count']} value cases in {result['seconds']:.2f} s")
    cs.assert_batch(result, minimum_checks=40)


# --- fmi2DoStep arguments --------------------------------------------------------------------


def check_bad_step(which, h, offset):
    with instance_in(which, CO_SIMULATION, running_state(CO_SIMULATION)) as inst:
        before = inst.serialized_now()
        t = inst.time + offset if not isinstance(offset, str) else {"nan": math.nan, "inf": math.inf}[offset]
        status = inst.call("fmi2DoStep", t, h, 1)
        assert status == ERROR, f"doStep({t}, {h}) returned {status}"
        assert inst.error_logged("fmi2DoStep"), inst.log.messages
        assert inst.serialized_now() == before
        # and the instance goes on from where it was
        assert inst.do_step(1e-3) == OK, inst.log.messages[-2:]


def check_step_within_slack(which):
    with instance_in(which, CO_SIMULATION, running_state(CO_SIMULATION)) as inst:
        # a master computing t as n * h lands a few ulps away: accepted
        assert inst.call("fmi2DoStep", 3 * 1e-3, 1e-3, 1) == OK, inst.log.messages[-2:]
        assert inst.call("fmi2DoStep", inst.time + 1e-3 + 1e-15, 1e-3, 1) == OK, inst.log.messages[-2:]


def batch_do_step(batch, which):
    # 5e-324 and 1e-300 do not advance t = 3e-3 at all (t + h == t)
    for h in (0.0, -0.0, -1e-3, math.nan, math.inf, -math.inf, 5e-324, 1e-300):
        batch.case(f"{which}/doStep h = {h}", check_bad_step, which, h, 0.0)
    for offset in (1e-3, -1e-3, -3e-3, 1e-6, "nan", "inf"):
        batch.case(f"{which}/doStep from t + {offset}", check_bad_step, which, 1e-3, offset)
    batch.case(f"{which}/doStep within the time slack", check_step_within_slack, which)


@pytest.mark.parametrize("which", ["plant", "controller"])
def test_bad_step_sizes_and_communication_points(which):
    result = cs.run_child(MODULE, "batch_do_step", which=which)
    cs.assert_batch(result, minimum_checks=15)


# --- fmi2DeSerializeFMUstate on bad buffers ---------------------------------------------------

FUZZ_SEED = 20261212


def bad_buffers(valid: bytes, other_model: bytes):
    """(name, bytes) of buffers that must all be refused; fixed seed."""
    rng = random.Random(FUZZ_SEED)
    n = len(valid)
    out = [("empty", b"")]
    out += [(f"prefix {k}", valid[:k]) for k in range(n)]  # every truncation
    out += [(f"byte {i} inverted", valid[:i] + bytes([valid[i] ^ 0xFF]) + valid[i + 1:]) for i in range(n)]
    for position in rng.sample(range(n), min(200, n)):
        bit = 1 << rng.randrange(8)
        flipped = valid[:position] + bytes([valid[position] ^ bit]) + valid[position + 1:]
        out.append((f"bit {bit} of byte {position}", flipped))
    for k in range(100):
        length = rng.choice([1, 7, 8, 16, 24, n - 8, n - 1, n, n + 1, n + 8, 2 * n, rng.randrange(1, 3 * n)])
        out.append((f"random {k} ({length} bytes)", bytes(rng.randrange(256) for _ in range(length))))
    for k in range(50):  # valid header, random tail: gets past the magic
        tail = bytes(rng.randrange(256) for _ in range(rng.randrange(0, n)))
        out.append((f"magic + random {k}", valid[:8] + tail))
    out.append(("appended byte", valid + b"\x00"))
    out.append(("other model", other_model))
    out.append(("other model truncated", other_model[: len(other_model) // 2]))
    # checksum-consistent buffers with bad contents: the parser's deeper checks
    layout = cs.parse_serialized(valid)
    content = valid[:-4]
    token_len, _ = cs.varint(valid, layout["token_len_at"])
    token_len_bytes = len(cs.encode_varint(token_len))
    for label, value in (("huge", 2**63), ("all ones", 2**64 - 1), ("one more", token_len + 1), ("zero", 0)):
        out.append((f"token length {label} (checksum fixed)",
                    cs.patch_bytes(valid, layout["token_len_at"], cs.encode_varint(value), token_len_bytes)))
    n_values, _ = cs.varint(valid, layout["values_len_at"])
    n_values_bytes = len(cs.encode_varint(n_values))
    for label, value in (("huge", 2**61), ("all ones", 2**64 - 1), ("one more", n_values + 1),
                         ("one less", n_values - 1), ("zero", 0)):
        out.append((f"value count {label} (checksum fixed)",
                    cs.patch_bytes(valid, layout["values_len_at"], cs.encode_varint(value), n_values_bytes)))
    out.append(("last byte dropped (checksum fixed)", cs.with_checksum(content[:-1])))
    out.append(("values dropped, count adjusted (checksum fixed)",
                cs.with_checksum(content[: layout["values_len_at"]] + cs.encode_varint(3)
                                 + content[layout["values_len_at"] + n_values_bytes:][:27])))
    for code in (8, 9, 127, 128, 2**32, 2**64 - 1):
        out.append((f"machine code {code} (checksum fixed)", cs.patch_machine(valid, code)))
    for value in (math.nan, math.inf, -math.inf):
        for word, name in enumerate(("start time", "elapsed time", "elapsed time low part")):
            out.append((f"{name} = {value} (checksum fixed)", cs.patch_f64(valid, layout["time_at"] + 8 * word, value)))
        out.append((f"last successful time = {value} (checksum fixed)",
                    cs.patch_f64(valid, layout["last_successful_time_at"], value)))
    return out


def odd_but_well_formed(valid: bytes):
    """Checksum-consistent buffers with odd numbers in the last bytes (the model's own
    state): some are legitimately refused, some accepted (the checksum guards against
    corruption, not against crafted contents); either way the call must return, not crash."""
    end = cs.parse_serialized(valid)["content_end"]
    return [
        (f"8 bytes at end - {8 * back + 1} = {value} (checksum fixed)", cs.patch_f64(valid, end - 8 * back - 1, value))
        for back in range(1, 7)
        for value in (math.nan, math.inf, -1.0, 1e308)
    ]


def check_deserialize_fuzz(which, fmu_type, batch):
    inst = running_instance(which, fmu_type, "continuousTimeMode" if fmu_type == MODEL_EXCHANGE else "stepComplete")
    other_which = "controller" if which == "plant" else "plant"
    other = running_instance(other_which, CO_SIMULATION)
    valid = inst.serialized_now()
    other_model = other.serialized_now()
    other.free()
    before = valid
    existing = inst.get_fmu_state()
    existing_bytes = inst.serialize(existing)
    cases = bad_buffers(valid, other_model)
    accepted = []
    for name, data in cases:
        isolation.reached(f"{which}/{fmu_type}/{name}")
        # into a new FMU state: nothing may be created
        inst.log.clear()
        status, new = inst.deserialize(data)
        if status != ERROR or new.value:
            accepted.append(f"{name}: status {status}, state {'created' if new.value else 'NULL'}")
            if new.value:
                inst.call("fmi2FreeFMUstate", byref(new))
            continue
        if not inst.error_logged("fmi2DeSerializeFMUstate"):
            accepted.append(f"{name}: no error line")
        # into an existing FMU state: it keeps what it held
        status, _ = inst.deserialize(data, into=existing)
        if status != ERROR:
            accepted.append(f"{name} (into an existing state): status {status}")
    batch.check(f"{which}/{fmu_type}: {len(cases)} bad buffers refused", not accepted, "\n  ".join(accepted[:30]))
    odd_answers = set()
    for name, data in odd_but_well_formed(valid):
        isolation.reached(f"{which}/{fmu_type}/{name}")
        status, new = inst.deserialize(data)
        odd_answers.add(cs.STATUS_NAMES[status] if 0 <= status < len(cs.STATUS_NAMES) else str(status))
        batch.check(f"{name}: status is OK or Error", status in (OK, ERROR), str(status))
        if new.value:
            inst.call("fmi2FreeFMUstate", byref(new))
    batch.check("the existing FMU state kept its content", inst.serialize(existing) == existing_bytes)
    batch.check("the instance is unchanged", inst.serialized_now() == before)
    # the kept state and the instance still work
    assert inst.call("fmi2SetFMUstate", existing) == OK
    if fmu_type == CO_SIMULATION:
        assert inst.do_step(1e-3) == OK
    else:
        assert len(inst.derivatives()) == 4
    status, good = inst.deserialize(valid)
    batch.check("the valid buffer is accepted", status == OK and good.value)
    inst.call("fmi2FreeFMUstate", byref(good))
    inst.call("fmi2FreeFMUstate", byref(existing))
    inst.free()
    batch.info[f"{which}-{'ME' if fmu_type == MODEL_EXCHANGE else 'CS'}"] = {
        "buffer bytes": len(valid), "bad buffers": len(cases), "odd well-formed buffers": sorted(odd_answers)}


def batch_deserialize(batch, interface):
    which, fmu_type, _, _ = INTERFACES[interface]
    batch.case(f"{interface}/deserialize fuzz", check_deserialize_fuzz, which, fmu_type, batch)


@pytest.mark.parametrize("interface", list(INTERFACES))
def test_deserialize_rejects_every_bad_buffer_without_crashing(interface):
    result = cs.run_child(MODULE, "batch_deserialize", interface=interface)
    print(f"{interface}: {result['info']} in {result['seconds']:.2f} s")
    cs.assert_batch(result, minimum_checks=4)


def check_cross_interface_state(direction):
    """An FMU state captured by an instance of the other interface must not move this
    instance into a state of the other state machine (the glue's own invariant: "an
    instance only ever visits the states of its own interface")."""
    lib = raw_library("plant")
    source_type, target_type = (
        (MODEL_EXCHANGE, CO_SIMULATION) if direction == "ME->CS" else (CO_SIMULATION, MODEL_EXCHANGE)
    )
    source = lib.instantiate(source_type, name=b"source")
    drive(source, "continuousTimeMode" if source_type == MODEL_EXCHANGE else "stepComplete", "plant")
    data = source.serialized_now()
    target = lib.instantiate(target_type, name=b"target")
    drive(target, "stepComplete" if target_type == CO_SIMULATION else "eventMode", "plant")
    status, state = target.deserialize(data)
    if status == ERROR:
        return  # refusing the foreign state is conformant
    status = target.call("fmi2SetFMUstate", state)
    if status == ERROR:
        return
    if target_type == CO_SIMULATION:
        # a Co-Simulation instance must still step, from the restored time
        (t,) = struct.unpack_from("<d", data, cs.parse_serialized(data)["last_successful_time_at"])
        assert target.call("fmi2DoStep", t, 1e-3, 1) == OK, (
            f"CS instance left in a Model Exchange state: {target.log.messages[-1:]}")
    else:
        # a Model Exchange instance must never accept fmi2DoStep
        t = source.time
        status = target.call("fmi2DoStep", t, 1e-3, 1)
        assert status == ERROR, "fmi2DoStep succeeded on a Model Exchange instance"
        assert target.call("fmi2EnterEventMode") == OK, f"ME instance left in a CS state: {target.log.messages[-1:]}"


def batch_cross_interface(batch):
    for direction in ("ME->CS", "CS->ME"):
        batch.case(f"plant FMU state {direction}", check_cross_interface_state, direction)


def test_fmu_state_of_the_other_interface_does_not_change_the_state_machine():
    result = cs.run_child(MODULE, "batch_cross_interface")
    cs.assert_batch(result, minimum_checks=2)


# --- leaving the error and stepFailed states --------------------------------------------------


def run_lifecycle(inst, which):
    """A complete normal run from 'instantiated'; asserts every call."""
    inst.time = 0.0
    drive(inst, "continuousTimeMode" if inst.fmu_type == MODEL_EXCHANGE else "stepComplete", which)
    if inst.fmu_type == MODEL_EXCHANGE:
        assert len(inst.derivatives()) == 4
    assert inst.call("fmi2Terminate") == OK


def check_recovery(which, fmu_type, bad_state, how):
    with instance_in(which, fmu_type) as inst:
        running = "eventMode" if fmu_type == MODEL_EXCHANGE else "stepComplete"
        drive(inst, running, which)
        saved = inst.get_fmu_state()
        t_saved = inst.time
        if bad_state == "error":
            cs.craft_machine_state(inst, "error", running)
        else:
            assert inst.set_real(u=1e308) == OK
            assert inst.call("fmi2DoStep", inst.time, 1e-3, 1) == DISCARD
            last = c_double()
            assert inst.call("fmi2GetRealStatus", cs.LAST_SUCCESSFUL_TIME, byref(last)) == OK
            assert last.value == t_saved, "lastSuccessfulTime is the start of the discarded step"
        assert inst.call("fmi2DoStep", inst.time, 1e-3, 1) == ERROR
        if how == "reset":
            assert inst.call("fmi2Reset") == OK
            run_lifecycle(inst, which)
        elif how == "setFMUstate":
            assert inst.call("fmi2SetFMUstate", saved) == OK
            inst.time = t_saved
            if fmu_type == MODEL_EXCHANGE:
                assert inst.call("fmi2NewDiscreteStates", byref(EventInfo())) == OK
                assert inst.call("fmi2EnterContinuousTimeMode") == OK
            else:
                if which == "plant":
                    assert inst.set_real(u=0.0) == OK
                assert inst.do_step(1e-3) == OK, inst.log.messages[-2:]
        else:  # terminate (stepFailed only)
            assert inst.call("fmi2Terminate") == OK
        inst.call("fmi2FreeFMUstate", byref(saved))


def batch_recovery(batch):
    for interface, (which, fmu_type, _, _) in INTERFACES.items():
        for how in ("reset", "setFMUstate"):
            batch.case(f"{interface}: error -> {how}", check_recovery, which, fmu_type, "error", how)
    for how in ("reset", "setFMUstate", "terminate"):
        batch.case(f"plant-CS: stepFailed -> {how}", check_recovery, "plant", CO_SIMULATION, "stepFailed", how)


def test_error_and_step_failed_states_can_be_left_as_the_standard_says():
    cs.assert_batch(cs.run_child(MODULE, "batch_recovery"), minimum_checks=9)


# --- the harness itself -----------------------------------------------------------------------


def batch_that_crashes(batch):
    batch.case("a harmless case", lambda: None)
    batch.case("dies of SIGSEGV", lambda: os.kill(os.getpid(), signal.SIGSEGV))
    batch.case("never reached", lambda: None)


def test_a_crash_in_the_child_fails_and_names_the_last_case():
    expected = r"crashed \(signal \d+\) after 2 cases; last case reached: dies of SIGSEGV"
    with pytest.raises(AssertionError, match=expected):
        cs.run_child(MODULE, "batch_that_crashes")


# --- FMI 3.0 (dist/fmi3/) ---------------------------------------------------------------------
# The same matrix for the FMI 3.0 front end: every FMI 3.0 function of the tables in every
# state these FMUs reach from a host, driven with fmpy's FMI 3.0 classes (the statuses read
# from fmpy's exceptions). The front end runs every call inside catch_unwind, so the cells
# run in this process.

FMI3_INTERFACES = {
    "plant-CS": ("plant", "CoSimulation", cs.FMI3_CS_STATES, cs.FMI3_CS_ALLOWED),
    "plant-ME": ("plant", "ModelExchange", cs.FMI3_ME_STATES, cs.FMI3_ME_ALLOWED),
    "controller-CS": ("controller", "CoSimulation", cs.FMI3_CS_STATES, cs.FMI3_CS_ALLOWED),
}


def fmi3_drive(inst, state):
    """Brings a fresh FMI 3.0 instance into `state` along the legal path."""
    if state == "instantiated":
        return
    inst.fmu.enterInitializationMode(startTime=0.0)
    if state == "initializationMode":
        return
    inst.fmu.exitInitializationMode()  # Step Mode (CS) or Event Mode (ME)
    if state == "continuousTimeMode":
        inst.fmu.enterContinuousTimeMode()
    elif state == "terminated":
        inst.fmu.terminate()


def fmi3_call(inst, function):
    """`function` with valid arguments; its status (fmpy raises on errors: read it back)."""
    from fmpy.fmi1 import FMICallException

    f, c = getattr(inst.fmu, function), inst.fmu.component
    input_name = "u" if "u" in inst.variables and inst.variables["u"].causality == "input" else "theta1"
    u = (ctypes.c_uint32 * 1)(*inst.vr([input_name]))  # an input
    real = (ctypes.c_double * 4)()
    out = (ctypes.c_uint32 * 1)(*inst.vr(["tau1" if input_name == "u" else "u"]))  # an output
    flag = ctypes.c_bool()
    n = ctypes.c_size_t()
    none = (ctypes.c_uint32 * 0)()
    x = (ctypes.c_double * 4)()
    calls = {
        "fmi3SetDebugLogging": lambda: f(c, True, 0, None),
        "fmi3EnterInitializationMode": lambda: f(c, False, 0.0, 0.0, False, 0.0),
        "fmi3GetFloat64": lambda: f(c, u, 1, real, 1),
        "fmi3SetFloat64": lambda: f(c, u, 1, (ctypes.c_double * 1)(0.0), 1),
        "fmi3GetFMUState": lambda: f(c, byref(c_void_p())),
        "fmi3GetDirectionalDerivative": lambda: f(c, out, 1, u, 1, (ctypes.c_double * 1)(1.0), 1, real, 1),
        "fmi3GetAdjointDerivative": lambda: f(c, out, 1, u, 1, (ctypes.c_double * 1)(1.0), 1, real, 1),
        "fmi3GetOutputDerivatives": lambda: f(c, none, 0, None, real, 0),
        "fmi3DoStep": lambda: f(c, 0.0, 1e-3, True, byref(flag), byref(flag), byref(flag), byref(c_double())),
        "fmi3UpdateDiscreteStates": lambda: f(c, *[byref(ctypes.c_bool()) for _ in range(5)], byref(c_double())),
        "fmi3CompletedIntegratorStep": lambda: f(c, True, byref(flag), byref(flag)),
        "fmi3SetTime": lambda: f(c, 0.0),
        "fmi3SetContinuousStates": lambda: f(c, (ctypes.c_double * 4)(0.0, 0.1, 0.0, 0.0), 4),
        "fmi3GetContinuousStateDerivatives": lambda: f(c, x, 4),
        "fmi3GetContinuousStates": lambda: f(c, x, 4),
        "fmi3GetNominalsOfContinuousStates": lambda: f(c, x, 4),
        "fmi3GetEventIndicators": lambda: f(c, x, 0),
        "fmi3GetNumberOfContinuousStates": lambda: f(c, byref(n)),
        "fmi3GetNumberOfEventIndicators": lambda: f(c, byref(n)),
        "fmi3GetNumberOfVariableDependencies": lambda: f(c, 0, byref(n)),
    }
    # the getters and setters of other types and the clock functions: an empty request
    empty = {"fmi3GetInt32", "fmi3GetInt64", "fmi3GetBoolean", "fmi3GetFloat32", "fmi3SetInt64",
             "fmi3SetBoolean"}
    try:
        if function in calls:
            status = calls[function]()
        elif function in empty:
            status = f(c, none, 0, None, 0)
        elif function == "fmi3GetClock":
            status = f(c, none, 0, None)
        else:
            status = f(c)  # the functions of the instance alone
    except FMICallException as e:
        return e.status
    return OK if status is None else status


def fmi3_check_cell(interface, state, function):
    which, kind, _, allowed = FMI3_INTERFACES[interface]
    import fmi3_support

    path = fmi3_support.PLANT_FMU3 if which == "plant" else fmi3_support.CONTROLLER_FMU3
    if kind == "ModelExchange" and which == "controller":
        pytest.skip("Co-Simulation only")
    inst = fmi3_support.Fmi3(path, which, interface=kind)
    try:
        fmi3_drive(inst, state)
        before = inst.fmu.serializeFMUState(inst.fmu.getFMUState())
        inst.log.clear()
        status = fmi3_call(inst, function)
        if state in allowed[function]:
            assert status == OK, f"{interface}/{state}/{function}: status {status}, log {inst.log[-2:]}"
            assert not [m for s, _, m in inst.log if s >= ERROR], inst.log
        else:
            assert status == ERROR, f"{interface}/{state}/{function}: status {status}, expected Error"
            reason = cs.FMI3_REFUSALS.get(function, "illegal call sequence")
            assert any(s == ERROR and ("illegal call sequence" in m or reason in m) for s, _, m in inst.log), (
                f"{interface}/{state}/{function}: no reason logged: {inst.log}")
            after = inst.fmu.serializeFMUState(inst.fmu.getFMUState())
            assert after == before, f"{interface}/{state}/{function}: the rejected call changed the instance"
    finally:
        inst.fmu.freeInstance()


@pytest.mark.parametrize("interface", list(FMI3_INTERFACES))
def test_every_fmi3_function_in_every_state_follows_the_fmi3_tables(interface):
    _, _, states, allowed = FMI3_INTERFACES[interface]
    cells = 0
    for state in states:
        for function in allowed:
            fmi3_check_cell(interface, state, function)
            cells += 1
    assert cells >= 100
