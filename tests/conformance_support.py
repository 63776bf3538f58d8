"""Shared helpers for test_model_exchange.py, test_directional_derivatives.py and
test_conformance_matrix.py.

- the FMUs, extracted once per content hash (the child processes of the batches reuse them);
- an independent numpy implementation of the plant physics (docs/model.md sections 3-4), written
  from docs/model.md only;
- a raw ctypes host (`RawLibrary`, `Instance`) with explicit prototypes of every fmi2
  function of both interfaces, so that any argument (NULL included) can be passed and the
  status is returned instead of raised;
- the FMI 2.0 tables of allowed calls (Model Exchange section 3.2.3, Co-Simulation 4.2.4);
- `drive()` to bring an instance into a named state, `craft_machine_state()` to reach the
  states that have no legal path from a host (see its docstring);
- `run_child()`: runs a batch of cases in a child process (`isolation.in_child`) that reports
  each case it reaches, so that a crash fails the test and names the last case reached.
"""

from __future__ import annotations

import ctypes
import hashlib
import importlib
import math
import os
import struct
import tempfile
import time
import traceback
import zipfile
import zlib
from ctypes import byref, c_double, c_int, c_size_t, c_uint, c_void_p
from functools import cache
from pathlib import Path

import numpy as np

import isolation
import reference

TESTS_DIR = Path(__file__).resolve().parent
ROOT = TESTS_DIR.parent
FMU_FILES = {
    "plant": ROOT / "dist" / "RotaryInvertedPendulum.fmu",
    "controller": ROOT / "dist" / "StateFeedbackController.fmu",
}
MODEL_IDENTIFIERS = {"plant": "RotaryInvertedPendulum", "controller": "StateFeedbackController"}

OK, WARNING, DISCARD, ERROR, FATAL, PENDING = range(6)
STATUS_NAMES = ["OK", "Warning", "Discard", "Error", "Fatal", "Pending"]
MODEL_EXCHANGE, CO_SIMULATION = 0, 1
# fmi2StatusKind
DO_STEP_STATUS, PENDING_STATUS, LAST_SUCCESSFUL_TIME, TERMINATED_KIND = range(4)

STATES = ("theta1", "theta2", "omega1", "omega2")
DERIVATIVES = ("omega1", "omega2", "alpha1", "alpha2")  # ModelStructure/Derivatives order
PLANT_OUTPUTS = ("theta1", "theta2", "omega1", "omega2", "tau1", "current", "energy")
CONTROLLER_INPUTS = ("theta1", "theta2", "omega1", "omega2", "theta1_ref")


# --- the FMUs -------------------------------------------------------------------------------


@cache
def unzipped(which: str) -> Path:
    """The FMU `which` ("plant" or "controller") extracted to a directory named by its hash.

    Extraction goes to a temporary directory that is renamed into place, so concurrent
    processes (the batches' children) never see a half-extracted FMU.
    """
    fmu = FMU_FILES[which]
    if not fmu.is_file():
        raise FileNotFoundError(f"{fmu} is missing: run ./scripts/build first")
    digest = hashlib.sha1(fmu.read_bytes()).hexdigest()[:16]
    base = Path(tempfile.gettempdir()) / f"rip-conformance-{os.getuid()}"
    target = base / f"{fmu.stem}-{digest}"
    if not (target / "modelDescription.xml").is_file():
        base.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(dir=base, prefix="extract-"))
        with zipfile.ZipFile(fmu) as archive:
            archive.extractall(staging)
        try:
            staging.rename(target)
        except OSError:  # another process won the race
            import shutil

            shutil.rmtree(staging, ignore_errors=True)
    return target


@cache
def model_description(which: str):
    from fmpy import read_model_description

    return read_model_description(str(unzipped(which)))


@cache
def value_references(which: str) -> dict:
    return {v.name: v.valueReference for v in model_description(which).modelVariables}


@cache
def variables(which: str) -> dict:
    return {v.name: v for v in model_description(which).modelVariables}


def library_path(which: str) -> Path:
    return next(Path(unzipped(which), "binaries").glob(f"*/{MODEL_IDENTIFIERS[which]}.*"))


# --- independent physics (docs/model.md sections 2-4) --------------------------------------------------

# The physics (docs/model.md section 3) of the test suite's one oracle (tests/reference.py), in the
# (x, u, p) call shape used here.
from reference import TABLE2, energy, linearization, mass_matrix, params  # noqa: E402


def current(x, u: float, p: dict) -> float:
    return reference.current(x[2], u, p)


