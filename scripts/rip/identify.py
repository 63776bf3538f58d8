"""Parameter identification: fit plant parameters to measured runs, and compare a measured run
with the simulation (docs/identification.md).

    from rip import identify
    run = identify.read_csv("swing.csv", columns={"theta1": "-phi"}, degrees=True)
    fit = identify.fit([run], ["b1", "tau_c1", ("J2", 2e-4, 0, 1e-2)], rig="qube-servo-2")
    fit.estimates, fit.standard_errors, fit.warnings
    identify.write_outputs(fit, "out/identify")

The model of a run is the plant FMU alone, driven through the measured voltage (held between
the samples) from the measured initial angles at rest, or from a fitted initial state, and
sampled at the measured times (any rate, not necessarily uniform). The residuals are the
simulated minus the measured angles; the fit is nonlinear least squares (scipy's trust-region
reflective method with bounds) whose Jacobian is computed by forward differences, all
perturbed runs of one Jacobian in one call of the native engine. The fmpy engine makes the
same FMI calls and gives the same numbers bit for bit.
"""

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .engine import whole
from .identification_outputs import ANGLES, write_outputs
from .master import PLANT_FMU, ROOT, SimulationError

CHANNELS = ANGLES + ("u",)
STATE0 = ("theta1_0", "theta2_0", "omega1_0", "omega2_0")
ENGINES = ("native", "fmpy")
# The model's sensors are ideal: the fit compares the true angles with the measured ones.
IDEAL_SENSORS = {"noise_std_1": 0.0, "noise_std_2": 0.0, "encoder_counts": 0}
FD_STEP = 1e-6  # relative forward-difference step of the Jacobian (the plant solves to 1e-12)
# Singular-value ratios of the relative sensitivity matrix below which parameters are reported
# as not identifiable (structural: only rounding separates them) and as ill-conditioned.
UNIDENTIFIABLE = 1e-7
ILL_CONDITIONED = 1e-4
# Parameters that enter the equations only in combinations (docs/model.md): the hint printed
# when the data cannot tell them apart.
KNOWN_COMBINATIONS = (
    ({"Kt", "Rm"}, "Kt and Rm enter only through Kt/Rm (and Kb Kt/Rm): only their ratio is determined"),
    ({"Kb", "Kt", "Rm"}, "the motor enters only through Kt/Rm and Kb Kt/Rm: Kt, Rm and Kb cannot all be fitted"),
    ({"b1", "Kb"}, "with the voltage at 0 the arm's damping is b1 + Kb Kt/Rm: b1 and Kb enter only through it"),
    ({"b1", "Kt"}, "with the voltage at 0 the arm's damping is b1 + Kb Kt/Rm: b1 and Kt enter only through it"),
    ({"b1", "Rm"}, "with the voltage at 0 the arm's damping is b1 + Kb Kt/Rm: b1 and Rm enter only through it"),
    ({"J1", "l1"}, "J1 and l1 enter only through J1 + m2 l1^2 here (the pendulum's coupling m2 l1 c2 is not seen)"),
    ({"J1", "m2"}, "J1 and m2 enter only through J1 + m2 l1^2 here"),
)


class IdentificationError(ValueError):
    """Bad input or a model that cannot be simulated; the message says which and why."""


# ---------------------------------------------------------------------------
# Measured runs


@dataclass
class Measurement:
    """One measured run in the FMU's conventions: time (s), angles (rad, theta2 = 0 upright, not
    wrapped), the applied voltage u (V, zeros when the file has none)."""

    name: str
    time: np.ndarray
    angles: dict  # "theta1" and/or "theta2" -> array
    u: np.ndarray
    has_u: bool = True

    @property
    def samples(self):
        return len(self.time)


def _column_spec(spec):
    """'-phi' -> (-1, 'phi'); 'theta' -> (1, 'theta')."""
    spec = spec.strip()
    if spec.startswith("-"):
        return -1.0, spec[1:].strip()
    return 1.0, spec.lstrip("+").strip()


