"""Co-simulation master of the closed loop: plant FMU + state-feedback controller FMU.

    from rip import simulate
    run = simulate(design="dlqr", controller_parameters={"q1": 15, "q2": 1, "q3": 1, "q4": 1})
    run.time, run.plant["theta2"], run.controller["u"], run.gains

Three orderings of one communication step from t to t + h:

- "gauss-seidel" (default): read the plant outputs at t, set them as controller
  inputs, read u (the controller has direct feedthrough: u = -K (x(t) - x_ref)),
  set it as plant input, step both. This is the sampled-data loop without any
  extra delay: u(t_k) = -K x(t_k), held over [t_k, t_k + h).
- "jacobi": the scheme of fmpy.ssp.simulation.simulate_ssp, call for call: the
  connector values start at 0, every FMU gets its inputs from the connector
  values, steps, and its outputs are read; only then are outputs copied to
  inputs. The controller therefore sees the plant one step late, and the first
  two plant steps run with u = 0. Time is accumulated (t += h) as simulate_ssp
  does, so both masters pass bitwise the same communication points.
- "jacobi-ivp": Jacobi with initial value propagation, the scheme of Ecos and
  OSP libcosim: after initialization the connectors are set from the
  initialized outputs (the controller gets x(t0), the plant gets
  u(t0) = -K x(t0)), then every step is Jacobi as above. The plant steps
  [t_k, t_k+1) with u = -K x(t_k-1) for k >= 1 and with u(t0) for k = 0: one
  step late like "jacobi", but without the two open-loop steps at the start.

With a third FMU (the arm reference, or any list of components and
connections given to `cosimulate`) the same schemes apply to every connection.

Every output of both FMUs is recorded at every communication point. In the
"gauss-seidel" ordering the plant outputs that depend on u (tau1, current) are
read after u(t_k) is set, so a row holds the values just after t_k. In "jacobi"
they are read right after the step, as fmpy does (before the new u arrives).

Every output of both FMUs is recorded at every communication point. In the
"gauss-seidel" ordering the plant outputs that depend on u (tau1, current) are
read after u(t_k) is set, so a row holds the values just after t_k. In "jacobi"
they are read right after the step, as fmpy does (before the new u arrives).
"""

import atexit
import difflib
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import fmpy
import numpy as np
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)

ROOT = Path(__file__).resolve().parents[2]
# Where the FMUs, SSPs and rig files are: the folder RIP_DIST names (an installed copy, a
# release unpacked anywhere), else the checkout's dist/ that ./scripts/build fills.
DIST = Path(os.environ["RIP_DIST"]).resolve() if os.environ.get("RIP_DIST") else ROOT / "dist"
PLANT_FMU = DIST / "RotaryInvertedPendulum.fmu"
CONTROLLER_FMU = DIST / "StateFeedbackController.fmu"
REFERENCE_FMU = DIST / "ArmReference.fmu"

STATE = ("theta1", "theta2", "omega1", "omega2")
# Connections (start FMU, output) -> (end FMU, input); the SSP writer uses them too.
CONNECTIONS = tuple(("plant", s, "controller", s) for s in STATE) + (("controller", "u", "plant", "u"),)
# The arm reference generator feeding the controller's set-point (the tracking loop).
REFERENCE_CONNECTIONS = CONNECTIONS + (("reference", "theta1_ref", "controller", "theta1_ref"),)
# Controller outputs that only mean something for strategy = swing_up: the trajectory
# CSV of a balance run leaves them out, so its layout is the one it always had.
SWING_UP_OUTPUTS = ("mode", "energy_error", "switch_time")
# Outputs of the rig's realism and of the controller's estimator (docs/hardware.md): the
# trajectory CSV of a run that sets none of HARDWARE_PARAMETERS leaves them out, so its
# layout is the one it always had.
HARDWARE_OUTPUTS = ("plant.u_applied", "plant.theta1_meas", "plant.theta2_meas", "controller.theta1_hat",
                    "controller.theta2_hat", "controller.omega1_hat", "controller.omega2_hat")
