"""The native engine: the closed loop run by the Rust master of cosim/ (extension rip_cosim).

    from rip.native import Loop
    loop = Loop()                                   # both FMUs extracted once, here
    run = loop.run(design="dlqr", q=(100, 20, 10, 1))  # rip.simulate's arguments and Result
    runs = loop.run_batch([{"q": (1, 1, 1, 1)}, {"q": (100, 20, 10, 1), "x0": (0, 0.2, 0, 0)}])

rip.simulate(..., engine="native") uses a Loop cached per FMU file. The native master makes
the same FMI calls in the same order as the fmpy master (rip.fmpy_master), so both return the
same Result bit for bit, in each ordering.
"""

from pathlib import Path

import fmpy
import numpy as np

from .engine import (CONNECTIONS, CONTROLLER_FMU, PLANT_FMU, REFERENCE_CONNECTIONS, STATUS_NAMES, SimulationError,
                     StepRefused, checked_set_point, grid_steps, loop_result, run_settings, scenario, set_points,
                     start_value, to_structured, unknown_variable, whole)
from .metrics import AT_END, NEEDS

try:
    import rip_cosim
except ImportError as e:  # pragma: no cover - depends on the build
    raise ImportError(
        "the native engine needs the rip_cosim extension: run ./scripts/build (it builds cosim/python "
        "with maturin into .venv)"
    ) from e

COMPONENTS = ("plant", "controller")
SET_POINT = "controller.theta1_ref"  # the input a set_point steps (the master sets it at every point)