def read_csv(path, columns=None, time_column=None, degrees=False, hanging=False, wrapped=False, offsets=None):
    """A measured run from a CSV file with a header row.

    columns: {FMU name: CSV column} for theta1, theta2 and u, a leading '-' flipping the sign
      (e.g. {"theta1": "-phi"}); a name not given is looked for as itself.
    time_column: the time column in s (default: 'time', else 't').
    degrees: the angle columns are in degrees. offsets: {FMU name: the column's value at the
      FMU's zero}, in the column's units (subtracted before the sign and unit).
    hanging: the pendulum column reads 0 hanging down (the FMU's theta2 = pi).
    wrapped: the angle columns are wrapped into one turn (they are unwrapped).
    """
    import pandas as pd

    path = Path(path)
    if not path.is_file():
        raise IdentificationError(f"{path}: no such file")
    try:
        table = pd.read_csv(path, skipinitialspace=True)
    except pd.errors.EmptyDataError:
        raise IdentificationError(f"{path}: the file is empty") from None
    except (pd.errors.ParserError, UnicodeDecodeError) as e:
        raise IdentificationError(f"{path}: not a CSV file ({e})") from None
    table.columns = [str(c).strip() for c in table.columns]
    if len(table) == 0:
        raise IdentificationError(f"{path}: the file has a header but no rows")
    columns = dict(columns or {})
    offsets = dict(offsets or {})
    for name in list(columns) + list(offsets):
        if name not in CHANNELS:
            raise IdentificationError(f"column mapping {name!r}: the FMU's names are {', '.join(CHANNELS)}")
    available = list(table.columns)

    def numeric(column, what):
        values = pd.to_numeric(table[column], errors="coerce").to_numpy(dtype=float)
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            row = int(bad[0])
            raise IdentificationError(f"{path}: column {column!r} ({what}), data row {row + 1}: "
                                      f"{table[column].iloc[row]!r} is not a finite number")
        return values

    if time_column is None:
        time_column = next((c for c in ("time", "t") if c in available), None)
        if time_column is None:
            raise IdentificationError(f"{path}: no time column ('time' or 't'; name it with --time-column); "
                                      f"the columns are {', '.join(available)}")
    elif time_column not in available:
        raise IdentificationError(f"{path}: no time column {time_column!r}; the columns are {', '.join(available)}")
    time = numeric(time_column, "time")
    if len(time) < 3:
        raise IdentificationError(f"{path}: {len(time)} samples; a run needs at least 3")
    steps = np.diff(time)
    if np.any(steps <= 0):
        k = int(np.flatnonzero(steps <= 0)[0])
        raise IdentificationError(f"{path}: time must increase: data row {k + 2} has t = {time[k + 1]:g} after "
                                  f"t = {time[k]:g}")

    angles, u, has_u = {}, np.zeros_like(time), False
    for name in CHANNELS:
        explicit = name in columns
        sign, column = _column_spec(columns.get(name, name))
        if column not in available:
            if explicit:
                import difflib

                close = difflib.get_close_matches(column, available, n=3)
                hint = f" (did you mean {', '.join(close)}?)" if close else ""
                raise IdentificationError(f"{path}: no column {column!r} for {name}{hint}; the columns are "
                                          f"{', '.join(available)}")
            continue
        values = numeric(column, name) - float(offsets.get(name, 0.0))
        if name == "u":
            u, has_u = sign * values, True
            continue
        values = sign * (np.radians(values) if degrees else values)
        if wrapped:
            values = np.unwrap(values)
        if name == "theta2" and hanging:
            values = values + np.pi
        angles[name] = values
    if not angles:
        raise IdentificationError(f"{path}: no angle column (theta1 or theta2; map yours with --column "
                                  f"theta1=NAME); the columns are {', '.join(available)}")
    return Measurement(path.stem, time, angles, u, has_u)


def looks_wrapped(m):
    """The angle channels whose sample-to-sample jumps look like a wrap (close to a full turn)."""
    return [n for n, a in m.angles.items() if np.any(np.abs(np.diff(a)) > 1.5 * np.pi)]


# ---------------------------------------------------------------------------
# The model of a run: the plant FMU alone through the measured voltage


class PlantReplay:
    """Simulates measured runs with the plant FMU on one engine ('native' or 'fmpy')."""

    def __init__(self, engine="native", plant_fmu=PLANT_FMU):
        if engine not in ENGINES:
            raise IdentificationError(f"engine {engine!r}: must be one of {', '.join(ENGINES)}")
        self.engine = engine
        self.plant_fmu = Path(plant_fmu)
        if not self.plant_fmu.is_file():
            raise FileNotFoundError(f"{self.plant_fmu} is missing: run ./scripts/build first")
        if engine == "native":
            from . import native  # noqa: F401  (the extension's build hint)
            import rip_cosim

            self._system = rip_cosim.System.from_fmus([("plant", str(self.plant_fmu.resolve()))], [], name="plant")

    def run(self, measurement, parameter_sets, record=ANGLES):
        """One array (samples x len(record)) per parameter set ({name: value}), or the error message
        (str) of a set the FMU refused."""
        times = [float(t) for t in measurement.time]
        inputs = [("u", [float(x) for x in measurement.u])]
        if self.engine == "native":
            outs = self._system.replay("plant", times, inputs, [list(_items(p)) for p in parameter_sets],
                                       list(record))
            return [o["error"] if o["error"] is not None
                    else np.frombuffer(o["values"], dtype=np.float64).reshape(len(times), len(record))
                    for o in outs]
        return [self._fmpy(times, inputs, p, record) for p in parameter_sets]

    def _fmpy(self, times, inputs, parameters, record):
        from fmpy.fmi1 import FMICallException

        from .master import Instance, load

        inst = Instance(load(self.plant_fmu), "plant")
        try:
            inst.instantiate(times[0])
            for name, value in parameters.items():
                inst.set_start(name, value)
            inst.fmu.enterInitializationMode()
            inst.fmu.exitInitializationMode()
            u_vr = inst.vr([n for n, _ in inputs])
            rec_vr = inst.vr(record)
            out = np.empty((len(times), len(record)))
            for k, t in enumerate(times):
                inst.fmu.setReal(u_vr, [values[k] for _, values in inputs])
                out[k] = inst.fmu.getReal(rec_vr)
                if k + 1 < len(times):
                    inst.fmu.doStep(t, times[k + 1] - t)
            return out
        except (FMICallException, SimulationError, KeyError, ValueError) as e:
            return f"{e} {' '.join(inst.log)}".strip()
        finally:
            inst.free()