HARDWARE_PARAMETERS = ("tau_c1", "tau_c2", "u_sat", "encoder_counts", "noise_std_1", "noise_std_2", "tau_dist",
                       "estimator", "integral_action")
# Outputs of the MPC (design = mpc): left out of the trajectory CSV of the other designs.
MPC_OUTPUTS = ("qp_status", "qp_iterations", "qp_solve_time")
DESIGNS = ("pole_placement", "lqr", "dlqr", "manual", "mpc")
ORDERINGS = ("gauss-seidel", "jacobi", "jacobi-ivp")
ENGINES = ("fmpy", "native")


class SimulationError(RuntimeError):
    """An FMI call failed; the message carries the FMU's log."""


class UnknownVariable(SimulationError, KeyError):
    """A parameter or input name an FMU does not have; both engines raise it (a KeyError too,
    as a missing name is)."""

    def __str__(self):
        return str(self.args[0])


def unknown_variable(component, name, settable):
    """The error for `component.name`, with the closest of the names it has (its parameters and
    inputs, `settable`), or all of them when none is close."""
    close = sorted(difflib.get_close_matches(name, settable, n=4, cutoff=0.5))
    hint = (f"did you mean {' or '.join(close)}?" if close
            else f"its parameters and inputs are {', '.join(sorted(settable))}")
    return UnknownVariable(f"{component} has no parameter or input {name!r}: {hint}")


class StepRefused(SimulationError):
    """An FMU refused a communication step (fmi2Discard, fmi2Error or fmi2Fatal).

    fmu: the instance name ("plant", "controller"); time: the step's start; log: the
    instance's log lines. result: the run up to and including `time` (set by simulate),
    so that the trajectory so far can still be written.
    """

    def __init__(self, fmu, time, step, status, log):
        self.fmu, self.time, self.step, self.status, self.log = fmu, time, step, status, log
        self.result = None
        status_name = STATUS_NAMES[status] if 0 <= status < len(STATUS_NAMES) else str(status)
        own = f": {log[-1].split('] ', 1)[-1]}" if log else " (it logged nothing)"
        super().__init__(
            f"the {fmu} FMU refused the step from t = {time:.6g} s (h = {step:g} s) with fmi2{status_name}{own}"
        )


@dataclass
class FmuFile:
    """One FMU file, extracted once, with its model description indexed by name."""

    path: Path
    unzipdir: str
    model_description: object
    variables: dict

    def names(self, causality):
        return [v.name for v in self.model_description.modelVariables if v.causality == causality]

    def enumeration_value(self, name, item):
        """Integer value of an enumeration item given by name (e.g. design 'dlqr' -> 3)."""
        items = {i.name: int(i.value) for i in self.variables[name].declaredType.items}
        if item not in items:
            raise ValueError(f"{name} = {item!r}: must be one of {sorted(items, key=items.get)}")
        return items[item]


_extracted = {}


def load(path):
    """Extract the FMU once per process (again only if the file changed)."""
    path = Path(path).resolve()
    if not path.is_file():
        raise FileNotFoundError(f"{path} is missing: run ./scripts/build first, or set RIP_DIST to the "
                                "folder that holds the FMUs")
    stat = path.stat()
    key = (str(path), stat.st_mtime_ns, stat.st_size)
    if key not in _extracted:
        unzipdir = fmpy.extract(str(path))
        atexit.register(shutil.rmtree, unzipdir, ignore_errors=True)
        md = fmpy.read_model_description(str(path))
        _extracted[key] = FmuFile(path, unzipdir, md, {v.name: v for v in md.modelVariables})
    return _extracted[key]


STATUS_NAMES = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")


