"""Helpers to drive the plant FMU from the tests.

- `LogRecorder`: an fmi2CallbackFunctions whose logger records every message;
- `Plant`: one FMU2Slave instance with name-based access and its recorder;
- `RawApi`: ctypes prototypes of every fmi2 function, for the calls fmpy cannot
  make (NULL pointers, other fmuTypes);
- `isolated`: runs a test body in a fresh Python process, so that a crash of
  the FMU (segfault, abort) fails that test instead of killing pytest.
"""

import ctypes
import functools
import importlib
import inspect
import os
from ctypes import POINTER, c_char_p, c_double, c_int, c_size_t, c_uint, c_void_p
from pathlib import Path

import numpy as np
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2EventInfo

import fmpy_logger_proxy
import isolation
from rip import fmpy_master

OK, WARNING, DISCARD, ERROR, FATAL = range(5)
# fmi2StatusKind
LAST_SUCCESSFUL_TIME, TERMINATED = 2, 3
MODEL_EXCHANGE, CO_SIMULATION = 0, 1

TESTS_DIR = Path(__file__).resolve().parent
FMU_PATH = TESTS_DIR.parent / "dist" / "RotaryInvertedPendulum.fmu"
MODEL_IDENTIFIER = "RotaryInvertedPendulum"
# The extracted FMU's directory, handed to isolated child processes.
DIR_ENV = "PLANT_FMU_DIR"

STATES = ("theta1", "theta2", "omega1", "omega2")
OUTPUTS = STATES + ("tau1", "current", "energy")


def extracted(path):
    """(unzip directory, model description) of the FMU at `path`: extracted once per process
    (again if the file changed) and removed at exit (a child of isolation.in_child extracts into
    a folder its parent removes): the suite's one way to unpack an FMU."""
    fmu = fmpy_master.load(path)
    return fmu.unzipdir, fmu.model_description


@functools.cache
def model_description(unzipdir):
    return read_model_description(str(unzipdir))


def library_path(unzipdir):
    return next(Path(unzipdir, "binaries").glob(f"*/{MODEL_IDENTIFIER}.*"))


class LogRecorder:
    """Callbacks for fmi2Instantiate whose logger appends (status, category, message).

    With printf=True the messages first go through fmpy's native proxy, which
    formats them with vsnprintf like a C host would; otherwise the raw strings
    the FMU passed are recorded.
    """

    def __init__(self, printf=False):
        self.messages = []
        self.callbacks = fmi2CallbackFunctions()
        # memory functions stay NULL: the FMU declares canNotUseMemoryManagementFunctions
        if printf:
            # Through the proxy's one process-wide logger (see fmpy_logger_proxy); the
            # recorder stays routed for the process (a few tests use it).
            fmpy_logger_proxy.route(self.callbacks, self._log)
        else:
            self.callbacks.logger = fmi2CallbackLoggerTYPE(self._log)

    def _log(self, env, instance, status, category, message):
        self.messages.append(
            (status, (category or b"").decode(errors="replace"), (message or b"").decode(errors="replace"))
        )

    def find(self, text, status=None):
        """Messages containing `text` (case-insensitive), optionally with that status."""
        return [
            m
            for m in self.messages
            if text.lower() in m[2].lower() and (status is None or m[0] == status)
        ]

    def expect(self, text, status=ERROR):
        """Asserts that a message with `text` and `status` was logged; returns the first."""
        found = self.find(text, status)
        assert found, f"no message with {text!r} and status {status}; got {self.messages}"
        return found[0]

    def clear(self):
        self.messages.clear()


def status_of(function, *args):
    """The fmi2Status of an fmpy call (fmpy raises on Discard and worse)."""
    try:
        function(*args)
    except FMICallException as e:
        return e.status
    return OK