def _items(parameters):
    return [("plant", k, v) for k, v in parameters.items()]


# ---------------------------------------------------------------------------
# The fit


@dataclass
class Free:
    """A fitted parameter: FMU name, start value and bounds; run is the index of the measured run
    for an initial state (None for a plant parameter)."""

    name: str
    start: float | None = None
    lower: float = -math.inf
    upper: float = math.inf
    run: int | None = None

    @property
    def label(self):
        return self.name if self.run is None else f"{self.name}[{self.run}]"


def parse_free(spec):
    """'tau_c1', 'J2=0.0002', 'J2=0.0002:0:0.01' or ('J2', 2e-4, 0, 1e-2) -> Free."""
    if isinstance(spec, Free):
        return spec
    if isinstance(spec, tuple | list):
        name, *rest = spec
        start = rest[0] if rest else None
        lower, upper = (rest[1], rest[2]) if len(rest) >= 3 else (-math.inf, math.inf)
        return Free(str(name), None if start is None else float(start), float(lower), float(upper))
    name, _, values = str(spec).partition("=")
    name = name.strip()
    if not values:
        return Free(name)
    parts = values.split(":")
    if len(parts) not in (1, 3):
        raise IdentificationError(f"--fit {spec!r}: expected NAME, NAME=START or NAME=START:LOWER:UPPER")
    try:
        start = float(parts[0]) if parts[0].strip() else None
        lower = float(parts[1]) if len(parts) == 3 and parts[1].strip() else -math.inf
        upper = float(parts[2]) if len(parts) == 3 and parts[2].strip() else math.inf
    except ValueError:
        raise IdentificationError(f"--fit {spec!r}: START, LOWER and UPPER must be numbers") from None
    return Free(name, start, lower, upper)


@dataclass
class Fit:
    """What a fit (or a validation, with no free parameter) found."""

    runs: list
    free: list
    base: dict  # the plant's values before the fit (rig, --set)
    estimates: dict
    standard_errors: dict
    intervals: dict  # label -> (low, high), 95 %
    correlation: np.ndarray
    cost: float  # sum of squared angle residuals (rad^2)
    simulated: list  # per run: {channel: array}
    fit_percent: list  # per run: {channel: NRMSE fit %}
    warnings: list
    converged: bool
    message: str
    evaluations: int
    engine: str
    rig: str | None = None
    sets: dict = field(default_factory=dict)

    @property
    def parameters(self):
        """The plant's values with the fitted plant parameters (not the initial states)."""
        return {**self.base, **{f.name: self.estimates[f.label] for f in self.free if f.run is None}}


def _plant_base(rig, plant_parameters):
    from . import rigs

    base = {}
    if rig is not None:
        base.update(rigs.parameters(rig)[0])
    base.update(plant_parameters or {})
    return base


def _model_names(plant_fmu):
    from .master import load

    return {v.name: v for v in load(plant_fmu).model_description.modelVariables}


def _check_free(free, runs, base, variables, fit_initial_state):
    plant_free = []
    for f in free:
        var = variables.get(f.name)
        if f.name in STATE0:
            raise IdentificationError(f"--fit {f.name}: the initial state is fitted with --fit-initial-state")
        if var is None or var.causality != "parameter" or var.type != "Real":
            import difflib

            names = [n for n, v in variables.items() if v.causality == "parameter" and v.type == "Real"]
            close = difflib.get_close_matches(f.name, names, n=3)
            hint = f" (did you mean {', '.join(close)}?)" if close else ""
            raise IdentificationError(f"--fit {f.name}: not a Real parameter of the plant{hint}")
        if f.name in [p.name for p in plant_free]:
            raise IdentificationError(f"--fit {f.name}: given twice")
        lower = max(f.lower, 0.0 if var.min is not None and float(var.min) >= 0 else -math.inf)
        start = f.start if f.start is not None else float(base.get(f.name, var.start))
        if not lower < f.upper:
            raise IdentificationError(f"--fit {f.name}: the lower bound {lower:g} must be below the upper "
                                      f"bound {f.upper:g}")
        if not (math.isfinite(start) and lower <= start <= f.upper):
            raise IdentificationError(f"--fit {f.name}: start {start:g} must be finite and within the bounds "
                                      f"[{lower:g}, {f.upper:g}]")
        plant_free.append(Free(f.name, start, lower, f.upper))
    states = []
    if fit_initial_state:
        for i, m in enumerate(runs):
            for name, value in zip(STATE0, _initial_state(m, base)):
                states.append(Free(name, value, -math.inf, math.inf, run=i))
    if not plant_free and not states and free:
        raise IdentificationError("nothing to fit")
    return plant_free + states