class Instance:
    """A fresh FMU2Slave of an FmuFile, collecting its log messages."""

    def __init__(self, fmu_file, name):
        self.file = fmu_file
        self.name = name
        self.log = []
        md = fmu_file.model_description

        def logger(_component, _instance, status, _category, message):
            # Each instance has its own Python logger. fmpy's native logger proxy is not
            # used: it keeps one logger per process, so with two instances every message
            # would be labelled with the instance created last. Our FMUs pass messages
            # without conversion specifications, '%' doubled.
            text = (message or b"").decode(errors="replace").replace("%%", "%")
            label = STATUS_NAMES[status] if 0 <= status < len(STATUS_NAMES) else str(status)
            self.log.append(f"[{name} {label}] {text}")

        # The callbacks must outlive the instance: keep them on it.
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = fmi2CallbackLoggerTYPE(logger)
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(fmpy.free)
        self.fmu = FMU2Slave(
            guid=md.guid,
            unzipDirectory=fmu_file.unzipdir,
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=name,
        )
        self.instantiated = False

    def instantiate(self, start_time):
        """fmi2Instantiate, the warning and discard categories logged (errors always are), and
        fmi2SetupExperiment at start_time: the calls every run starts with, in both engines."""
        self.fmu.instantiate(callbacks=self.callbacks)
        self.instantiated = True
        wanted = [c.name for c in self.file.model_description.logCategories
                  if c.name in ("logStatusWarning", "logStatusDiscard")]
        if wanted:
            self.fmu.setDebugLogging(True, wanted)
        self.fmu.setupExperiment(startTime=start_time)

    def do_step(self, t, h):
        """fmi2DoStep; a refused step (Discard, Error, Fatal) raises StepRefused."""
        try:
            self.fmu.doStep(t, h)
        except FMICallException as e:
            raise StepRefused(self.name, t, h, e.status, list(self.log)) from e

    def vr(self, names):
        return [self.file.variables[n].valueReference for n in names]

    def set_start(self, name, value):
        """Set a parameter or input by name before initialization, by its FMI type."""
        if name not in self.file.variables:
            settable = [n for n, v in self.file.variables.items() if v.causality in ("parameter", "input")]
            raise unknown_variable(self.name, name, settable)
        var = self.file.variables[name]
        if var.causality not in ("parameter", "input"):
            raise ValueError(f"{self.name}.{name} is a {var.causality}, not a parameter or input")
        vr = [var.valueReference]
        if var.type == "Enumeration" and isinstance(value, str):
            value = self.file.enumeration_value(name, value)
        expected = {"Real": "a number", "Integer": "an integer", "Enumeration": "an integer or item name",
                    "Boolean": "true or false"}.get(var.type)
        if expected is None:
            raise TypeError(f"{self.name}.{name}: type {var.type} is not supported")
        ok = (isinstance(value, bool | np.bool_) or value in (0, 1)) if var.type == "Boolean" else (
            isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool)
            and (var.type == "Real" or float(value).is_integer()))
        if not ok:
            raise ValueError(f"{self.name}.{name} = {value!r}: {name} is a {var.type} parameter, expected {expected}")
        if var.type == "Real":
            self.fmu.setReal(vr, [float(value)])
        elif var.type == "Boolean":
            self.fmu.setBoolean(vr, [bool(value)])
        else:
            self.fmu.setInteger(vr, [int(value)])

    def get(self, name):
        var = self.file.variables[name]
        if var.type == "Real":
            return self.fmu.getReal([var.valueReference])[0]
        if var.type == "Boolean":
            return bool(self.fmu.getBoolean([var.valueReference])[0])
        return self.fmu.getInteger([var.valueReference])[0]

    def free(self):
        if self.instantiated:
            try:
                self.fmu.terminate()
            except FMICallException:
                pass  # an instance in the error state may refuse; free it anyway
            self.fmu.freeInstance()
            self.instantiated = False


