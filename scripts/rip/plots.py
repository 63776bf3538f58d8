"""Figures like the paper's Fig. 2, 3 and 4, and the control voltage (PNG).

Every function takes runs as rip.simulate results or experiment.Run objects (or a list of
either) and a path, and draws on a matplotlib Figure of its own: importing this module
chooses no backend, so it works the same in a script, a notebook or a headless CI.

Drawn: the +-BAND settling band around each angle's set-point, each run's settling time
(dotted line and marker), the arm set-point, a fall (red line), the +-u_max limits, and a
time axis zoomed to where things happen (the whole run stays in the trajectory CSV).
"""

from dataclasses import dataclass

import numpy as np
from matplotlib.figure import Figure

from . import metrics

ANGLES = (("theta2", "Pendulum angle $\\theta_2$ (rad)"), ("theta1", "Arm angle $\\theta_1$ (rad)"))
STYLES = {"FSF": ("k", "-"), "LQR Q1": ("C0", "-"), "LQR Q2": ("C1", "-"), "LQR Q3": ("C3", "-")}


@dataclass
class _Curve:
    label: str
    result: object
    metrics: dict


def _curves(runs):
    """(label, result, metrics) of each run, whatever was passed."""
    if not isinstance(runs, list | tuple):
        runs = [runs]
    out = []
    for i, run in enumerate(runs):
        result = getattr(run, "result", run)
        label = getattr(run, "label", None) or result.settings.get("design", f"run {i + 1}")
        m = getattr(run, "metrics", None) or metrics.compute(result)
        out.append(_Curve(label, result, m))
    return out


def _style(label, i):
    return STYLES.get(label, (f"C{i}", "-"))


def zoom_end(curves):
    """End of the interesting part of the runs: a quarter past the last settling time, the
    fall or the set-point step (the whole run if an angle never settles)."""
    t0 = min(c.result.time[0] for c in curves)
    t_end = max(c.result.time[-1] for c in curves)
    events = []
    for c in curves:
        m = c.metrics
        if np.isfinite(m.get("fell_at", np.nan)):
            events.append(m["fell_at"])
            continue
        settling = [m.get(f"{s}_settling_time", np.nan) for s, _ in ANGLES]
        if not all(np.isfinite(settling)):
            return t_end
        events += settling
        sp = c.result.settings.get("set_point")
        if sp is not None:
            events.append(sp[1])
    if not events:
        return t_end
    last = max(events)
    return min(t_end, t0 + 1.25 * (last - t0) + 0.05 * (t_end - t0))


def fit_y(ax, t_lo, t_hi, include=(), margin=0.08):
    """The y axis fitted to the curves over the time window shown (and the values `include`):
    a run that diverges after the window does not flatten what is shown."""
    lo, hi = np.inf, -np.inf
    for line in ax.get_lines():
        x, y = (np.asarray(v, dtype=float) for v in line.get_data())
        if len(x) <= 2:  # axhline and axvline: not data
            continue
        seen = y[(x >= t_lo) & (x <= t_hi) & np.isfinite(y)]
        if len(seen):
            lo, hi = min(lo, seen.min()), max(hi, seen.max())
    for v in include:
        lo, hi = min(lo, v), max(hi, v)
    if np.isfinite(lo) and np.isfinite(hi):
        pad = margin * (hi - lo) if hi > lo else max(abs(hi), 1.0) * margin
        ax.set_ylim(lo - pad, hi + pad)


def broken_at_wraps(t, y, period):
    """(t, y) with a NaN between samples where a wrapped angle jumps by more than half a
    period, so that its plot breaks there instead of drawing a vertical line across."""
    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
    jumps = np.flatnonzero(np.abs(np.diff(y)) > period / 2) + 1
    return np.insert(t, jumps, np.nan), np.insert(y, jumps, np.nan)


def _span_note(t0, shown, t_end):
    return "" if shown >= t_end else f" (first {shown - t0:.3g} s of {t_end - t0:.3g} s; the whole run in the CSV)"