def torque(x, u: float, p: dict) -> float:
    return reference.torque(x[2], u, p)


def rhs(x, u: float, p: dict) -> np.ndarray:
    """dx/dt of docs/model.md section 3."""
    return reference.rhs(0.0, [float(v) for v in x], u, p)


def rhs_magnitude(x, u: float, p: dict) -> np.ndarray:
    """rhs() evaluated with the absolute value of every term: the size of what is summed,
    so that |computed - exact| <= (a few eps) * rhs_magnitude whatever cancels."""
    _, theta2, omega1, omega2 = (abs(float(v)) for v in x)
    s, c = abs(math.sin(x[1])), abs(math.cos(x[1]))
    m2, l1, c2 = p["m2"], p["l1"], p["c2"]
    (m11, m12), (_, m22) = np.abs(mass_matrix(x[1], p))
    r1 = (
        p["Kt"] * (abs(u) + p["Kb"] * omega1) / p["Rm"]
        + p["b1"] * omega1
        + 2 * m2 * c2**2 * s * c * omega1 * omega2
        + m2 * l1 * c2 * s * omega2**2
    )
    r2 = m2 * c2**2 * s * c * omega1**2 + m2 * p["g"] * c2 * s + p["b2"] * omega2
    d = m11 * m22 - m12**2
    return np.array([omega1, omega2, (m22 * r1 + m12 * r2) / d, (m12 * r1 + m11 * r2) / d])


def energy_gradient(x, p: dict) -> np.ndarray:
    """dE/d[theta1, theta2, omega1, omega2], differentiated by hand from E = T + V."""
    _, theta2, w1, w2 = (float(v) for v in x)
    s, c = math.sin(theta2), math.cos(theta2)
    m2, l1, c2, g = p["m2"], p["l1"], p["c2"], p["g"]
    m = mass_matrix(theta2, p)
    # dM11/dtheta2 = 2 m2 c2^2 s c, dM12/dtheta2 = -m2 l1 c2 s
    d_theta2 = m2 * c2**2 * s * c * w1 * w1 - m2 * l1 * c2 * s * w1 * w2 - m2 * g * c2 * s
    return np.array([0.0, d_theta2, m[0, 0] * w1 + m[0, 1] * w2, m[1, 0] * w1 + m[1, 1] * w2])


def plant_outputs(x, u: float, p: dict) -> dict:
    """The plant's outputs and derivative variables as functions of (x, u)."""
    dx = rhs(x, u, p)
    return {
        "theta1": float(x[0]),
        "theta2": float(x[1]),
        "omega1": float(x[2]),
        "omega2": float(x[3]),
        "tau1": torque(x, u, p),
        "current": current(x, u, p),
        "energy": energy(x, p),
        "alpha1": float(dx[2]),
        "alpha2": float(dx[3]),
    }


def central_difference(f, z0, seed, h):
    """(f(z0 + h seed) - f(z0 - h seed)) / 2h for a vector-valued f."""
    z0, seed = np.asarray(z0, dtype=float), np.asarray(seed, dtype=float)
    return (np.asarray(f(z0 + h * seed)) - np.asarray(f(z0 - h * seed))) / (2 * h)


def rel_err(actual, expected, scale=None) -> float:
    """max |actual - expected| / max(|expected|, scale, tiny), elementwise scale allowed."""
    actual, expected = np.asarray(actual, dtype=float), np.asarray(expected, dtype=float)
    denominator = np.abs(expected) if scale is None else np.maximum(np.abs(expected), scale)
    return float(np.max(np.abs(actual - expected) / np.maximum(denominator, 1e-300)))


# --- raw ctypes host --------------------------------------------------------------------------

# fmpy's own structs, so that a LogRecorder's callbacks also serve fmpy's FMU2Slave/FMU2Model
from fmpy.fmi2 import fmi2CallbackFunctions as CallbackFunctions  # noqa: E402
from fmpy.fmi2 import fmi2EventInfo as EventInfo  # noqa: E402

from fmi_raw import LogRecorder  # noqa: E402  (the suite's one recorder of an FMU's log)


# The fmi2 prototypes, one table for the suite (tests/fmi_raw.py).
from fmi_raw import CS_FUNCTIONS, COMMON_FUNCTIONS, ME_FUNCTIONS, PROTOTYPES  # noqa: E402,F401


def vrs(*values):
    return (c_uint * len(values))(*values)


def reals(*values):
    return (c_double * len(values))(*values)


def ints(*values):
    return (c_int * len(values))(*values)