@dataclass
class Result:
    """One closed-loop run: arrays at every communication point."""

    time: np.ndarray
    plant: np.ndarray  # structured array, one field per plant output
    controller: np.ndarray  # structured array, one field per controller output
    gains: np.ndarray  # K1..K4 in use (u = -K (x - x_ref))
    closed_loop_poles: np.ndarray  # complex, as the controller reports them
    calculated: dict  # every calculated parameter, "plant.A_3_2", "controller.ctrb_rank", ...
    settings: dict = field(default_factory=dict)
    log: list = field(default_factory=list)
    parameters: dict = field(default_factory=dict)  # every parameter of both FMUs after initialization
    set_point: np.ndarray = None  # the arm set-point theta1_ref at each communication point
    outputs: dict = field(default_factory=dict)  # every component's outputs, {"reference": array, ...}

    @property
    def state(self):
        """x = [theta1, theta2, omega1, omega2] as an (n, 4) array."""
        return np.column_stack([self.plant[s] for s in STATE])

    def columns(self):
        """Every recorded signal by its SSP-style name ('plant.theta2', 'controller.u')."""
        cols = {"time": self.time}
        outputs = self.outputs or {"plant": self.plant, "controller": self.controller}
        for comp, values in outputs.items():
            cols.update({f"{comp}.{n}": values[n] for n in values.dtype.names})
        return cols

    def to_dataframe(self):
        """Every recorded signal as a pandas DataFrame indexed by time (pandas must be installed:
        pip install "rip[dataframe]")."""
        try:
            import pandas as pd
        except ImportError as e:
            raise ImportError("Result.to_dataframe needs pandas: pip install pandas") from e
        cols = self.columns()
        return pd.DataFrame({k: v for k, v in cols.items() if k != "time"}, index=pd.Index(cols["time"], name="time"))

    def to_csv(self, path):
        cols = self.columns()
        if self.settings.get("controller_parameters", {}).get("strategy", "balance") in ("balance", 0):
            cols = {k: v for k, v in cols.items() if k.removeprefix("controller.") not in SWING_UP_OUTPUTS}
        if self.settings.get("controller_parameters", {}).get("design") not in ("mpc", 5):
            cols = {k: v for k, v in cols.items() if k.removeprefix("controller.") not in MPC_OUTPUTS}
        chosen = {**self.settings.get("plant_parameters", {}), **self.settings.get("controller_parameters", {})}
        if not any(name in chosen for name in HARDWARE_PARAMETERS):
            cols = {k: v for k, v in cols.items() if k not in HARDWARE_OUTPUTS}
        data = np.column_stack(list(cols.values()))
        np.savetxt(path, data, delimiter=",", header=",".join(cols), comments="", fmt="%.17g")
        return Path(path)


def _to_structured(names, rows):
    rows = np.asarray(rows, dtype=np.float64)
    out = np.empty(len(rows), dtype=[(n, np.float64) for n in names])
    for j, n in enumerate(names):
        out[n] = rows[:, j]
    return out


def scenario(design=None, x0=None, plant_parameters=None, controller_parameters=None, poles=None, q=None, r=None,
             gains=None, rig=None):
    """simulate()'s scenario arguments checked: (plant values, controller values), each
    {name: value} in the order it is set (both engines take them from here: the same calls).
    A rig's values come first; every other argument overrides them."""
    if design is not None and design not in DESIGNS:
        raise ValueError(f"design {design!r}: must be one of {DESIGNS}")
    rig_plant, rig_controller = {}, {}
    if rig is not None:
        from . import rigs

        rig_plant, rig_controller = rigs.parameters(rig)

    plant_values = {**rig_plant, **(plant_parameters or {})}
    if x0 is not None:
        plant_values.update({f"{s}_0": float(v) for s, v in zip(STATE, x0, strict=True)})
    controller_values = dict(rig_controller)
    if design is not None:
        controller_values["design"] = design
    if poles is not None:
        for i, p in enumerate(np.asarray(poles, dtype=complex).reshape(4), start=1):
            controller_values[f"p{i}_re"], controller_values[f"p{i}_im"] = p.real, p.imag
    if q is not None:
        controller_values.update({f"q{i}": float(v) for i, v in enumerate(np.reshape(q, 4), start=1)})
    if r is not None:
        controller_values["r"] = float(r)
    if gains is not None:
        controller_values.update({f"manual_K{i}": float(v) for i, v in enumerate(np.reshape(gains, 4), start=1)})
    controller_values.update(controller_parameters or {})
    return plant_values, controller_values


