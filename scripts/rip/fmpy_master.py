"""The fmpy engine: the co-simulation master of the closed loop (or of any components and
connections, `cosimulate`) on fmpy, in the three orderings of rip.master's docstring. It is the
independent reference the native engine (rip.native) is tested against, call for call.
"""

import atexit
import shutil
from dataclasses import dataclass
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

from .engine import (CONNECTIONS, REFERENCE_CONNECTIONS, STATUS_NAMES, SimulationError, StepRefused, grid_steps,
                     loop_result, run_settings, set_points, start_value, step_reference, to_structured,
                     unknown_variable)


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
        value = start_value(self.name, name, var, value)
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


def run(plant_values, controller_values, stop_time, step, ordering, start_time, set_point, reference_parameters,
        plant_fmu, controller_fmu, reference_fmu, rig=None):
    """One run of the loop from the scenario's values (rip.engine.scenario); its Result. A
    refused step raises StepRefused with .result, the run so far."""
    initial = float(controller_values.get("theta1_ref", 0.0))
    # the master sets theta1_ref itself only for a set-point step
    driven = None if set_point is None else ("controller", "theta1_ref", step_reference(initial, set_point, step))
    components = {"plant": (plant_fmu, plant_values), "controller": (controller_fmu, controller_values)}
    connections = CONNECTIONS
    if reference_parameters is not None:
        components = {"reference": (reference_fmu, dict(reference_parameters)), **components}
        connections = REFERENCE_CONNECTIONS
    settings = run_settings(ordering, step, start_time, stop_time, set_point, plant_values, controller_values,
                            reference_parameters, rig)

    def result(run):
        design_var = run.files["controller"].variables["design"]
        items = {int(i.value): i.name for i in design_var.declaredType.items}
        settings["design"] = items[int(run.parameters["controller"]["design"])]
        if "reference" in run.outputs:
            theta1_ref = run.outputs["reference"]["theta1_ref"].copy()
        else:
            theta1_ref = set_points(run.time, initial, set_point, step)
        parameters = {f"{comp}.{n}": v for comp in ("plant", "controller") for n, v in run.parameters[comp].items()}
        return loop_result(run.time, run.outputs, run.calculated, parameters, run.log, settings, theta1_ref)

    try:
        run = cosimulate(components, connections, stop_time=stop_time, step=step, ordering=ordering,
                         start_time=start_time, driven=driven)
    except StepRefused as e:
        e.result = result(e.partial)
        raise
    return result(run)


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
    n_steps = grid_steps(ordering, stop_time, step, start_time)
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
        outputs = {n: to_structured(instances[n].file.names("output"), rows[n]) for n in instances}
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