@cache
def raw_library(which: str) -> "RawLibrary":
    return RawLibrary(which)


class RawLibrary:
    """The FMU's shared library through our own ctypes handle, every prototype explicit.

    (fmpy sets argtypes on its own CDLL object; a second CDLL of the same file shares
    the loaded library, so instances created by fmpy are valid here too.)
    """

    def __init__(self, which: str):
        self.which = which
        self.dll = ctypes.CDLL(str(library_path(which)))
        self.functions = {}
        for name, (restype, argtypes) in PROTOTYPES.items():
            f = getattr(self.dll, name)
            f.restype, f.argtypes = restype, argtypes
            self.functions[name] = f
        self.md = model_description(which)
        self.vr = value_references(which)

    def __getattr__(self, name):
        if name.startswith("fmi2"):
            return self.functions[name]
        raise AttributeError(name)

    def instantiate(self, fmu_type=CO_SIMULATION, name=b"instance", logging_on=False, guid=None):
        return Instance(self, fmu_type, name, logging_on, guid)


class Instance:
    """One instance created through fmi2Instantiate, with its log and host-side time."""

    def __init__(self, lib: RawLibrary, fmu_type, name, logging_on, guid):
        self.lib = lib
        self.fmu_type = fmu_type
        self.log = LogRecorder()
        self.vr = lib.vr
        self.time = 0.0
        resources = (unzipped(lib.which) / "resources").as_uri().encode()
        self.c = lib.fmi2Instantiate(
            name,
            fmu_type,
            (guid or lib.md.guid).encode(),
            resources,
            byref(self.log.callbacks),
            0,
            int(logging_on),
        )
        if not self.c:
            raise RuntimeError(f"fmi2Instantiate returned NULL: {self.log.messages}")

    # plain calls: the component is prepended, the status returned
    def call(self, function, *args):
        return self.lib.functions[function](self.c, *args)

    def free(self):
        if self.c:
            self.lib.fmi2FreeInstance(self.c)
            self.c = None

    # conveniences
    def get_real(self, *names):
        out = (c_double * len(names))()
        status = self.call("fmi2GetReal", vrs(*(self.vr[n] for n in names)), len(names), out)
        assert status == OK, (status, names, self.log.messages[-3:])
        return list(out)

    def set_real(self, **values):
        names = list(values)
        status = self.call(
            "fmi2SetReal",
            vrs(*(self.vr[n] for n in names)),
            len(names),
            reals(*(float(values[n]) for n in names)),
        )
        return status

    def set_boolean(self, **values):
        names = list(values)
        flags = ints(*(int(bool(values[n])) for n in names))
        return self.call("fmi2SetBoolean", vrs(*(self.vr[n] for n in names)), len(names), flags)

    def setup(self, start=0.0, stop=None):
        return self.call("fmi2SetupExperiment", 0, 0.0, start, int(stop is not None), stop or 0.0)

    def do_step(self, h):
        status = self.call("fmi2DoStep", self.time, h, 1)
        if status == OK:
            self.time += h
        return status

    def states(self):
        x = (c_double * 4)()
        status = self.call("fmi2GetContinuousStates", x, 4)
        assert status == OK, self.log.messages[-3:]
        return list(x)

    def set_states(self, x):
        return self.call("fmi2SetContinuousStates", reals(*x), len(x))

    def derivatives(self):
        dx = (c_double * 4)()
        status = self.call("fmi2GetDerivatives", dx, 4)
        assert status == OK, self.log.messages[-3:]
        return list(dx)

    def directional(self, unknowns, knowns, seed):
        """(status, dvUnknown) of fmi2GetDirectionalDerivative, names or value references."""
        uk = [self.vr[n] if isinstance(n, str) else n for n in unknowns]
        kn = [self.vr[n] if isinstance(n, str) else n for n in knowns]
        out = (c_double * max(len(uk), 1))(*([math.nan] * max(len(uk), 1)))
        status = self.call(
            "fmi2GetDirectionalDerivative", vrs(*uk), len(uk), vrs(*kn), len(kn), reals(*seed), out
        )
        return status, list(out)[: len(uk)]

    def get_fmu_state(self):
        state = c_void_p()
        status = self.call("fmi2GetFMUstate", byref(state))
        assert status == OK and state.value, self.log.messages[-3:]
        return state

    def serialize(self, state) -> bytes:
        size = c_size_t()
        assert self.call("fmi2SerializedFMUstateSize", state, byref(size)) == OK
        buffer = ctypes.create_string_buffer(size.value)
        assert self.call("fmi2SerializeFMUstate", state, buffer, size.value) == OK
        return buffer.raw

    def serialized_now(self) -> bytes:
        """The serialized FMU state of the instance as it is now (to compare bit for bit)."""
        state = self.get_fmu_state()
        try:
            return self.serialize(state)
        finally:
            self.call("fmi2FreeFMUstate", byref(state))

    def deserialize(self, data: bytes, into=None):
        """(status, state) of fmi2DeSerializeFMUstate on a copy of `data`."""
        buffer = ctypes.create_string_buffer(data, max(len(data), 1))
        state = into if into is not None else c_void_p()
        status = self.call("fmi2DeSerializeFMUstate", buffer, len(data), byref(state))
        return status, state

    def error_logged(self, text=""):
        return [m for m in self.log.messages if m[0] == ERROR and text.lower() in m[2].lower()]