def simulate(
    design=None,
    stop_time=10.0,
    step=1e-3,
    x0=None,
    plant_parameters=None,
    controller_parameters=None,
    poles=None,
    q=None,
    r=None,
    gains=None,
    ordering="gauss-seidel",
    start_time=0.0,
    set_point=None,
    plant_fmu=PLANT_FMU,
    controller_fmu=CONTROLLER_FMU,
    reference_parameters=None,
    reference_fmu=REFERENCE_FMU,
    engine="fmpy",
    rig=None,
):
    """Run the closed loop and return a Result.

    design: 'pole_placement' | 'lqr' | 'dlqr' | 'manual' | 'mpc' (None: the controller's default, dlqr).
    x0: initial [theta1, theta2, omega1, omega2] (None: the plant's default, [0, 0.1, 0, 0]).
    rig: a preset of rip.rigs ('paper', 'qube-servo-2', 'qube-servo-3', 'srv02-rotpen') or a
      .ssv parameter set: the plant and the controller's design model of that rig, its voltage
      limit and encoders; plant_parameters and controller_parameters override it.
    plant_parameters, controller_parameters: {name: value} for any parameter (or input
      start value) of either FMU, set before initialization.
    poles (4 complex), q (4 diagonal weights), r, gains (4, for 'manual'): shorthands for
      the controller's p*_re/p*_im, q1..q4, r, manual_K1..4 parameters.
    set_point: (value, at): the arm set-point theta1_ref steps from its start value (0,
      or controller_parameters["theta1_ref"]) to value at the first communication point
      t >= at; recorded in Result.set_point.
    reference_parameters: {name: value} of the ArmReference FMU (e.g. {"profile": "square",
      "amplitude": 0.5236, "period": 8}); given, a third FMU drives the controller's theta1_ref
      (REFERENCE_CONNECTIONS), its output is in result.outputs["reference"] and result.set_point.
    The run has round((stop_time - start_time) / step) communication steps of length step.
    A step that an FMU refuses raises StepRefused, whose .result holds the run so far.
    engine: 'fmpy' (the reference: this module's master on fmpy) or 'native' (the Rust
      master of cosim/ through the rip_cosim extension, see rip.native): the same FMI calls
      in the same order, hence the same Result bit for bit, many times faster (set_point
      and reference_parameters included). For many runs, load once with rip.native.Loop
      and call its run() or run_batch().
    """
    if engine not in ENGINES:
        raise ValueError(f"engine {engine!r}: must be one of {ENGINES}")
    if set_point is not None and reference_parameters is not None:
        raise ValueError("set_point and reference_parameters both set theta1_ref: give one")
    plant_values, controller_values = scenario(design, x0, plant_parameters, controller_parameters, poles, q, r, gains,
                                               rig)
    if engine == "native":
        from . import native

        loop = native.Loop.cached(plant_fmu, controller_fmu, None if reference_parameters is None else reference_fmu)
        try:
            result = loop.run_values(plant_values, controller_values, stop_time, step, ordering, start_time,
                                     set_point, reference_parameters)
        except StepRefused as e:
            if rig is not None:
                e.result.settings["rig"] = str(rig)
            raise
        if rig is not None:
            result.settings["rig"] = str(rig)
        return result
    reference = _step_reference(float(controller_values.get("theta1_ref", 0.0)), set_point, step)
    drive_reference = reference if set_point is not None else None  # the master sets theta1_ref only for a step

    components = {"plant": (plant_fmu, plant_values), "controller": (controller_fmu, controller_values)}
    connections = CONNECTIONS
    if reference_parameters is not None:
        components = {"reference": (reference_fmu, dict(reference_parameters)), **components}
        connections = REFERENCE_CONNECTIONS
    driven = None if drive_reference is None else ("controller", "theta1_ref", drive_reference)
    settings = {
        "design": None,
        "ordering": ordering,
        "step": step,
        "start_time": start_time,
        "stop_time": stop_time,
        "set_point": None if set_point is None else (float(set_point[0]), float(set_point[1])),
        "plant_parameters": plant_values,
        "controller_parameters": controller_values,
    }
    if reference_parameters is not None:
        settings["reference_parameters"] = dict(reference_parameters)
    if rig is not None:
        settings["rig"] = str(rig)

    def result(run):
        design_var = run.files["controller"].variables["design"]
        items = {int(i.value): i.name for i in design_var.declaredType.items}
        settings["design"] = items[int(run.parameters["controller"]["design"])]
        calculated = run.calculated
        if "reference" in run.outputs:
            set_points = run.outputs["reference"]["theta1_ref"].copy()
        else:
            set_points = np.array([reference(t) for t in run.time])
        return Result(
            time=run.time,
            plant=run.outputs["plant"],
            controller=run.outputs["controller"],
            gains=np.array([calculated[f"controller.K{i}"] for i in range(1, 5)]),
            closed_loop_poles=np.array([complex(calculated[f"controller.cl_re_{i}"],
                                                calculated[f"controller.cl_im_{i}"]) for i in range(1, 5)]),
            calculated=calculated,
            settings=settings,
            log=run.log,
            parameters={f"{comp}.{n}": v for comp in ("plant", "controller") for n, v in run.parameters[comp].items()},
            set_point=set_points,
            outputs=run.outputs,
        )

    try:
        run = cosimulate(components, connections, stop_time=stop_time, step=step, ordering=ordering,
                         start_time=start_time, driven=driven)
    except StepRefused as e:
        e.result = result(e.partial)
        raise
    return result(run)