class Loop:
    """Plant and controller FMUs (and an ArmReference FMU driving theta1_ref, given
    reference_fmu) loaded once for any number of native runs.

    Each FMU is extracted to a temporary directory when the Loop is made (removed when it is
    garbage-collected); every run instantiates the FMUs afresh from there, so runs are
    independent. run() takes rip.simulate's arguments; run_batch() executes many parameter
    sets in one native call without the GIL (and without per-run Python overhead) — the
    entry point for sweeps.
    """

    _cache = {}

    def __init__(self, plant_fmu=PLANT_FMU, controller_fmu=CONTROLLER_FMU, reference_fmu=None):
        # in the fmpy master's order: the reference (a source) first
        paths = {} if reference_fmu is None else {"reference": Path(reference_fmu).resolve()}
        paths.update(plant=Path(plant_fmu).resolve(), controller=Path(controller_fmu).resolve())
        self.components = tuple(paths)
        self.has_reference = reference_fmu is not None
        for path in paths.values():
            if not path.is_file():
                raise FileNotFoundError(f"{path} is missing: run ./scripts/build first")
        try:
            self.system = rip_cosim.System.from_fmus(
                [(name, str(path)) for name, path in paths.items()],
                [tuple(c) for c in (REFERENCE_CONNECTIONS if self.has_reference else CONNECTIONS)],
                name="RotaryInvertedPendulumLoop",
            )
        except rip_cosim.CosimError as e:
            raise SimulationError(str(e)) from e
        self.outputs = {c: self.system.variables(c, "output") for c in self.components}
        self.settable = {c: set(self.system.variables(c, "parameter")) | set(self.system.variables(c, "input"))
                         for c in self.components}
        # Read after initialization, as the fmpy master: every calculated parameter (of every
        # component), then every parameter (of the plant and the controller).
        self.calculated_names = [f"{c}.{n}" for c in self.components
                                 for n in self.system.variables(c, "calculatedParameter")]
        self.parameter_names = [f"{c}.{n}" for c in COMPONENTS for n in self.system.variables(c, "parameter")]
        self.after_init = self.calculated_names + self.parameter_names
        # The settable variables by name, for the value checks both engines make (engine.start_value).
        self.variables = {c: {v.name: v for v in fmpy.read_model_description(str(path)).modelVariables
                              if v.name in self.settable[c]} for c, path in paths.items()}
        design = self.variables["controller"]["design"]
        self.design_names = {int(i.value): i.name for i in design.declaredType.items}

    @classmethod
    def cached(cls, plant_fmu=PLANT_FMU, controller_fmu=CONTROLLER_FMU, reference_fmu=None):
        """One Loop per set of FMU files in this process (again only if a file changed)."""
        key = []
        files = (plant_fmu, controller_fmu) + (() if reference_fmu is None else (reference_fmu,))
        for path in (Path(f).resolve() for f in files):
            stat = path.stat() if path.is_file() else None
            key.append((str(path), stat and stat.st_mtime_ns, stat and stat.st_size))
        key = tuple(key)
        if key not in cls._cache:
            cls._cache[key] = cls(plant_fmu, controller_fmu, reference_fmu)
        return cls._cache[key]

    def run(self, design=None, stop_time=10.0, step=1e-3, x0=None, plant_parameters=None,
            controller_parameters=None, poles=None, q=None, r=None, gains=None, ordering="gauss-seidel",
            start_time=0.0, set_point=None, reference_parameters=None, rig=None):
        """One run with rip.simulate's arguments; returns its Result."""
        plant_values, controller_values = scenario(design, x0, plant_parameters, controller_parameters, poles, q, r,
                                                   gains, rig)
        result = self.run_values(plant_values, controller_values, stop_time, step, ordering, start_time, set_point,
                                 reference_parameters)
        if rig is not None:
            result.settings["rig"] = str(rig)
        return result

    def run_values(self, plant_values, controller_values, stop_time=10.0, step=1e-3, ordering="gauss-seidel",
                   start_time=0.0, set_point=None, reference_parameters=None):
        """One run from {name: value} of each FMU, set in dict order before initialization.
        set_point (value, at) and reference_parameters as rip.simulate takes them (the latter
        needs a Loop with the reference FMU)."""
        grid_steps(ordering, stop_time, step, start_time)
        if set_point is not None and reference_parameters is not None:
            raise ValueError("set_point and reference_parameters both set theta1_ref: give one")
        set_point = checked_set_point(set_point)
        if (reference_parameters is not None) != self.has_reference:
            raise ValueError("reference_parameters need a Loop with reference_fmu (rip.simulate makes one), "
                             "and a Loop with reference_fmu needs reference_parameters")
        initial = float(controller_values.get("theta1_ref", 0.0))
        steps = None if set_point is None else [(SET_POINT, initial, float(set_point[0]), float(set_point[1]))]
        reference_values = dict(reference_parameters or {})
        run = dict(plant_values=plant_values, controller_values=controller_values, stop_time=stop_time, step=step,
                   ordering=ordering, start_time=start_time, set_point=set_point, reference_values=reference_values)
        parameters = self._checked(_parameters(plant_values, controller_values, reference_values))
        try:
            raw = self.system.run(stop_time, step, ordering, start_time, parameters=parameters,
                                  after_init=self.after_init, step_inputs=steps)
        except rip_cosim.StepError as e:
            raise _refused(e.partial, e, self._result(e.partial, **run)) from e
        except rip_cosim.CosimError as e:
            raise SimulationError(str(e)) from e
        return self._result(raw, **run)

    def run_batch(self, scenarios, stop_time=10.0, step=1e-3, ordering="gauss-seidel", start_time=0.0,
                  errors="raise", record=None):
        """Many runs in one native call: scenarios is a list of dicts of run()'s scenario arguments
        (design, x0, plant_parameters, controller_parameters, poles, q, r, gains, rig); the time grid
        and ordering are shared. Returns the Results in the same order. errors='raise' raises the
        first failed run's error (StepRefused for a refused step, with .result the run so far);
        errors='keep' puts it in the list in place of the Result. record: the outputs to keep,
        as 'plant.NAME' / 'controller.NAME' (None: every output); the master then reads only
        those and what the connections need (rip.metrics.NEEDS is what the metrics use), and
        each Result's plant and controller arrays hold only them, with the same values."""
        if self.has_reference:
            raise ValueError("run_batch runs the plant-controller loop: use a Loop without reference_fmu")
        if errors not in ("raise", "keep"):
            raise ValueError(f"errors {errors!r}: must be 'raise' or 'keep'")
        grid_steps(ordering, stop_time, step, start_time)
        values = []
        for s in scenarios:
            plant_values, controller_values = scenario(**s)
            values.append((plant_values, controller_values))
        try:
            raws = self.system.run_batch([self._checked(_parameters(p, c)) for p, c in values], stop_time, step,
                                         ordering, start_time, after_init=self.after_init,
                                         record=None if record is None else list(record))
        except rip_cosim.CosimError as e:
            raise SimulationError(str(e)) from e
        results = []
        for raw, (p, c) in zip(raws, values, strict=True):
            result = self._result(raw, p, c, stop_time, step, ordering, start_time) if raw["rows"] else None
            if raw["error"] is None:
                results.append(result)
                continue
            error = _refused(raw, None, result)
            if errors == "raise":
                raise error
            results.append(error)
        return results

    def run_batch_metrics(self, scenarios, stop_time=10.0, step=1e-3, ordering="gauss-seidel", start_time=0.0,
                          threads=1):
        """Many runs in one native call on `threads` threads, their metrics computed there (the
        definitions of rip.metrics, in cosim's metrics module): no trajectory comes back. Returns
        one dict per scenario, in order: `gains` (K1..K4), `metrics` ({rip.metrics.KEYS: value},
        None for a run that stopped) and `error` (None, or what stopped the run)."""
        if self.has_reference:
            raise ValueError("run_batch_metrics runs the plant-controller loop: use a Loop without reference_fmu")
        threads = whole("threads", threads)
        grid_steps(ordering, stop_time, step, start_time)
        sets = [self._checked(_parameters(*scenario(**s))) for s in scenarios]
        gains = [f"controller.K{i}" for i in range(1, 5)]
        try:
            # the signals recorded at every point; the effort and cost read once, at the end
            raws = self.system.run_batch(sets, stop_time, step, ordering, start_time,
                                         record=[n for n in NEEDS if n not in AT_END], at_end=list(AT_END),
                                         after_init=gains, threads=threads, metrics=True)
        except rip_cosim.CosimError as e:
            raise SimulationError(str(e)) from e
        out = []
        for raw in raws:
            after_init = dict(raw["after_init"])
            failed = raw["error"] is not None
            out.append({"gains": np.array([after_init.get(k, np.nan) for k in gains]),
                        "metrics": None if failed else raw["metrics"],
                        "error": _refused(raw, None, None) if failed else None})
        return out

    def _checked(self, parameters):
        """The parameters, each a variable its component has, of a value that fits its type (else
        the error the fmpy engine raises)."""
        for component, name, value in parameters:
            if name not in self.settable[component]:
                raise unknown_variable(component, name, self.settable[component])
            start_value(component, name, self.variables[component][name], value)
        return parameters

    def _result(self, raw, plant_values, controller_values, stop_time, step, ordering, start_time, set_point=None,
                reference_values=None):
        columns = raw["columns"]
        table = np.frombuffer(raw["values"], dtype=np.float64).reshape(raw["rows"], len(columns))
        parts = {}
        for c in self.components:
            names = [n for n in self.outputs[c] if f"{c}.{n}" in columns]  # all, unless record chose
            rows = table[:, [columns.index(f"{c}.{n}") for n in names]]
            parts[c] = to_structured(names, rows)
        after_init = dict(raw["after_init"])
        design = after_init["controller.design"]
        parameters = {n: after_init[n] for n in self.parameter_names}
        calculated = {n: after_init[n] for n in self.calculated_names}
        time = np.frombuffer(raw["time"], dtype=np.float64).copy()
        if self.has_reference:
            theta1_ref = parts["reference"]["theta1_ref"].copy()
        else:
            theta1_ref = set_points(time, controller_values.get("theta1_ref", 0.0), set_point, step)
        settings = run_settings(ordering, step, start_time, stop_time, set_point, plant_values, controller_values,
                                reference_values if self.has_reference else None,
                                design=self.design_names[design])
        # the log grouped per instance as the fmpy master keeps it (raw["log"] is chronological)
        log = [line for c in self.components for line in raw["log"] if line.startswith(f"[{c} ")]
        return loop_result(time, parts, calculated, parameters, log, settings, theta1_ref)

def _refused(raw, exception, result):
    """The error of a run that stopped: StepRefused for a refused step (as the fmpy master
    raises it, with .result), SimulationError otherwise."""
    refused = raw.get("refused") if exception is None else (
        (exception.component, exception.time, exception.step, exception.status, exception.messages)
        if hasattr(exception, "component") else None)
    if refused is None:
        error = SimulationError(f"run: {raw['error']}")
    else:
        fmu, time, step, status, messages = refused
        error = StepRefused(fmu, time, step, STATUS_NAMES.index(status.removeprefix("fmi2")), list(messages))
    error.result = result
    return error


def _parameters(plant_values, controller_values, reference_values=None):
    """[(component, name, value)] in the order the fmpy master sets them."""
    return [("reference", n, v) for n, v in (reference_values or {}).items()] + [
        ("plant", n, v) for n, v in plant_values.items()] + [("controller", n, v) for n, v in controller_values.items()]
