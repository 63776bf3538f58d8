"""The outputs of a parameter identification (rip.identify): the JSON of its figures, the
report, the figure of measured against simulated angles, and the identified parameter set
(docs/identification.md)."""

import json
import math
from pathlib import Path

import numpy as np

# The angles a run measures, in the order of the report's columns (rip.identify fits them).
ANGLES = ("theta1", "theta2")


def _strict(value):
    """`value` for strict JSON: a number that is not finite (a standard error the data do not
    determine, an interval without bounds) becomes null."""
    if isinstance(value, dict):
        return {k: _strict(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_strict(v) for v in value]
    if isinstance(value, float | np.floating) and not math.isfinite(value):
        return None
    return value


def summary(fit):
    """Every figure of the fit, for estimates.json (null where the data do not determine it)."""
    return _strict({
        "engine": fit.engine,
        "rig": fit.rig,
        "runs": [{"name": m.name, "samples": m.samples, "channels": list(m.angles),
                  "voltage": "measured" if m.has_u else "none (u = 0)"} for m in fit.runs],
        "cost_rad2": fit.cost,
        "cost_definition": "sum over the samples of the squared angle residuals (simulated - measured), rad^2",
        "estimates": fit.estimates,
        "standard_errors": fit.standard_errors,
        "confidence_intervals_95": {k: list(v) for k, v in fit.intervals.items()},
        "correlation": {"names": [f.label for f in fit.free],
                        "matrix": [[float(x) for x in row] for row in np.asarray(fit.correlation)]},
        "fit_percent": [{"run": m.name, **f} for m, f in zip(fit.runs, fit.fit_percent)],
        "converged": fit.converged,
        "message": fit.message,
        "evaluations": fit.evaluations,
        "warnings": fit.warnings,
        "parameters": fit.parameters,
    })


def _figure(fit, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(fit.runs)
    fig, axes = plt.subplots(2, n, figsize=(6.5 * n, 6.5), squeeze=False, sharex="col",
                             gridspec_kw={"height_ratios": [2, 1]})
    colors = {"theta1": "tab:blue", "theta2": "tab:red"}
    for j, (m, sim) in enumerate(zip(fit.runs, fit.simulated)):
        top, bottom = axes[0, j], axes[1, j]
        for a in m.angles:
            label = "arm theta1" if a == "theta1" else "pendulum theta2"
            top.plot(m.time, np.degrees(m.angles[a]), ".", ms=3, color=colors[a], label=f"{label}, measured")
            top.plot(m.time, np.degrees(sim[a]), "-", lw=1, color=colors[a], alpha=0.8,
                     label=f"{label}, simulated (fit {fit.fit_percent[j][a]:.1f} %)")
            bottom.plot(m.time, np.degrees(sim[a] - m.angles[a]), "-", lw=0.8, color=colors[a], label=label)
        top.set_title(f"{m.name}: {m.samples} samples")
        top.set_ylabel("angle (deg)")
        top.legend(fontsize=8, loc="best")
        top.grid(alpha=0.3)
        bottom.set_ylabel("residual (deg)")
        bottom.set_title("residual: simulated - measured", fontsize=9)
        bottom.set_xlabel("time (s)")
        bottom.legend(fontsize=8, loc="best")
        bottom.grid(alpha=0.3)
        bottom.set_xlim(m.time[0], m.time[-1])
    what = "fit" if fit.free else "validation"
    fig.suptitle(f"Measured against simulated angles ({what}; cost {fit.cost:.4g} rad^2)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _report(fit, command):
    lines = [f"# {'Parameter identification' if fit.free else 'Validation'}", ""]
    if command:
        lines += [f"Command: `{command}`", ""]
    if fit.rig is not None:
        from . import rigs

        title, source = rigs.describe(fit.rig)
        lines += [f"Rig: {title} ({source}).", ""]
    lines += [f"Engine: {fit.engine}. Runs:", ""]
    for m in fit.runs:
        rate = (m.samples - 1) / (m.time[-1] - m.time[0])
        lines.append(f"- {m.name}: {m.samples} samples over {m.time[-1] - m.time[0]:g} s (mean rate {rate:.3g} Hz), "
                     f"{', '.join(m.angles)}, voltage {'measured' if m.has_u else 'none (u = 0)'}")
    lines += ["", f"Cost (sum of squared angle residuals): {fit.cost:.6g} rad^2.", ""]
    if fit.free:
        status = "converged" if fit.converged else "did NOT converge"
        lines += [f"The fit {status} ({fit.message}; {fit.evaluations} simulations).", "",
                  "| parameter | estimate | standard error | 95 % interval |", "|---|---|---|---|"]
        for f in fit.free:
            lo, hi = fit.intervals[f.label]
            lines.append(f"| {f.label} | {fit.estimates[f.label]:.6g} | {fit.standard_errors[f.label]:.3g} | "
                         f"[{lo:.6g}, {hi:.6g}] |")
        lines += ["", "Correlation of the estimates:", "", "| | " + " | ".join(f.label for f in fit.free) + " |",
                  "|---" * (len(fit.free) + 1) + "|"]
        for f, row in zip(fit.free, np.asarray(fit.correlation)):
            lines.append(f"| {f.label} | " + " | ".join(f"{x:.3f}" for x in row) + " |")
        lines.append("")
    lines += ["Fit per channel (NRMSE, as MATLAB's compare: 100 % is a perfect match):", "",
              "| run | " + " | ".join(ANGLES) + " |", "|---|---|---|"]
    for m, f in zip(fit.runs, fit.fit_percent):
        lines.append(f"| {m.name} | " + " | ".join(f"{f[a]:.2f} %" if a in f else "not measured" for a in ANGLES)
                     + " |")
    lines += ["", "## Warnings", ""]
    lines += [f"- {w}" for w in fit.warnings] or ["None."]
    lines += ["", "Files: `estimates.json` (all figures above), `fit.png` (measured against simulated angles and "
              "the residuals)" + (", `identified.ssv` (the fitted parameter set: `--rig identified.ssv`)"
                                  if fit.free else "") + "."]
    return "\n".join(lines) + "\n"


def write_outputs(fit, out, command=None):
    """estimates.json, report.md, fit.png and (after a fit) identified.ssv in `out`; returns the report."""
    from . import rigs

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "estimates.json").write_text(json.dumps(summary(fit), indent=2, allow_nan=False) + "\n")
    _figure(fit, out / "fit.png")
    text = _report(fit, command)
    (out / "report.md").write_text(text)
    if fit.free:
        plant = fit.parameters
        controller = {k: v for k, v in plant.items() if k in rigs.PHYSICAL}
        if "u_sat" in plant:
            controller["u_max"] = plant["u_sat"]
        description = ("identified: " + ", ".join(f"{f.label} = {fit.estimates[f.label]:.6g}" for f in fit.free
                                                  if f.run is None)
                       + (f" on the {fit.rig} preset" if fit.rig else ""))
        (out / "identified.ssv").write_bytes(rigs.ssv_document("identified", description, plant, controller))
    return text
