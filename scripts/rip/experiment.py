"""The paper's experiment: FSF and discrete LQR Q1..Q3 from x0, and its three claims.

The claims (docs/model.md, section 8) are evaluated from the metrics each time;
nothing here knows whether they hold.
"""

import time
from dataclasses import dataclass, field

import numpy as np

from . import metrics, paper
from .master import StepRefused, simulate


@dataclass
class Run:
    label: str  # "FSF", "LQR Q1", ...
    stem: str  # file name stem: "fsf", "dlqr_q1", ...
    kwargs: dict  # the simulate() arguments
    result: object = None
    metrics: dict = field(default_factory=dict)
    error: str = ""  # why the run ended early (a refused step); its result holds the run so far


@dataclass
class Claim:
    statement: str
    holds: bool
    evidence: str


def run_all(runs, progress=print):
    """Simulate and measure each Run in turn, reporting progress. A run that an FMU stops
    (a refused step) keeps its partial result and its error; the others still run."""
    for i, run in enumerate(runs, start=1):
        start = time.perf_counter()
        progress(f"[{i}/{len(runs)}] {run.label}: {describe(run.kwargs)} ...")
        try:
            run.result = simulate(**run.kwargs)
        except StepRefused as e:
            run.result, run.error = e.result, str(e)
        run.metrics = metrics.compute(run.result)
        if run.error:  # a run cut short has no transient to measure
            for key in run.metrics:
                if key.removeprefix("theta1_").removeprefix("theta2_") in metrics.TRANSIENT_KEYS:
                    run.metrics[key] = float("nan")
        settled = "settled" if run.metrics["settled"] else "NOT settled"
        progress(
            f"      K = {np.array2string(run.result.gains, precision=5)}, {settled} "
            f"(the run took {time.perf_counter() - start:.1f} s of wall time)"
        )
        for line in outcome(run) + design_mismatch(run.result):
            progress(f"      {line}")
    return runs


# FMU log lines an outcome shows (the Result's log holds all of them).
SHOWN_LOG_LINES = 5


def outcome(run):
    """What went wrong in a run, one sentence each (empty when nothing did): the FMUs' warnings
    and discards first, then how the run ended."""
    log = list(run.result.log) if run.result is not None else []
    # the refusal that ended the run is said once, with the error
    log = [line for line in log if not (run.error and line.split("] ", 1)[-1] in run.error)]
    lines = [f"FMU log: {line}" for line in log[:SHOWN_LOG_LINES]]
    if len(log) > SHOWN_LOG_LINES:
        lines.append(f"... and {len(log) - SHOWN_LOG_LINES} more FMU log lines (in the run's Result.log)")
    if run.error:
        lines.append(f"the run ended early: {run.error}")
    if np.isfinite(run.metrics.get("fell_at", np.nan)):
        lines.append(f"the pendulum fell at t = {run.metrics['fell_at']:.4g} s (|theta2| reached pi/2)")
    if np.isfinite(run.metrics.get("diverged_at", np.nan)):
        lines.append(f"the run diverged at t = {run.metrics['diverged_at']:.4g} s "
                     f"(|omega| > {metrics.DIVERGED_RATE:g} rad/s)")
    return lines


# Plant parameters that the controller's design model repeats under the same name.
DESIGN_MODEL = tuple(paper.DESIGN_MODEL)


def design_mismatch(result):
    """Plant parameters the controller's design model does not share, as sentences: the
    run is then a robustness test (the gain is designed on another plant)."""
    p = result.parameters
    differ = [n for n in DESIGN_MODEL if f"plant.{n}" in p and f"controller.{n}" in p
              and p[f"plant.{n}"] != p[f"controller.{n}"]]
    return [f"note: the controller designs on {n} = {p[f'controller.{n}']:g}, the plant has {p[f'plant.{n}']:g} "
            f"(set controller.{n} too for a design on the same plant)" for n in differ]


