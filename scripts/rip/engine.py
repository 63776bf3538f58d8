"""The layer both engines of the closed loop stand on: where the FMUs are, the loop's
connections, a run's scenario, settings and Result, the step-grid and set-point rules, and the
errors. The fmpy engine (rip.fmpy_master, the independent reference) and the native engine
(rip.native, the Rust master of cosim/) each depend on this module only; rip.master.simulate
chooses between them.
"""

import difflib
import math
from numbers import Integral
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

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
STATUS_NAMES = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")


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


def start_value(component, name, var, value):
    """`value` as an engine sets it into the parameter or input `var` (fmpy's model variable) of
    `component`: a number, an integer, a boolean, or an Enumeration's integer (its item's name
    looked up); a ValueError naming the variable if it does not fit the type."""
    if var.type == "Enumeration" and isinstance(value, str):
        items = {i.name: int(i.value) for i in var.declaredType.items}
        if value not in items:
            raise ValueError(f"{component}.{name} = {value!r}: must be one of {sorted(items, key=items.get)}")
        return items[value]
    expected = {"Real": "a number", "Integer": "an integer", "Enumeration": "an integer or item name",
                "Boolean": "true or false"}.get(var.type)
    if expected is None:
        raise TypeError(f"{component}.{name}: type {var.type} is not supported")
    if var.type == "Boolean":
        ok = isinstance(value, bool | np.bool_) or value in (0, 1)
    else:
        ok = (isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool)
              and (var.type == "Real" or float(value).is_integer()))
    if not ok:
        article = "an" if var.type[0] in "EI" else "a"
        raise ValueError(f"{component}.{name} = {value!r}: {name} is {article} {var.type} parameter, "
                         f"expected {expected}")
    return value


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


def to_structured(names, rows):
    """Rows of values (one column per name) as a structured array with those fields."""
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

    for name, given in (("plant_parameters", plant_parameters), ("controller_parameters", controller_parameters)):
        if given is not None and not isinstance(given, Mapping):
            raise ValueError(f"{name} = {given!r}: must be a mapping {{name: value}}")
    plant_values = {**rig_plant, **(plant_parameters or {})}
    if x0 is not None:
        x0 = four("x0", x0, "theta1, theta2, omega1, omega2 in rad and rad/s")
        plant_values.update({f"{s}_0": float(v) for s, v in zip(STATE, x0, strict=True)})
    controller_values = dict(rig_controller)
    if design is not None:
        controller_values["design"] = design
    if poles is not None:
        poles = four("poles", poles, "the closed-loop poles in 1/s", complex)
        for i, p in enumerate(poles, start=1):
            controller_values[f"p{i}_re"], controller_values[f"p{i}_im"] = p.real, p.imag
    if q is not None:
        q = four("q", q, "the diagonal of Q")
        controller_values.update({f"q{i}": float(v) for i, v in enumerate(q, start=1)})
    if r is not None:
        controller_values["r"] = float(numbers("r", r, (), "the weight R of u"))
    if gains is not None:
        gains = four("gains", gains, "K1..K4 of u = -K (x - x_ref)")
        controller_values.update({f"manual_K{i}": float(v) for i, v in enumerate(gains, start=1)})
    controller_values.update(controller_parameters or {})
    return plant_values, controller_values


# The most communication steps a run may take (as cosim's): a sanity bound on the time grid.
MAX_STEPS = 10**12


def numbers(name, values, shape, what, dtype=float):
    """`values` as an array of `shape` (() for one number) of `dtype`: a ValueError naming the
    argument if they are not (their range is the FMUs' to check, naming the variable)."""
    try:
        array = np.asarray(values, dtype=dtype)
    except (TypeError, ValueError):
        array = None
    if array is None or array.shape != shape or isinstance(values, str | bytes | bool):
        count = "a number" if shape == () else f"{shape[0]} numbers"
        raise ValueError(f"{name} = {values!r}: must be {count} ({what})")
    return array


def whole(name, value, none=None):
    """`value` as an int >= 1 (a numpy whole number too, a bool not); None as None where `none`
    says what None means. A ValueError naming the argument otherwise."""
    if value is None and none is not None:
        return None
    if isinstance(value, Integral) and not isinstance(value, bool) and value >= 1:
        return int(value)
    raise ValueError(f"{name} = {value!r}: must be a whole number >= 1" + (f" (None: {none})" if none else ""))