def _step_reference(initial, set_point, step):
    """theta1_ref(t): the step (value, at) from initial, or initial throughout without one."""
    if set_point is None:
        return lambda t: initial
    value, at = float(set_point[0]), float(set_point[1])
    return lambda t: value if t >= at - 1e-9 * step else initial


@dataclass
class CoSimulation:
    """What cosimulate returns: every component's outputs at every communication point."""

    time: np.ndarray
    outputs: dict  # component name -> structured array of its outputs
    calculated: dict  # "component.name" -> value of every calculated parameter
    parameters: dict  # component name -> {parameter name: value after initialization}
    log: list
    files: dict  # component name -> FmuFile


def cosimulate(components, connections, stop_time, step, ordering="gauss-seidel", start_time=0.0, driven=None):
    """Any number of Co-Simulation FMUs wired by a connection list.

    components: {name: (fmu path, {parameter or input: start value})}, in the order the
      FMUs are instantiated and stepped.
    connections: flat 4-tuples (start component, output, end component, input). Every
      value is passed with the type of its variables.
    ordering: "gauss-seidel" sets each component's inputs from the outputs of those before
      it (components without connected inputs first, then the others in the given order),
      then closes the loop with the inputs whose sources come later (the plant's u);
      "jacobi" and "jacobi-ivp" are the schemes of the module docstring.
    driven: (component, input, f) where the master sets input = f(t) at each
      communication point (a set-point step); None for none.
    A refused step raises StepRefused with .partial, the CoSimulation up to that step.
    """
    if ordering not in ORDERINGS:
        raise ValueError(f"ordering {ordering!r}: must be one of {ORDERINGS}")
    n_steps = int(round((stop_time - start_time) / step))
    if n_steps < 1 or abs(start_time + n_steps * step - stop_time) > 1e-9 * max(1.0, abs(stop_time)):
        raise ValueError(f"stop_time - start_time = {stop_time - start_time} is not a multiple of step = {step}")
    for s, so, e, ei in connections:
        for comp in (s, e):
            if comp not in components:
                raise ValueError(f"connection {s}.{so} -> {e}.{ei}: no component {comp!r}")
    instances = {name: Instance(load(path), name) for name, (path, _) in components.items()}
    files = {name: inst.file for name, inst in instances.items()}
    phase = "instantiate"
    time, rows = [], {name: [] for name in instances}
    calculated, parameters = {}, {}

    def partial():
        outputs = {n: _to_structured(instances[n].file.names("output"), rows[n]) for n in instances}
        log = [line for inst in instances.values() for line in inst.log]
        return CoSimulation(np.asarray(time, dtype=float), outputs, calculated, parameters, log, files)

    try:
        for name, inst in instances.items():
            values = components[name][1]
            inst.instantiate(start_time)
            phase = f"set the parameters of {name}"
            for var, value in values.items():
                inst.set_start(var, value)
            phase = f"initialize {name}"
            inst.fmu.enterInitializationMode()
            inst.fmu.exitInitializationMode()
        calculated.update({f"{name}.{n}": inst.get(n) for name, inst in instances.items()
                           for n in inst.file.names("calculatedParameter")})
        parameters.update({name: {n: inst.get(n) for n in inst.file.names("parameter")}
                           for name, inst in instances.items()})
        phase = "run"
        wiring = _Wiring(instances, connections, driven)
        if ordering == "gauss-seidel":
            _gauss_seidel(wiring, start_time, step, n_steps, time, rows)
        else:
            _jacobi(wiring, start_time, step, n_steps, time, rows, propagate_initial_values=ordering == "jacobi-ivp")
    except StepRefused as e:
        e.partial = partial()
        raise
    except FMICallException as e:
        log = "\n".join(line for inst in instances.values() for line in inst.log)
        raise SimulationError(f"{phase}: {e}\n{log}") from e
    finally:
        for inst in instances.values():
            inst.free()
    return partial()