def _initial_angles(m, base):
    """theta from the first sample, or the plant's value for an unmeasured angle."""
    return [float(m.angles[a][0]) if a in m.angles else float(base.get(f"{a}_0", 0.0)) for a in ANGLES]


def _initial_state(m, base):
    """The start of a fitted initial state: the first sample's angles, omega from the first two
    samples' slope."""
    theta = _initial_angles(m, base)
    dt = m.time[1] - m.time[0]
    omega = [float(m.angles[a][1] - m.angles[a][0]) / dt if a in m.angles else 0.0 for a in ANGLES]
    return theta + omega


def _run_parameters(m, base, free, z_values, run_index, fit_initial_state):
    p = dict(base)
    p.update(IDEAL_SENSORS)
    if not fit_initial_state:
        theta = _initial_angles(m, base)
        p.update({"theta1_0": theta[0], "theta2_0": theta[1], "omega1_0": 0.0, "omega2_0": 0.0})
    for f, v in zip(free, z_values):
        if f.run is None or f.run == run_index:
            p[f.name] = float(v)
    return p


class _Problem:
    """The residual function and its forward-difference Jacobian over all runs."""

    def __init__(self, runs, base, free, replay, fit_initial_state):
        self.runs, self.base, self.free, self.replay = runs, base, free, replay
        self.fit_initial_state = fit_initial_state
        self.scale = np.array([abs(f.start) if f.start else (1e-3 if f.run is None else 1.0) for f in free])
        self.evaluations = 0  # simulations of one run each
        self.failures = []
        self._cache = None  # (z bytes, residuals, simulated runs) of the last point
        self._jacobian = None  # (z bytes, Jacobian) of the last point

    def values(self, z):
        return z * self.scale

    def simulate(self, value_sets):
        """For each set of free values: the list (per run) of simulated arrays, or an error."""
        out = [[None] * len(self.runs) for _ in value_sets]
        for i, m in enumerate(self.runs):
            sets = [_run_parameters(m, self.base, self.free, v, i, self.fit_initial_state) for v in value_sets]
            for j, sim in enumerate(self.replay.run(m, sets)):
                out[j][i] = sim
        self.evaluations += len(value_sets) * len(self.runs)
        return out

    def residuals_of(self, sims):
        parts = []
        for m, sim in zip(self.runs, sims):
            if isinstance(sim, str):
                return None, sim
            for c, name in enumerate(ANGLES):
                if name in m.angles:
                    parts.append(sim[:, c] - m.angles[name])
        return np.concatenate(parts), None

    def residuals(self, z):
        return self._point(z)[1]

    def simulated(self, z):
        """The runs simulated at z (per run: an array, or the error of a refused run)."""
        return self._point(z)[2]

    def _point(self, z):
        key = z.tobytes()
        if self._cache is None or self._cache[0] != key:
            (sims,) = self.simulate([self.values(z)])
            r, error = self.residuals_of(sims)
            if r is None:
                self.failures.append(error)
                r = np.full(self.size, 1e3)  # a refused trial point: far worse than any fit
            self._cache = (key, r, sims)
        return self._cache

    @property
    def size(self):
        return sum(m.samples * len(m.angles) for m in self.runs)

    def steps(self, z, lower, upper):
        h = FD_STEP * np.maximum(np.abs(z), 1.0)
        backward = z + h > upper
        return np.where(backward, -h, h)

    def jacobian(self, z, lower, upper):
        """Forward differences; an initial state's column needs only its own run simulated."""
        key = z.tobytes()
        if self._jacobian is not None and self._jacobian[0] == key:
            return self._jacobian[1]
        r0 = self.residuals(z)
        h = self.steps(z, lower, upper)
        jac = np.zeros((len(r0), len(z)))
        rows, start = [], 0
        for m in self.runs:
            rows.append(slice(start, start + m.samples * len(m.angles)))
            start += m.samples * len(m.angles)
        for run_index, m in enumerate(self.runs):
            columns = [i for i, f in enumerate(self.free) if f.run is None or f.run == run_index]
            sets = []
            for i in columns:
                zi = z.copy()
                zi[i] += h[i]
                sets.append(_run_parameters(m, self.base, self.free, self.values(zi), run_index,
                                            self.fit_initial_state))
            self.evaluations += len(sets)
            for i, sim in zip(columns, self.replay.run(m, sets)):
                if isinstance(sim, str):
                    raise IdentificationError(f"the plant refused a value of {self.free[i].label} near "
                                              f"{self.values(z)[i]:g}: {sim}")
                r = np.concatenate([sim[:, c] - m.angles[a] for c, a in enumerate(ANGLES) if a in m.angles])
                jac[rows[run_index], i] = (r - r0[rows[run_index]]) / h[i]
        self._jacobian = (key, jac)
        return jac