class Plant:
    """One plant instance (fmpy FMU2Slave), addressed by variable names."""

    def __init__(self, unzipdir=None, name="plant", logging_on=False, printf=False, guid=None):
        self.unzipdir = str(unzipdir or os.environ[DIR_ENV])
        self.md = model_description(self.unzipdir)
        self.variables = {v.name: v for v in self.md.modelVariables}
        self.vr = {n: v.valueReference for n, v in self.variables.items()}
        self.log = LogRecorder(printf)
        self.fmu = FMU2Slave(
            guid=guid or self.md.guid,
            unzipDirectory=self.unzipdir,
            modelIdentifier=MODEL_IDENTIFIER,
            instanceName=name,
        )
        self.fmu.instantiate(callbacks=self.log.callbacks, loggingOn=logging_on)
        self.time = 0.0

    @property
    def component(self):
        return self.fmu.component

    def set(self, **values):
        for name, value in values.items():
            if self.variables[name].type == "Boolean":
                self.fmu.setBoolean([self.vr[name]], [bool(value)])
            elif self.variables[name].type == "Integer":
                self.fmu.setInteger([self.vr[name]], [int(value)])
            else:
                self.fmu.setReal([self.vr[name]], [float(value)])

    def get(self, *names):
        return self.fmu.getReal([self.vr[n] for n in names])

    def get1(self, name):
        if self.variables[name].type == "Boolean":
            return self.fmu.getBoolean([self.vr[name]])[0]
        if self.variables[name].type == "Integer":
            return self.fmu.getInteger([self.vr[name]])[0]
        return self.get(name)[0]

    def real_names(self):
        return [n for n, v in self.variables.items() if v.type == "Real"]

    def snapshot(self):
        """Every Real value, in value-reference order (for exact comparisons)."""
        return self.get(*self.real_names())

    def initialize(self, start_time=0.0, stop_time=None, u=0.0, **params):
        """setupExperiment, set parameters and u in initialization mode, exit."""
        self.fmu.setupExperiment(startTime=start_time, stopTime=stop_time)
        self.fmu.enterInitializationMode()
        self.set(u=u, **params)
        self.fmu.exitInitializationMode()
        self.time = start_time
        return self

    def step(self, h):
        self.fmu.doStep(self.time, h)
        self.time += h

    def outputs(self, names=OUTPUTS):
        return np.array(self.get(*names))

    def run(self, steps, names=OUTPUTS, inputs=None):
        """Steps through `steps` (sizes); returns the times and outputs, start point included.

        `inputs`, if given, holds the value of u to set before each step.
        """
        times, rows = [self.time], [self.outputs(names)]
        for i, h in enumerate(steps):
            if inputs is not None:
                self.set(u=inputs[i])
            self.step(h)
            times.append(self.time)
            rows.append(self.outputs(names))
        return np.array(times), np.array(rows)

    def status(self, method, *args):
        return status_of(getattr(self.fmu, method), *args)

    def free(self):
        if self.fmu.component is not None:
            self.fmu.freeInstance()
            self.fmu.component = None


# The fmi2 function prototypes (fmi2FunctionTypes.h) in the standard's order, common, Model
# Exchange, Co-Simulation, with every pointer a ctypes pointer, so None passes NULL: the one
# table of the suite.
_C = c_void_p
_VR = POINTER(c_uint)
_D = POINTER(c_double)
_I = POINTER(c_int)
_S = POINTER(c_char_p)
PROTOTYPES = {
    # common
    "fmi2GetTypesPlatform": (c_char_p, []),
    "fmi2GetVersion": (c_char_p, []),
    "fmi2SetDebugLogging": (c_int, [_C, c_int, c_size_t, _S]),
    "fmi2Instantiate": (
        c_void_p,
        [c_char_p, c_int, c_char_p, c_char_p, POINTER(fmi2CallbackFunctions), c_int, c_int],
    ),
    "fmi2FreeInstance": (None, [_C]),
    "fmi2SetupExperiment": (c_int, [_C, c_int, c_double, c_double, c_int, c_double]),
    "fmi2EnterInitializationMode": (c_int, [_C]),
    "fmi2ExitInitializationMode": (c_int, [_C]),
    "fmi2Terminate": (c_int, [_C]),
    "fmi2Reset": (c_int, [_C]),
    "fmi2GetReal": (c_int, [_C, _VR, c_size_t, _D]),
    "fmi2GetInteger": (c_int, [_C, _VR, c_size_t, _I]),
    "fmi2GetBoolean": (c_int, [_C, _VR, c_size_t, _I]),
    "fmi2GetString": (c_int, [_C, _VR, c_size_t, _S]),
    "fmi2SetReal": (c_int, [_C, _VR, c_size_t, _D]),
    "fmi2SetInteger": (c_int, [_C, _VR, c_size_t, _I]),
    "fmi2SetBoolean": (c_int, [_C, _VR, c_size_t, _I]),
    "fmi2SetString": (c_int, [_C, _VR, c_size_t, _S]),
    "fmi2GetFMUstate": (c_int, [_C, POINTER(c_void_p)]),
    "fmi2SetFMUstate": (c_int, [_C, c_void_p]),
    "fmi2FreeFMUstate": (c_int, [_C, POINTER(c_void_p)]),
    "fmi2SerializedFMUstateSize": (c_int, [_C, c_void_p, POINTER(c_size_t)]),
    "fmi2SerializeFMUstate": (c_int, [_C, c_void_p, POINTER(ctypes.c_char), c_size_t]),
    "fmi2DeSerializeFMUstate": (c_int, [_C, POINTER(ctypes.c_char), c_size_t, POINTER(c_void_p)]),
    "fmi2GetDirectionalDerivative": (c_int, [_C, _VR, c_size_t, _VR, c_size_t, _D, _D]),
    # Model Exchange
    "fmi2EnterEventMode": (c_int, [_C]),
    "fmi2NewDiscreteStates": (c_int, [_C, POINTER(fmi2EventInfo)]),
    "fmi2EnterContinuousTimeMode": (c_int, [_C]),
    "fmi2CompletedIntegratorStep": (c_int, [_C, c_int, _I, _I]),
    "fmi2SetTime": (c_int, [_C, c_double]),
    "fmi2SetContinuousStates": (c_int, [_C, _D, c_size_t]),
    "fmi2GetDerivatives": (c_int, [_C, _D, c_size_t]),
    "fmi2GetEventIndicators": (c_int, [_C, _D, c_size_t]),
    "fmi2GetContinuousStates": (c_int, [_C, _D, c_size_t]),
    "fmi2GetNominalsOfContinuousStates": (c_int, [_C, _D, c_size_t]),
    # Co-Simulation
    "fmi2SetRealInputDerivatives": (c_int, [_C, _VR, c_size_t, _I, _D]),
    "fmi2GetRealOutputDerivatives": (c_int, [_C, _VR, c_size_t, _I, _D]),
    "fmi2DoStep": (c_int, [_C, c_double, c_double, c_int]),
    "fmi2CancelStep": (c_int, [_C]),
    "fmi2GetStatus": (c_int, [_C, c_int, _I]),
    "fmi2GetRealStatus": (c_int, [_C, c_int, _D]),
    "fmi2GetIntegerStatus": (c_int, [_C, c_int, _I]),
    "fmi2GetBooleanStatus": (c_int, [_C, c_int, _I]),
    "fmi2GetStringStatus": (c_int, [_C, c_int, _S]),
}
COMMON_FUNCTIONS = list(PROTOTYPES)[:25]
ME_FUNCTIONS = list(PROTOTYPES)[25:35]
CS_FUNCTIONS = list(PROTOTYPES)[35:]
assert COMMON_FUNCTIONS[-1] == "fmi2GetDirectionalDerivative" and ME_FUNCTIONS[0] == "fmi2EnterEventMode"
assert CS_FUNCTIONS[0] == "fmi2SetRealInputDerivatives"