# --- driving instances into the states of the FMI 2.0 state machines -------------------------

CS_STATES = ("instantiated", "initializationMode", "stepComplete", "stepFailed", "terminated", "error")
ME_STATES = ("instantiated", "initializationMode", "eventMode", "continuousTimeMode", "terminated", "error")

# A serialized FMU state (fmu-core/src/snapshot.rs) is postcard-encoded serde data:
# header (magic, format version, instantiation token), body (interface, machine state,
# clock = start, elapsed as two f64, last successful time, ...), then the CRC-32 of everything before it. postcard writes an enum variant as
# the varint of its index, integers as varints, f64 as 8 little-endian bytes, a string or
# sequence as a varint length and its elements. These are the variant indices of the
# core's MachineState, in declaration order.
MACHINE_CODES = {
    "instantiated": 0,
    "initializationMode": 1,
    "stepComplete": 2,
    "stepFailed": 3,
    "terminated": 4,
    "error": 5,
    "eventMode": 6,
    "continuousTimeMode": 7,
}
MAGIC = b"FMUCORE\0"
FORMAT_VERSION = 2


class CraftingUnsupported(Exception):
    """The serialized-state layout is not the one craft_machine_state() knows."""


def varint(data: bytes, at: int):
    """(value, offset after it) of the postcard varint at `at`."""
    value, shift = 0, 0
    while True:
        byte = data[at]
        value |= (byte & 0x7F) << shift
        at += 1
        if not byte & 0x80:
            return value, at
        shift += 7


def encode_varint(value: int) -> bytes:
    out = bytearray()
    while True:
        byte = value & 0x7F
        value >>= 7
        if value:
            out.append(byte | 0x80)
        else:
            out.append(byte)
            return bytes(out)


def with_checksum(content: bytes) -> bytes:
    return content + struct.pack("<I", zlib.crc32(content))


def parse_serialized(data: bytes) -> dict:
    """Offsets of the fields a test patches in a serialized state, checking its layout:
    token_len_at, machine_at, time_at (the clock's start time, then the elapsed time as two
    f64), last_successful_time_at, values_len_at, content_end."""
    if len(data) < 16 or data[:8] != MAGIC:
        raise CraftingUnsupported("unknown magic")
    if struct.unpack_from("<I", data, len(data) - 4)[0] != zlib.crc32(data[:-4]):
        raise CraftingUnsupported("checksum is not the CRC-32 of the content")
    version, at = varint(data, 8)
    if version != FORMAT_VERSION:
        raise CraftingUnsupported(f"format version {version}")
    token_len_at = at
    token_len, at = varint(data, at)
    at += token_len
    _interface, machine_at = varint(data, at)
    _machine, time_at = varint(data, machine_at)
    last_successful_time_at = time_at + 24  # after the clock: start, elapsed hi and lo
    at = last_successful_time_at + 8
    for _ in ("tolerance",):
        at += 1 + 8 * data[at]  # Option<f64>: tag, then the value if Some
    at += 8  # start time
    at += 1 + 8 * data[at]  # stop time
    at += 2  # dirty, terminated
    return {"token_len_at": token_len_at, "machine_at": machine_at, "time_at": time_at,
            "last_successful_time_at": last_successful_time_at, "values_len_at": at, "content_end": len(data) - 4}


def patch_bytes(data: bytes, at: int, new: bytes, old_len: int | None = None) -> bytes:
    """`data` with the `old_len` bytes at `at` (default: len(new)) replaced and the
    checksum recomputed."""
    old_len = len(new) if old_len is None else old_len
    content = data[:-4]
    return with_checksum(content[:at] + new + content[at + old_len:])