def fit(runs, free=(), rig=None, plant_parameters=None, engine="native", plant_fmu=PLANT_FMU,
        fit_initial_state=False, max_evaluations=200):
    """Fit the free plant parameters (names, 'NAME=START:LOWER:UPPER' strings, tuples or Free) to the
    measured runs; with no free parameter, a validation of the given parameters. Returns a Fit."""
    from scipy import optimize, stats

    runs = list(runs)
    if not runs:
        raise IdentificationError("no measured run given")
    try:
        max_evaluations = whole("max_evaluations", max_evaluations)
    except ValueError as e:
        raise IdentificationError(str(e)) from None
    base = _plant_base(rig, plant_parameters)
    variables = _model_names(plant_fmu)
    for name in base:
        if name not in variables:
            raise IdentificationError(f"plant.{name}: the plant has no such parameter")
    free = [parse_free(f) for f in free]
    for f in free:
        if f.name in (plant_parameters or {}):
            raise IdentificationError(f"--fit {f.name}: --set plant.{f.name} holds it at "
                                      f"{plant_parameters[f.name]!r}; to start the fit there, give "
                                      f"--fit {f.name}={plant_parameters[f.name]!r}")
    free = _check_free(free, runs, base, variables, fit_initial_state)
    replay = PlantReplay(engine, plant_fmu)
    problem = _Problem(runs, base, free, replay, fit_initial_state)
    warnings = []
    for m in runs:
        wrapped = looks_wrapped(m)
        if wrapped:
            warnings.append(f"{m.name}: {', '.join(wrapped)} jump by nearly a full turn between samples: if the "
                            f"angles are wrapped, pass --wrapped")
    n, p = problem.size, len(free)
    z0 = np.array([f.start for f in free]) / problem.scale if free else np.zeros(0)
    lower = np.array([f.lower for f in free]) / problem.scale if free else np.zeros(0)
    upper = np.array([f.upper for f in free]) / problem.scale if free else np.zeros(0)
    converged, message = True, "validation: nothing fitted"
    if free:
        if n <= p:
            raise IdentificationError(f"{n} measured samples for {p} free values: the fit needs more samples")
        problem.residuals(z0)
        if problem.failures:
            raise IdentificationError(f"the plant cannot be simulated with the start values: {problem.failures[-1]}")
        solution = optimize.least_squares(
            problem.residuals, z0, jac=lambda z: problem.jacobian(z, lower, upper), bounds=(lower, upper),
            method="trf", x_scale="jac", max_nfev=max_evaluations, xtol=1e-10, ftol=1e-12, gtol=1e-10)
        z = solution.x
        converged = solution.status > 0
        message = solution.message
        if not converged:
            warnings.append(f"the fit stopped without converging after {solution.nfev} evaluations "
                            f"({solution.message}): the estimates are the last iterate")
    else:
        z = z0
    r = problem.residuals(z)
    if problem.failures and not free:
        raise IdentificationError(f"the plant cannot be simulated with these parameters: {problem.failures[-1]}")
    values = problem.values(z)
    cost = float(np.sum(r * r))

    estimates, errors, intervals = {}, {}, {}
    correlation = np.zeros((p, p))
    if free:
        # d r / d value at the solution (the optimizer's last Jacobian, when it was taken there)
        jac = problem.jacobian(z, lower, upper) / problem.scale
        dof = n - p
        sigma2 = cost / dof
        rel = jac * values  # d r / d ln(value): the relative sensitivities
        norms = np.linalg.norm(jac, axis=0)
        u_, s, vt = np.linalg.svd(jac / np.where(norms > 0, norms, 1.0), full_matrices=False)
        cov = sigma2 * (vt.T / np.where(s > s[0] * 1e-15, s, np.inf) ** 2) @ vt
        cov = cov / np.outer(np.where(norms > 0, norms, 1.0), np.where(norms > 0, norms, 1.0))
        t = float(stats.t.ppf(0.975, dof))
        for i, f in enumerate(free):
            se = math.sqrt(max(cov[i, i], 0.0)) if norms[i] > 0 else math.inf
            estimates[f.label], errors[f.label] = float(values[i]), se
            intervals[f.label] = (float(values[i] - t * se), float(values[i] + t * se))
        se = np.sqrt(np.maximum(np.diag(cov), 0.0))
        with np.errstate(invalid="ignore", divide="ignore"):
            correlation = np.where(np.outer(se, se) > 0, cov / np.outer(se, se), np.nan)
        warnings += _identifiability(free, rel, values)
        for i, f in enumerate(free):
            if values[i] <= f.lower + 1e-9 * max(abs(f.lower), 1e-12) or values[i] >= f.upper - 1e-9 * abs(f.upper):
                warnings.append(f"{f.label} = {values[i]:g} ended on its bound: the interval assumes it is inside")
    sims = problem.simulated(z)
    simulated, fits = [], []
    for m, sim in zip(runs, sims):
        simulated.append({a: sim[:, c] for c, a in enumerate(ANGLES)})
        fits.append({a: nrmse_fit(m.angles[a], sim[:, c]) for c, a in enumerate(ANGLES) if a in m.angles})
        for a in m.angles:
            residual = sim[:, ANGLES.index(a)] - m.angles[a]
            rho = lag1(residual)
            limit = max(3.0 / math.sqrt(len(residual)), 0.3)
            if rho > limit:
                warnings.append(f"{m.name}: the residual of {a} shows structure the model lacks (lag-1 "
                                f"autocorrelation {rho:.2f}; white residuals stay below {limit:.2f})")
    return Fit(runs=runs, free=free, base=base, estimates=estimates, standard_errors=errors, intervals=intervals,
               correlation=correlation, cost=cost, simulated=simulated, fit_percent=fits, warnings=warnings,
               converged=converged, message=str(message), evaluations=problem.evaluations,
               engine=engine,
               rig=None if rig is None else str(rig))