class _Port:
    """Typed get/set of a list of variables of one instance."""

    def __init__(self, inst, names):
        self.inst = inst
        self.names = list(names)
        types = [inst.file.variables[n].type for n in self.names]
        self.real = [i for i, t in enumerate(types) if t == "Real"]
        self.integer = [i for i, t in enumerate(types) if t in ("Integer", "Enumeration")]
        self.boolean = [i for i, t in enumerate(types) if t == "Boolean"]
        vr = inst.vr(self.names)
        self.real_vr = [vr[i] for i in self.real]
        self.integer_vr = [vr[i] for i in self.integer]
        self.boolean_vr = [vr[i] for i in self.boolean]

    def get(self):
        """The values in the order of names (Integer and Boolean as float)."""
        out = [0.0] * len(self.names)
        fmu = self.inst.fmu
        if self.real:
            for i, x in zip(self.real, fmu.getReal(self.real_vr)):
                out[i] = x
        if self.integer:
            for i, x in zip(self.integer, fmu.getInteger(self.integer_vr)):
                out[i] = float(x)
        if self.boolean:
            for i, x in zip(self.boolean, fmu.getBoolean(self.boolean_vr)):
                out[i] = float(bool(x))
        return out

    def set(self, values):
        fmu = self.inst.fmu
        if self.real:
            fmu.setReal(self.real_vr, [values[i] for i in self.real])
        if self.integer:
            fmu.setInteger(self.integer_vr, [int(values[i]) for i in self.integer])
        if self.boolean:
            fmu.setBoolean(self.boolean_vr, [bool(values[i]) for i in self.boolean])