def patch_machine(data: bytes, code: int) -> bytes:
    at = parse_serialized(data)["machine_at"]
    return patch_bytes(data, at, encode_varint(code), 1)


def patch_f64(data: bytes, at: int, value: float) -> bytes:
    return patch_bytes(data, at, struct.pack("<d", value))


def craft_machine_state(inst: Instance, state_name: str, current: str):
    """Moves `inst` (now in `current`) into `state_name` through a serialized FMU state.

    The glue enters its error state only when it catches a panic, and the controller
    never discards a step, so no sequence of legal calls reaches them; a host can still
    restore an FMU state that was captured in such a state. The state is serialized,
    its machine state (checked to hold the code of `current`) replaced, the
    checksum recomputed, and the result deserialized and set with fmi2SetFMUstate.
    """
    state = inst.get_fmu_state()
    data = inst.serialize(state)
    inst.call("fmi2FreeFMUstate", byref(state))
    code, _ = varint(data, parse_serialized(data)["machine_at"])
    if code != MACHINE_CODES[current]:
        raise CraftingUnsupported(f"the machine state is {code}, not the code of {current}")
    status, new = inst.deserialize(patch_machine(data, MACHINE_CODES[state_name]))
    assert status == OK, inst.log.messages[-3:]
    assert inst.call("fmi2SetFMUstate", new) == OK
    assert inst.call("fmi2FreeFMUstate", byref(new)) == OK


def plant_me_state():
    return [0.05, 0.3, -0.4, 1.2]


def drive(inst: Instance, state: str, which: str):
    """Brings a fresh instance into `state` by legal calls (crafting only for 'error' and
    the controller's 'stepFailed'); asserts every call on the way."""
    assert state in (CS_STATES if inst.fmu_type == CO_SIMULATION else ME_STATES), state

    def ok(status, what):
        assert status == OK, f"{what}: status {status}, log {inst.log.messages[-3:]}"

    if state == "instantiated":
        return
    ok(inst.setup(0.0), "setupExperiment")
    ok(inst.call("fmi2EnterInitializationMode"), "enterInitializationMode")
    if state == "initializationMode":
        return
    ok(inst.call("fmi2ExitInitializationMode"), "exitInitializationMode")
    if inst.fmu_type == CO_SIMULATION:
        for _ in range(3):
            ok(inst.do_step(1e-3), "doStep")
        if state == "stepComplete":
            return
        if state == "stepFailed":
            if which == "plant":
                # an input so large that the derivatives overflow: the solver discards the step
                ok(inst.set_real(u=1e308), "setReal u")
                status = inst.call("fmi2DoStep", inst.time, 1e-3, 1)
                assert status == DISCARD, (status, inst.log.messages[-3:])
            else:
                craft_machine_state(inst, "stepFailed", "stepComplete")
            return
        if state == "error":
            craft_machine_state(inst, "error", "stepComplete")
            return
        ok(inst.call("fmi2Terminate"), "terminate")
        return
    # Model Exchange
    if state == "eventMode":
        return
    if state == "error":
        craft_machine_state(inst, "error", "eventMode")
        return
    info = EventInfo()
    ok(inst.call("fmi2NewDiscreteStates", byref(info)), "newDiscreteStates")
    ok(inst.call("fmi2EnterContinuousTimeMode"), "enterContinuousTimeMode")
    ok(inst.call("fmi2SetTime", 0.01), "setTime")
    ok(inst.set_states(plant_me_state()), "setContinuousStates")
    if state == "continuousTimeMode":
        return
    ok(inst.call("fmi2Terminate"), "terminate")


# --- FMI 2.0 tables of allowed calls -----------------------------------------------------------
#
# Transcribed from the FMI 2.0 standard (2.0.x documents), section 3.2.3 "State Machine of
# Calling Sequence" (Model Exchange) and section 4.2.4 (Co-Simulation), and cross-checked
# against the MASK_* defines of the Modelica Association's Reference FMUs
# (src/fmi2Functions.c), which encode the same tables. States that no host can reach with
# these FMUs (stepInProgress, stepCanceled: doStep is synchronous; fatal) are omitted.

_ALL_CS = set(CS_STATES)
_ALL_ME = set(ME_STATES)
_CS_GET = {"initializationMode", "stepComplete", "stepFailed", "terminated", "error"}
_ME_GET = {"initializationMode", "eventMode", "continuousTimeMode", "terminated", "error"}
# functions that the tables treat alike
_GETTERS = ("fmi2GetReal", "fmi2GetInteger", "fmi2GetBoolean", "fmi2GetString")
_DISCRETE_SETTERS = ("fmi2SetInteger", "fmi2SetBoolean", "fmi2SetString")
_FMU_STATE_FUNCTIONS = ("fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate", "fmi2SerializedFMUstateSize",
                        "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate")