def _identifiability(free, rel, values):
    """Warnings for parameters the data cannot tell apart (the relative sensitivities' SVD)."""
    warnings = []
    norms = np.linalg.norm(rel, axis=0)
    for i, f in enumerate(free):
        if norms[i] == 0:
            warnings.append(f"{f.label} does not change the simulated angles at all: the data cannot determine it")
    keep = np.flatnonzero(norms > 0)
    if len(keep) < 2:
        return warnings
    scaled = rel[:, keep] / norms[keep]
    _, s, vt = np.linalg.svd(scaled, full_matrices=False)
    ratio = s[-1] / s[0]
    if ratio >= ILL_CONDITIONED:
        return warnings
    v = vt[-1]
    involved = [int(keep[j]) for j in np.flatnonzero(np.abs(v) > 0.1 * np.max(np.abs(v)))]
    names = [free[i].label for i in involved]
    direction = " ".join(f"{v[list(keep).index(i)]:+.2f} dln({free[i].label})" for i in involved)
    kind = "cannot tell apart" if ratio < UNIDENTIFIABLE else "can hardly tell apart (ill-conditioned)"
    text = (f"the data {kind} {', '.join(names)}: along the relative change {direction} the simulated angles "
            f"do not change (smallest to largest singular value of the sensitivities {ratio:.1e})")
    hint = next((h for combo, h in KNOWN_COMBINATIONS if combo == {free[i].name for i in involved}), None)
    if hint:
        text += f"; {hint}"
    text += "; fix all but one of them (--set) or add data that separates them"
    warnings.append(text)
    return warnings


def nrmse_fit(measured, simulated):
    """MATLAB compare's fit: 100 (1 - |y - y_sim| / |y - mean(y)|), in percent."""
    spread = np.linalg.norm(measured - np.mean(measured))
    if spread == 0:
        return math.nan
    return float(100.0 * (1.0 - np.linalg.norm(measured - simulated) / spread))


def lag1(x):
    x = x - np.mean(x)
    d = float(np.dot(x, x))
    return 0.0 if d == 0 else float(np.dot(x[1:], x[:-1]) / d)


# ---------------------------------------------------------------------------
# Synthetic measurements (the tests' data and the README's example)


# The longest synthetic run (a week at 20 Hz): each sample is held in memory several times over.
MAX_SAMPLES = 10**7


def synthesize(duration=40.0, rate=20.0, rig=None, plant_parameters=None, voltage=None, x0=(0.0, 0.0, 0.0, 0.0),
               seed=1, engine="native", plant_fmu=PLANT_FMU, times=None):
    """A measured run made with the hardware-true plant: the encoders and noise of plant_parameters
    (or of the rig) sampled at `rate` Hz (or at `times`), under voltage(t) (V; None: 0) held
    between the samples. Returns a Measurement of the measured angles (theta1_meas, theta2_meas)
    and the applied voltage."""
    if times is None:
        for name, value, unit in (("duration", duration, "s"), ("rate", rate, "Hz")):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} = {value!r}: must be a finite number of {unit} > 0")
        samples = int(round(duration * rate)) + 1
        if not 2 <= samples <= MAX_SAMPLES:
            raise ValueError(f"duration = {duration:g} s at rate = {rate:g} Hz: {samples} samples, must be 2 to "
                             f"{MAX_SAMPLES:.0e}")
        times = np.arange(samples) / rate
    times = np.asarray(times, dtype=float)
    u = np.zeros_like(times) if voltage is None else np.array([float(voltage(t)) for t in times])
    p = _plant_base(rig, plant_parameters)
    p.update({f"{s}": float(v) for s, v in zip(STATE0, x0)})
    p.setdefault("noise_seed", int(seed))
    blank = Measurement("synthetic", times, {}, u)
    (out,) = PlantReplay(engine, plant_fmu).run(blank, [p], record=("theta1_meas", "theta2_meas", "u_applied"))
    if isinstance(out, str):
        raise IdentificationError(f"the plant refused the synthetic run: {out}")
    return Measurement("synthetic", times, {"theta1": out[:, 0].copy(), "theta2": out[:, 1].copy()},
                       out[:, 2].copy(), has_u=voltage is not None)