class RawApi:
    """The FMU's fmi2 functions through a separate ctypes handle with explicit prototypes."""

    def __init__(self, unzipdir=None):
        unzipdir = unzipdir or os.environ[DIR_ENV]
        self.dll = ctypes.CDLL(str(library_path(unzipdir)))
        # The Model Exchange functions are there when the FMU declares <ModelExchange>.
        has_me = model_description(unzipdir).modelExchange is not None
        self.prototypes = {n: p for n, p in PROTOTYPES.items() if has_me or n not in ME_FUNCTIONS}
        for name, (restype, argtypes) in self.prototypes.items():
            f = getattr(self.dll, name)
            f.restype, f.argtypes = restype, argtypes

    def functions_with_component(self):
        return [n for n, (_, args) in self.prototypes.items() if args[:1] == [_C]]

    def __getattr__(self, name):
        return getattr(self.dll, name)

    def call_with_nulls(self, name, component=None):
        """`name` with `component` and every other argument 0 / NULL."""
        _, argtypes = self.prototypes[name]
        args = [component] + [0 if t in (c_int, c_size_t, c_double) else None for t in argtypes[1:]]
        return getattr(self.dll, name)(*args)


def vrs(*values):
    return (c_uint * len(values))(*values)


# --- isolation in a child process -------------------------------------------------------


def _run_body(module, name, kwargs):
    """In the child: the body of the test `module.name` (see `isolated`)."""
    getattr(importlib.import_module(module), name).isolated_body(**kwargs)


def isolated(body):
    """Decorator: the test body runs in a fresh child process.

    The wrapper takes the body's parameters (for pytest.mark.parametrize; their
    values must pickle) plus the `plant_dir` fixture. A failure in the child is
    reported with its traceback; a crash (segfault, abort) fails the test with
    the signal number instead of killing pytest.
    """
    signature = inspect.signature(body)

    def wrapper(plant_dir, **kwargs):
        isolation.in_child(_run_body, body.__module__, body.__name__, kwargs, env={DIR_ENV: str(plant_dir)})

    wrapper.__name__ = body.__name__
    wrapper.__qualname__ = body.__qualname__
    wrapper.__doc__ = body.__doc__
    wrapper.__module__ = body.__module__
    wrapper.__signature__ = signature.replace(
        parameters=[inspect.Parameter("plant_dir", inspect.Parameter.POSITIONAL_OR_KEYWORD)]
        + list(signature.parameters.values())
    )
    wrapper.pytestmark = list(getattr(body, "pytestmark", []))  # marks applied below @isolated
    wrapper.isolated_body = body
    return wrapper