CS_ALLOWED = {
    "fmi2GetTypesPlatform": _ALL_CS,
    "fmi2GetVersion": _ALL_CS,
    "fmi2SetDebugLogging": _ALL_CS,
    "fmi2FreeInstance": _ALL_CS,
    "fmi2SetupExperiment": {"instantiated"},
    "fmi2EnterInitializationMode": {"instantiated"},
    "fmi2ExitInitializationMode": {"initializationMode"},
    "fmi2Terminate": {"stepComplete", "stepFailed"},
    "fmi2Reset": _ALL_CS,
    **dict.fromkeys(_GETTERS, _CS_GET),
    "fmi2SetReal": {"instantiated", "initializationMode", "stepComplete"},
    **dict.fromkeys(_DISCRETE_SETTERS, {"instantiated", "initializationMode", "stepComplete"}),
    **dict.fromkeys(_FMU_STATE_FUNCTIONS, _ALL_CS),
    "fmi2GetDirectionalDerivative": _CS_GET,
    "fmi2SetRealInputDerivatives": {"instantiated", "initializationMode", "stepComplete"},
    "fmi2GetRealOutputDerivatives": {"stepComplete", "stepFailed", "terminated", "error"},
    "fmi2DoStep": {"stepComplete"},
    "fmi2CancelStep": set(),  # stepInProgress only
    "fmi2GetStatus": {"stepComplete", "stepFailed", "terminated"},
    "fmi2GetRealStatus": {"stepComplete", "stepFailed", "terminated"},
    "fmi2GetIntegerStatus": {"stepComplete", "stepFailed", "terminated"},
    "fmi2GetBooleanStatus": {"stepComplete", "stepFailed", "terminated"},
    "fmi2GetStringStatus": {"stepComplete", "stepFailed", "terminated"},
}
# the functions of Model Exchange do not belong to a Co-Simulation instance
CS_ALLOWED.update({f: set() for f in ME_FUNCTIONS})

ME_ALLOWED = {
    "fmi2GetTypesPlatform": _ALL_ME,
    "fmi2GetVersion": _ALL_ME,
    "fmi2SetDebugLogging": _ALL_ME,
    "fmi2FreeInstance": _ALL_ME,
    "fmi2SetupExperiment": {"instantiated"},
    "fmi2EnterInitializationMode": {"instantiated"},
    "fmi2ExitInitializationMode": {"initializationMode"},
    "fmi2Terminate": {"eventMode", "continuousTimeMode"},
    "fmi2Reset": _ALL_ME,
    **dict.fromkeys(_GETTERS, _ME_GET),
    # footnote 5: in continuous-time mode only for continuous inputs, which are Real
    "fmi2SetReal": {"instantiated", "initializationMode", "eventMode", "continuousTimeMode"},
    **dict.fromkeys(_DISCRETE_SETTERS, {"instantiated", "initializationMode", "eventMode"}),
    **dict.fromkeys(_FMU_STATE_FUNCTIONS, _ALL_ME),
    "fmi2GetDirectionalDerivative": _ME_GET,
    "fmi2EnterEventMode": {"eventMode", "continuousTimeMode"},
    "fmi2NewDiscreteStates": {"eventMode"},
    "fmi2EnterContinuousTimeMode": {"eventMode"},
    "fmi2CompletedIntegratorStep": {"continuousTimeMode"},
    "fmi2SetTime": {"eventMode", "continuousTimeMode"},
    "fmi2SetContinuousStates": {"continuousTimeMode"},
    "fmi2GetEventIndicators": _ME_GET,
    "fmi2GetContinuousStates": _ME_GET,
    "fmi2GetDerivatives": {"eventMode", "continuousTimeMode", "terminated", "error"},
    "fmi2GetNominalsOfContinuousStates": {
        "instantiated",
        "eventMode",
        "continuousTimeMode",
        "terminated",
        "error",
    },
}
# the functions of Co-Simulation do not belong to a Model Exchange instance
ME_ALLOWED.update({f: set() for f in CS_FUNCTIONS})
assert set(CS_ALLOWED) == set(PROTOTYPES) - {"fmi2Instantiate"} == set(ME_ALLOWED)