def write_csv(m, path):
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    names = ["time", *m.angles, *(["u"] if m.has_u else [])]
    data = np.column_stack([m.time, *m.angles.values(), *([m.u] if m.has_u else [])])
    np.savetxt(path, data, delimiter=",", header=",".join(names), comments="", fmt="%.17g")
    return path


# ---------------------------------------------------------------------------
# Command line: python -m rip identify | validate | synthesize

EXAMPLES = """\
examples:
  python -m rip synthesize --rig qube-servo-2 --set plant.tau_c1=0.002 --x0 0 3.0 0 0 --out runs/swing.csv
  python -m rip identify --data runs/swing.csv --rig qube-servo-2 --fit b1 --fit b2 --fit tau_c1 --out out/identify
  python -m rip identify --data run.csv --column theta1=-phi --column theta2=alpha --degrees --hanging \\
      --fit J2=0.0002:0:0.01 --fit b2 --out out/identify
  python -m rip validate --data runs/swing.csv --rig out/identify/identified.ssv --out out/validate
"""


def _parser(command):
    import argparse

    from .sweep import whole_number

    descriptions = {
        "identify": "Fit plant parameters to measured runs by nonlinear least squares on the plant FMU.",
        "validate": "Compare measured runs with the simulation of given parameters (no fit).",
        "synthesize": "Make a measured run with the hardware-true plant (encoders, noise, friction) as a CSV.",
    }
    p = argparse.ArgumentParser(prog=f"python -m rip {command}", description=descriptions[command], epilog=EXAMPLES,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--rig", help="a preset (paper, qube-servo-2, qube-servo-3, srv02-rotpen) or a .ssv parameter "
                                 "set; --set overrides it")
    p.add_argument("--set", action="append", default=[], metavar="plant.NAME=VALUE",
                   help="a plant parameter held at VALUE (repeatable; a --fit parameter is refused: give its "
                        "start as --fit NAME=START)")
    p.add_argument("--engine", choices=ENGINES, default="native",
                   help="native (default, fast) or fmpy (the reference; the same numbers)")
    if command == "synthesize":
        p.add_argument("--duration", type=float, default=40.0, help="length of the run in s (default 40)")
        p.add_argument("--rate", type=float, default=20.0, help="sampling rate in Hz (default 20)")
        p.add_argument("--x0", nargs=4, type=float, default=[0.0, 0.0, 0.0, 0.0],
                       metavar=("THETA1", "THETA2", "OMEGA1", "OMEGA2"), help="initial state (default at rest, upright)")
        p.add_argument("--square", nargs=2, type=float, metavar=("VOLTS", "PERIOD"),
                       help="drive the motor with a square wave of +-VOLTS and PERIOD s (default: no voltage)")
        p.add_argument("--seed", type=int, default=1, help="noise seed (default 1)")
        p.add_argument("--out", type=Path, required=True, help="CSV file to write")
        return p
    p.add_argument("--data", action="append", required=True, type=Path, metavar="RUN.csv",
                   help="a measured run (repeatable): a time column and any of the angles and the voltage")
    p.add_argument("--column", action="append", default=[], metavar="FMU=[-]CSV",
                   help="map a CSV column onto theta1, theta2 or u, '-' flipping its sign (e.g. theta1=-phi)")
    p.add_argument("--time-column", help="the time column, in s (default: time, else t)")
    p.add_argument("--degrees", action="store_true", help="the angle columns are in degrees")
    p.add_argument("--offset", action="append", default=[], metavar="FMU=VALUE",
                   help="the column's value at the FMU's zero, in the column's units (e.g. theta1=12.5)")
    p.add_argument("--hanging", action="store_true", help="the pendulum column reads 0 hanging down")
    p.add_argument("--wrapped", action="store_true", help="the angle columns are wrapped into one turn")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    if command == "identify":
        p.add_argument("--fit", action="append", required=True, metavar="NAME[=START[:LOWER:UPPER]]",
                       help="a plant parameter to fit (repeatable), e.g. tau_c1 or J2=0.0002:0:0.01")
        p.add_argument("--fit-initial-state", action="store_true",
                       help="fit each run's initial state too (default: the first sample's angles, at rest)")
        p.add_argument("--max-evaluations", type=lambda text: whole_number(text, "must be a whole number >= 1"),
                       default=200,
                       help="limit of the optimizer (default 200)")
    return p