class _Wiring:
    """Per component: its outputs, its connected inputs and where their values come from."""

    def __init__(self, instances, connections, driven=None):
        self.instances = instances
        self.driven = None
        if driven is not None:
            comp, var, f = driven
            self.driven = (comp, instances[comp].vr([var]), f)
        self.outputs = {n: _Port(i, i.file.names("output")) for n, i in instances.items()}
        self.inputs = {}
        self.sources = {}  # end component -> [(start component, index in its outputs)]
        for name, inst in instances.items():
            conns = [(s, so, ei) for s, so, e, ei in connections if e == name]
            for s, so, _ in conns:
                if so not in self.outputs[s].names:
                    raise ValueError(f"{s} has no output {so!r}")
            self.inputs[name] = _Port(inst, [ei for _, _, ei in conns])
            self.sources[name] = [(s, self.outputs[s].names.index(so)) for s, so, _ in conns]
        # Gauss-Seidel order: components without connected inputs first (sources such as a
        # reference generator), then the others as given (plant, then controller).
        self.order = [n for n in instances if not self.sources[n]] + [n for n in instances if self.sources[n]]

    def drive(self, name, t):
        """The master's own input of this component (a set-point step), if any."""
        if self.driven is not None and self.driven[0] == name:
            self.instances[name].fmu.setReal(self.driven[1], [self.driven[2](t)])

    def gather(self, name, values):
        return [values[s][i] for s, i in self.sources[name]]


def _propagate(w, t):
    """Sets every connected input from the current outputs, in Gauss-Seidel order, and
    returns the outputs: each component's inputs are set from the outputs of the
    components before it; then the inputs whose sources come later close the loop (the
    plant's u from the controller), and the outputs depending on them are read again."""
    values = {}
    for n in w.order:
        if w.sources[n] and all(s in values for s, _ in w.sources[n]):
            w.inputs[n].set(w.gather(n, values))
        w.drive(n, t)
        values[n] = w.outputs[n].get()
    for n in w.order:
        if any(w.order.index(s) >= w.order.index(n) for s, _ in w.sources[n]):
            w.inputs[n].set(w.gather(n, values))
            values[n] = w.outputs[n].get()  # outputs that depend on it (tau1, current)
    return values


def _gauss_seidel(w, t0, h, n_steps, time, rows):
    """Sampled loop without extra delay: u(t_k) = -K x(t_k), held over [t_k, t_k+1).
    Appends to time and rows (so a refused step leaves the run so far)."""
    names = list(w.instances)
    for k in range(n_steps + 1):
        t = t0 + k * h
        values = _propagate(w, t)
        time.append(t)
        for n in names:
            rows[n].append(values[n])
        if k == n_steps:
            break
        for n in names:
            w.instances[n].do_step(t, h)


def _jacobi(w, t0, h, n_steps, time, rows, propagate_initial_values):
    """Step all, then copy outputs to inputs (fmpy.ssp.simulation.simulate_ssp's scheme).

    propagate_initial_values: set the connectors from the initialized outputs
    first (plant outputs to the controller, then u(t0) to the plant), as Ecos
    and libcosim do; without it they start at 0, as in simulate_ssp.
    """
    names = list(w.instances)
    if propagate_initial_values:
        values = _propagate(w, t0)
        inputs = {n: w.gather(n, values) for n in names}
    else:
        inputs = {n: [0.0] * len(w.inputs[n].names) for n in names}
    t = t0
    time.append(t)
    for n in names:
        rows[n].append(w.outputs[n].get())
    for _ in range(n_steps):
        values = {}
        for n in names:
            if w.inputs[n].names:
                w.inputs[n].set(inputs[n])
            w.drive(n, t)
            w.instances[n].do_step(t, h)
            values[n] = w.outputs[n].get()
        # apply the connections only after every FMU has stepped
        inputs = {n: w.gather(n, values) for n in names}
        t += h  # accumulated as simulate_ssp does, so both call doStep with the same t
        time.append(t)
        for n in names:
            rows[n].append(values[n])
    return time, rows