def describe(kwargs):
    """A one-line account of a scenario."""
    parts = [kwargs.get("design") or "dlqr (controller default)"]
    if kwargs.get("rig") is not None:
        parts.insert(0, f"rig {kwargs['rig']}")
    if kwargs.get("poles") is not None:
        parts.append("poles " + " ".join(f"{complex(p):g}".strip("()") for p in kwargs["poles"]))
    if kwargs.get("q") is not None:
        parts.append("Q = diag(" + ", ".join(f"{v:g}" for v in kwargs["q"]) + ")")
    if kwargs.get("r") is not None:
        parts.append(f"R = {kwargs['r']:g}")
    if kwargs.get("gains") is not None:
        parts.append("K = " + " ".join(f"{v:g}" for v in kwargs["gains"]))
    if kwargs.get("x0") is not None:
        parts.append("x0 = [" + ", ".join(f"{v:g}" for v in kwargs["x0"]) + "]")
    parts.append(f"{kwargs.get('stop_time', 10.0):g} s, step {kwargs.get('step', 1e-3):g} s")
    if kwargs.get("set_point") is not None:
        parts.append("set-point {:g} rad at {:g} s".format(*kwargs["set_point"]))
    if kwargs.get("ordering", "gauss-seidel") != "gauss-seidel":
        parts.append(kwargs["ordering"])
    if kwargs.get("engine") is not None:
        parts.append(f"{kwargs['engine']} engine")
    return ", ".join(parts)


def paper_runs(x0=paper.X0, stop_time=paper.STOP_TIME, step=1e-3, ordering="gauss-seidel", plant_parameters=None,
               controller_parameters=None, set_point=None, rig=None, engine=None):
    """The four runs of Tables 3 and 4, optionally with another x0, horizon, step, parameters, set-point,
    rig preset or engine ('fmpy', the default, or 'native': the same numbers, bit for bit)."""
    runs = []
    for label, stem, kw in paper.scenarios():
        kw = dict(kw, x0=x0, stop_time=stop_time, step=step, ordering=ordering, set_point=set_point)
        if rig is not None:
            kw["rig"] = rig
        if engine is not None:
            kw["engine"] = engine
        kw["plant_parameters"] = dict(plant_parameters or {})
        kw["controller_parameters"] = {**kw.get("controller_parameters", {}), **(controller_parameters or {})}
        runs.append(Run(label, stem, kw))
    return runs


def _settling(m, signal):
    """Settling time, with 'never settled' (nan) ranked slowest."""
    v = m[f"{signal}_settling_time"]
    return np.inf if np.isnan(v) else v


def _fmt(v, unit):
    return "not settled" if np.isinf(v) else f"{v:.4g} {unit}"


def evaluate_claims(m):
    """The paper's three claims, from {"FSF": metrics, "LQR Q1": ..., "LQR Q2": ..., "LQR Q3": ...}."""
    angles = (("theta2", "pendulum"), ("theta1", "arm"))
    claims = []

    ok, ev = True, []
    for sig, name in angles:
        t1, t2, t3 = (_settling(m[f"LQR Q{i}"], sig) for i in (1, 2, 3))
        ok &= bool(t3 < t2 < t1)
        ev.append(f"{name}: Q1 {_fmt(t1, 's')}, Q2 {_fmt(t2, 's')}, Q3 {_fmt(t3, 's')}")
    claims.append(Claim("Larger Q settles faster: Q3 faster than Q2 faster than Q1, for both angles", ok, "; ".join(ev)))

    ok, ev = True, []
    for sig, name in angles:
        lqr, fsf = _settling(m["LQR Q3"], sig), _settling(m["FSF"], sig)
        ok &= bool(lqr < fsf)
        ev.append(f"{name}: LQR Q3 {_fmt(lqr, 's')}, FSF {_fmt(fsf, 's')}")
    claims.append(Claim("LQR (Q3) settles faster than FSF, for both angles", ok, "; ".join(ev)))

    arm_lqr, arm_fsf = m["LQR Q3"]["theta1_peak"], m["FSF"]["theta1_peak"]
    os_lqr, os_fsf = m["LQR Q3"]["theta2_overshoot"], m["FSF"]["theta2_overshoot"]
    claims.append(
        Claim(
            "LQR (Q3) has the lower arm peak and the higher pendulum overshoot than FSF",
            bool(arm_lqr < arm_fsf and os_lqr > os_fsf),
            f"arm peak: LQR Q3 {arm_lqr:.4g} rad, FSF {arm_fsf:.4g} rad; "
            f"pendulum overshoot: LQR Q3 {os_lqr:.4g} rad, FSF {os_fsf:.4g} rad",
        )
    )
    return claims