def _pairs(parser, items, option, prefix=None):
    from .__main__ import _value

    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        if prefix is not None:
            fmu, dot, name = name.partition(".")
            if fmu != prefix or not dot:
                parser.error(f"{option} {item!r}: expected {prefix}.NAME=VALUE")
        if not sep or not name.strip():
            parser.error(f"{option} {item!r}: expected NAME=VALUE")
        out[name.strip()] = _value(value.strip()) if prefix else value.strip()
    return out


def main(argv):
    import sys

    command, argv = argv[0], list(argv[1:])
    parser = _parser(command)
    args = parser.parse_args(argv)
    plant = _pairs(parser, args.set, "--set", prefix="plant")
    try:
        if command == "synthesize":
            voltage = None
            if args.square:
                volts, period = args.square
                if not (math.isfinite(period) and period > 0):
                    parser.error(f"--square {volts:g} {period:g}: the PERIOD must be a finite number of s > 0")
                voltage = lambda t: volts if (t % period) < period / 2 else -volts  # noqa: E731
            m = synthesize(args.duration, args.rate, args.rig, plant, voltage, args.x0, args.seed, args.engine)
            path = write_csv(m, args.out)
            print(f"wrote {path}: {m.samples} samples of {', '.join(m.angles)}{', u' if m.has_u else ''}")
            return 0
        columns = _pairs(parser, args.column, "--column")
        offsets = {}
        for name, value in _pairs(parser, args.offset, "--offset").items():
            try:
                offsets[name] = float(value)
            except ValueError:
                parser.error(f"--offset {name}={value}: VALUE must be a number, in the column's units")
        runs = [read_csv(d, columns, args.time_column, args.degrees, args.hanging, args.wrapped, offsets)
                for d in args.data]
        free = args.fit if command == "identify" else []
        result = fit(runs, free, args.rig, plant, args.engine,
                     fit_initial_state=getattr(args, "fit_initial_state", False),
                     max_evaluations=getattr(args, "max_evaluations", 200))
        text = write_outputs(result, args.out, command=" ".join(["python -m rip", command, *argv]))
    except (IdentificationError, ValueError, OSError) as e:  # OSError: a file or folder that cannot be
        print(f"error: {e}", file=sys.stderr)                  # read or written, named in its message
        return 2
    print(text)
    print(f"Results in {args.out}/: report.md, estimates.json, fit.png"
          + (", identified.ssv" if command == "identify" else ""))
    return 0 if result.converged else 1


__all__ = ["Measurement", "read_csv", "fit", "Fit", "synthesize", "write_outputs", "IdentificationError", "ROOT"]


def bench(argv=None):
    """python -m rip.identify: the benchmark of a fit (printed figures, not a test). A 40 s free
    swing of the QUBE-Servo 2 with Coulomb friction sampled at 20 Hz, four free parameters
    (b1, b2, tau_c1, tau_c2) and the initial state, fitted on the native engine and on fmpy, side by
    side in one run."""
    import argparse
    import time

    parser = argparse.ArgumentParser(prog="python -m rip.identify", description=bench.__doc__.split(".")[0])
    parser.add_argument("--skip-fmpy", action="store_true", help="only the native engine")
    args = parser.parse_args(argv)
    truth = {"tau_c1": 2e-4, "tau_c2": 1e-5, "b1": 1e-4, "b2": 2e-5, "omega_c": 1e-3,
             "noise_std_1": 1e-3, "noise_std_2": 1e-3}
    data = synthesize(40.0, 20.0, rig="qube-servo-2", plant_parameters=truth, x0=(0, np.pi - 1.0, 0, 0), seed=11)
    free = ["b1=1e-3", "b2=1e-4", "tau_c1=1e-3", "tau_c2=1e-4"]
    print(f"40 s at 20 Hz ({data.samples} samples), free: b1 b2 tau_c1 tau_c2 and the initial state; "
          f"omega_c = {truth['omega_c']:g} rad/s")
    print(f"{'engine':8s} {'wall (s)':>9s} {'simulations':>12s} {'ms each':>8s}  estimates (truth: "
          + ", ".join(f"{k} {truth[k]:g}" for k in ("b1", "b2", "tau_c1", "tau_c2")) + ")")
    for engine in ENGINES if not args.skip_fmpy else ("native",):
        start = time.perf_counter()
        f = fit([data], free, rig="qube-servo-2", plant_parameters={"omega_c": truth["omega_c"]}, engine=engine,
                fit_initial_state=True)
        wall = time.perf_counter() - start
        shown = ", ".join(f"{k} {f.estimates[k]:.4g}" for k in ("b1", "b2", "tau_c1", "tau_c2"))
        print(f"{engine:8s} {wall:9.2f} {f.evaluations:12d} {1e3 * wall / f.evaluations:8.1f}  {shown}"
              + ("" if f.converged else "  (did not converge)"))
    print("target: <= 30 s wall for the native fit on 2 cores")


if __name__ == "__main__":
    bench()