def checked_set_point(set_point):
    """The arm set-point step (value in rad, time in s) as two finite floats, or None; a
    ValueError naming it otherwise."""
    if set_point is None:
        return None
    value, at = numbers("set_point", set_point, (2,), "the value in rad and the time in s")
    if not (math.isfinite(value) and math.isfinite(at)):
        raise ValueError(f"set_point = {set_point!r}: the value and the time must be finite")
    return float(value), float(at)


def four(name, values, what, dtype=float):
    """`values` as 4 numbers of `dtype` (a ValueError naming the argument otherwise)."""
    return numbers(name, values, (4,), what, dtype)


def grid_steps(ordering, stop_time, step, start_time):
    """The number of communication steps, round((stop_time - start_time) / step), after
    checking the ordering and the times, and that the grid ends on stop_time (ValueError
    otherwise)."""
    if ordering not in ORDERINGS:
        raise ValueError(f"ordering {ordering!r}: must be one of {ORDERINGS}")
    for name, value in (("start_time", start_time), ("stop_time", stop_time), ("step", step)):
        if not math.isfinite(numbers(name, value, (), "in s")):
            raise ValueError(f"{name} = {value!r}: must be a finite number of seconds")
    if not step > 0:
        raise ValueError(f"step = {step!r}: must be a positive number of seconds")
    if not stop_time > start_time:
        raise ValueError(f"stop_time = {stop_time!r} must be after start_time = {start_time!r}")
    n_steps = (stop_time - start_time) / step
    if not n_steps < MAX_STEPS:
        raise ValueError(f"stop_time - start_time = {stop_time - start_time} over step = {step} is more than "
                         f"{MAX_STEPS:.0e} steps")
    n_steps = int(round(n_steps))
    if n_steps < 1 or abs(start_time + n_steps * step - stop_time) > 1e-9 * max(1.0, abs(stop_time)):
        raise ValueError(f"stop_time - start_time = {stop_time - start_time} is not a multiple of step = {step}")
    return n_steps


def reached(t, at, step):
    """Whether the communication point t (a number or an array) is at or past the time `at` of
    a set-point step, within 1e-9 of a grid step h (a point computed as t0 + k h may fall an
    ulp short of `at`)."""
    return t >= at - 1e-9 * step


def step_reference(initial, set_point, step):
    """theta1_ref(t): the step (value, at) from initial, or initial throughout without one."""
    if set_point is None:
        return lambda t: initial
    value, at = float(set_point[0]), float(set_point[1])
    return lambda t: value if reached(t, at, step) else initial


def set_points(time, initial, set_point, step):
    """theta1_ref at each communication point of `time` (step_reference, as one array operation)."""
    values = np.full(len(time), float(initial))
    if set_point is not None:
        values[reached(time, float(set_point[1]), step)] = float(set_point[0])
    return values


def run_settings(ordering, step, start_time, stop_time, set_point, plant_values, controller_values,
                 reference_parameters=None, rig=None, design=None):
    """Result.settings: what the run was asked for (design: the design method's name, once the
    controller has said which it used)."""
    settings = {
        "design": design,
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
    return settings


def loop_result(time, outputs, calculated, parameters, log, settings, set_point):
    """The Result of a run of the loop: its outputs per component ({"plant": structured array,
    "controller": ..., ["reference": ...]}), every calculated parameter ("component.name"), every
    parameter after initialization, the log, the settings and theta1_ref at each point; the
    gains and closed-loop poles read from the controller's calculated parameters."""
    return Result(
        time=time,
        plant=outputs["plant"],
        controller=outputs["controller"],
        gains=np.array([calculated[f"controller.K{i}"] for i in range(1, 5)]),
        closed_loop_poles=np.array([complex(calculated[f"controller.cl_re_{i}"], calculated[f"controller.cl_im_{i}"])
                                    for i in range(1, 5)]),
        calculated=calculated,
        settings=settings,
        log=log,
        parameters=parameters,
        set_point=set_point,
        outputs=outputs,
    )