def angles(runs, path, title):
    """(a) pendulum and (b) arm angle of the given runs against time, with the settling band
    around the set-point, settling markers, the arm set-point and any fall."""
    curves = _curves(runs)
    t0, t_end = min(c.result.time[0] for c in curves), max(c.result.time[-1] for c in curves)
    shown = zoom_end(curves)
    fig = Figure(figsize=(8, 6.5))
    axes = fig.subplots(2, 1, sharex=True)
    for ax, (sig, ylabel), letter in zip(axes, ANGLES, "ab"):
        band_drawn = False
        for i, c in enumerate(curves):
            color, ls = _style(c.label, i)
            t, y = c.result.time, c.result.plant[sig]
            ax.plot(t, y, color=color, ls=ls, lw=1.3, label=c.label)
            target = metrics.set_point_of(c.result) if sig == "theta1" else np.zeros(len(t))
            if sig == "theta1" and np.any(target != 0):
                ax.plot(t, target, color=color, ls="--", lw=0.9, drawstyle="steps-post",
                        label=f"{c.label} set-point")
            if not band_drawn:
                ax.fill_between(t, target - metrics.BAND, target + metrics.BAND, color="0.5", alpha=0.25, lw=0,
                                step="post", label=f"settling band $\\pm${metrics.BAND:g} rad")
                band_drawn = True
            ts = c.metrics.get(f"{sig}_settling_time", np.nan)
            if np.isfinite(ts) and ts > t[0]:
                k = min(int(np.searchsorted(t, ts)), len(t) - 1)
                ax.axvline(ts, color=color, ls=":", lw=1.0)
                ax.plot([ts], [y[k]], "o", color=color, ms=4, label=f"{c.label} settles at {ts:.3g} s")
            fell = c.metrics.get("fell_at", np.nan)
            if np.isfinite(fell):
                ax.axvline(fell, color="red", lw=1.2, label=f"{c.label} fell at {fell:.3g} s" if letter == "a" else None)
        ax.axhline(0.0, color="0.6", lw=0.6)
        ax.set_ylabel(ylabel)
        ax.set_title(f"({letter}) {ylabel.split(' $')[0]}", loc="left", fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("time (s)")
    axes[-1].set_xlim(t0, shown)
    for ax in axes:
        fit_y(ax, t0, shown, include=(-metrics.BAND, metrics.BAND))
    fig.suptitle(title + _span_note(t0, shown, t_end), fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    return path


def voltage(runs, path, title="Control voltage u = -K (x(t_k) - x_ref), held over each sample period"):
    """(a) the interesting part of the run, (b) its first moments (after the set-point step, if
    any), where the runs differ most;
    the +-u_max limit where one is set."""
    curves = _curves(runs)
    t0, t_end = min(c.result.time[0] for c in curves), max(c.result.time[-1] for c in curves)
    shown = zoom_end(curves)
    # (b) starts where the action starts: at the set-point step if there is one
    steps = [c.result.settings["set_point"][1] for c in curves if c.result.settings.get("set_point") is not None]
    b0 = max(steps) if steps else t0
    first = min(1.0, (shown - b0) / 4) if shown > b0 else 1.0
    fig = Figure(figsize=(8, 6))
    axes = fig.subplots(2, 1)
    limits = sorted({float(c.result.parameters.get("controller.u_max", np.inf)) for c in curves})
    for ax, letter in zip(axes, "ab"):
        for i, c in enumerate(curves):
            color, ls = _style(c.label, i)
            ax.plot(c.result.time, c.result.controller["u"], color=color, ls=ls, lw=1.1, drawstyle="steps-post",
                    label=c.label)
        for j, u_max in enumerate(v for v in limits if np.isfinite(v)):
            for sign in (1, -1):
                ax.axhline(sign * u_max, color="red", ls="--", lw=0.9,
                           label=f"$\\pm u_{{max}}$ = {u_max:g} V" if sign == 1 and j == 0 else None)
        ax.axhline(0.0, color="0.6", lw=0.6)
        ax.set_xlabel("time (s)")
        ax.set_ylabel("u (V)")
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    axes[0].set_xlim(t0, shown)
    axes[0].set_title("(a) the run" + _span_note(t0, shown, t_end), loc="left", fontsize=10)
    axes[1].set_xlim(b0, b0 + first)
    shown_limits = [v for u_max in limits if np.isfinite(u_max) for v in (-u_max, u_max)]
    fit_y(axes[0], t0, shown, include=shown_limits)
    fit_y(axes[1], b0, b0 + first, include=shown_limits)
    axes[1].set_title(f"(b) the first {first:.3g} s" + (f" after the set-point step at {b0:g} s" if steps else ""),
                      loc="left", fontsize=10)
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    return path