# Allowed calls whose answer is not fmi2OK by the standard's own rules: fmi2GetStatus
# (fmi2DoStepStatus only after fmi2Pending), fmi2GetIntegerStatus (no Integer status kind
# exists), fmi2GetStringStatus (fmi2PendingStatus only while a step is pending): "fmi2Discard
# if the slave is not able to return the required status information".
ALLOWED_RESULT = {
    "fmi2GetStatus": {OK, DISCARD},
    "fmi2GetIntegerStatus": {OK, DISCARD},
    "fmi2GetStringStatus": {OK, DISCARD},
}

INTERFACES = {
    "plant-CS": ("plant", CO_SIMULATION, CS_STATES, CS_ALLOWED),
    "plant-ME": ("plant", MODEL_EXCHANGE, ME_STATES, ME_ALLOWED),
    "controller-CS": ("controller", CO_SIMULATION, CS_STATES, CS_ALLOWED),
}


# --- running batches of cases in a child process ----------------------------------------------


class Batch:
    """Used in a child: announces each case before running it, collects failures.

    A failure inside one case is recorded and the batch goes on; a crash of the process
    leaves the last announced case in the parent's view (isolation.reached).
    """

    def __init__(self):
        self.failures = []
        self.count = 0
        self.info = {}

    def case(self, name, body, *args):
        self.count += 1
        isolation.reached(name)
        try:
            body(*args)
        except Exception as e:  # noqa: BLE001 - collect everything, the parent reports
            detail = "".join(traceback.format_exception_only(type(e), e)).strip()
            self.failures.append(f"{name}: {detail}")

    def check(self, name, condition, detail=""):
        """Records a failure if `condition` is false (without running a body)."""
        self.count += 1
        if not condition:
            self.failures.append(f"{name}: {detail}")

    def summary(self):
        return {"failures": self.failures, "count": self.count, "info": self.info}


def _run_batch(module, function, kwargs):
    """In the child: `module.function(batch, **kwargs)`, and the batch's summary."""
    batch = Batch()
    getattr(importlib.import_module(module), function)(batch, **kwargs)
    return batch.summary()


def run_child(module: str, function: str, timeout: float = 120.0, **kwargs) -> dict:
    """Runs `module.function(batch, **kwargs)` in a child process (isolation.in_child);
    returns the batch's summary with the wall seconds it took.

    Raises AssertionError naming the last case reached if the child crashed, hung or
    did not finish its batch.
    """
    started = time.monotonic()
    result = isolation.in_child(_run_batch, module, function, kwargs, timeout=timeout)
    result["seconds"] = time.monotonic() - started
    return result


def assert_batch(result: dict, minimum_checks: int = 1):
    failures = result["failures"]
    assert result["count"] >= minimum_checks, f"only {result['count']} checks ran"
    assert not failures, f"{len(failures)} of {result['count']} checks failed:\n" + "\n".join(failures[:60])


# --- FMI 3.0 (dist/fmi3/) ------------------------------------------------------------------
# The FMI 3.0 tables of allowed calls (section 2.3's "Allowed Function Calls" of each state,
# and sections 3.2 and 4.2), for the states these FMUs reach from a host: fmi3Get{VariableType}
# is not among Instantiated's calls (nothing is computed yet), fmi3Set{VariableType} not among
# Terminated's (only the final values are retrieved there). Step Mode is
# Co-Simulation's running state (hasEventMode = false), Configuration, Clock Activation and
# Intermediate Update Mode are never entered (no structural parameters, no clocks, no
# intermediate updates). The test drives the FMUs with fmpy's FMI 3.0 classes.

FMI3_CS_STATES = ("instantiated", "initializationMode", "stepMode", "terminated")
FMI3_ME_STATES = ("instantiated", "initializationMode", "eventMode", "continuousTimeMode", "terminated")
_CS3 = set(FMI3_CS_STATES)
_ME3 = set(FMI3_ME_STATES)
_CS3_GET = _CS3 - {"instantiated"}
_ME3_GET = _ME3 - {"instantiated"}
_CS3_SET = _CS3 - {"terminated"}
_ME3_SET = _ME3 - {"terminated"}

FMI3_CS_ALLOWED = {
    "fmi3SetDebugLogging": _CS3,
    "fmi3EnterInitializationMode": {"instantiated"},
    "fmi3ExitInitializationMode": {"initializationMode"},
    "fmi3Terminate": {"stepMode"},
    "fmi3Reset": _CS3,
    "fmi3GetFloat64": _CS3_GET,
    "fmi3GetInt32": _CS3_GET,
    "fmi3GetInt64": _CS3_GET,
    "fmi3GetBoolean": _CS3_GET,
    "fmi3GetFloat32": _CS3_GET,
    "fmi3SetFloat64": _CS3_SET,
    "fmi3SetInt64": _CS3_SET,
    "fmi3SetBoolean": _CS3_SET,
    "fmi3GetFMUState": _CS3,
    "fmi3GetDirectionalDerivative": {"initializationMode", "stepMode", "terminated"},
    "fmi3GetAdjointDerivative": {"initializationMode", "stepMode", "terminated"},
    "fmi3GetClock": _CS3,
    "fmi3GetOutputDerivatives": {"stepMode", "terminated"},
    "fmi3DoStep": {"stepMode"},
    # never: no event mode in Co-Simulation, Model Exchange functions, refused capabilities
    "fmi3EnterEventMode": set(),
    "fmi3EnterStepMode": set(),
    "fmi3UpdateDiscreteStates": set(),
    "fmi3EnterContinuousTimeMode": set(),
    "fmi3GetNumberOfContinuousStates": set(),
    "fmi3EnterConfigurationMode": set(),
    "fmi3ExitConfigurationMode": set(),
    "fmi3EvaluateDiscreteStates": set(),
    "fmi3GetNumberOfVariableDependencies": set(),
}

FMI3_ME_ALLOWED = {
    "fmi3SetDebugLogging": _ME3,
    "fmi3EnterInitializationMode": {"instantiated"},
    "fmi3ExitInitializationMode": {"initializationMode"},
    "fmi3EnterEventMode": {"continuousTimeMode"},
    "fmi3Terminate": {"eventMode", "continuousTimeMode"},
    "fmi3Reset": _ME3,
    "fmi3GetFloat64": _ME3_GET,
    "fmi3GetInt32": _ME3_GET,
    "fmi3GetInt64": _ME3_GET,
    "fmi3GetBoolean": _ME3_GET,
    "fmi3GetFloat32": _ME3_GET,
    "fmi3SetFloat64": _ME3_SET,
    # discrete types: not in Continuous-Time Mode
    "fmi3SetInt64": _ME3_SET - {"continuousTimeMode"},
    "fmi3SetBoolean": _ME3_SET - {"continuousTimeMode"},
    "fmi3GetFMUState": _ME3,
    "fmi3GetDirectionalDerivative": {"initializationMode", "eventMode", "continuousTimeMode", "terminated"},
    "fmi3GetAdjointDerivative": {"initializationMode", "eventMode", "continuousTimeMode", "terminated"},
    "fmi3GetClock": _ME3,
    "fmi3UpdateDiscreteStates": {"eventMode"},
    "fmi3EnterContinuousTimeMode": {"eventMode"},
    "fmi3CompletedIntegratorStep": {"continuousTimeMode"},
    "fmi3SetTime": {"eventMode", "continuousTimeMode"},
    "fmi3SetContinuousStates": {"continuousTimeMode"},
    "fmi3GetContinuousStateDerivatives": {"initializationMode", "eventMode", "continuousTimeMode", "terminated"},
    "fmi3GetContinuousStates": {"initializationMode", "eventMode", "continuousTimeMode", "terminated"},
    "fmi3GetNominalsOfContinuousStates": {"initializationMode", "eventMode", "continuousTimeMode", "terminated"},
    "fmi3GetEventIndicators": {"initializationMode", "eventMode", "continuousTimeMode", "terminated"},
    "fmi3GetNumberOfContinuousStates": _ME3,
    "fmi3GetNumberOfEventIndicators": _ME3,
    # never: Co-Simulation functions, refused capabilities
    "fmi3DoStep": set(),
    "fmi3EnterStepMode": set(),
    "fmi3GetOutputDerivatives": set(),
    "fmi3EnterConfigurationMode": set(),
    "fmi3ExitConfigurationMode": set(),
    "fmi3EvaluateDiscreteStates": set(),
    "fmi3GetNumberOfVariableDependencies": set(),
}
# what a refused capability logs instead of "illegal call sequence", where the state allows the call
FMI3_REFUSALS = {
    "fmi3EnterEventMode": "hasEventMode = false",
    "fmi3EnterConfigurationMode": "no structural parameters",
    "fmi3EvaluateDiscreteStates": "providesEvaluateDiscreteStates = false",
    "fmi3GetNumberOfVariableDependencies": "providesPerElementDependencies = false",
}
