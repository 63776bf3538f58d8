"""./scripts/run --scenario swing-up and --scenario tracking: the control objectives besides
stabilization (swing-up, switching, trajectory control), with figures and an animation.

swing-up: strategy = swing_up from hanging rest under a 10 V limit (docs/swing-up.md): time to
  catch, swings, peak voltage, arm excursion, settling after the catch; swing_up.png,
  swing_up.gif (3-D animation), swing_up.csv, report.md in OUT/swing-up/.
tracking: an ArmReference square wave of +-30 deg (period 8 s, from t = 1 s) with the pendulum
  balanced, LQR Q3 and FSF under 10 V: steady-state error, overshoot per transition, pendulum
  excursion; tracking.png, tracking_*.csv, report.md in OUT/tracking/.
"""

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from . import metrics
from .master import simulate
from .plots import broken_at_wraps
from .report import markdown_table, text_table
from .scene import Scene

U_MAX = 10.0  # V, the limit both scenarios are run under
HANGING = (0.0, np.pi, 0.0, 0.0)
SWING_UP_STOP = 8.0
SQUARE = {"profile": "square", "amplitude": float(np.radians(30.0)), "period": 8.0, "offset": 0.0,
          "start_time": 1.0}
TRACKING_STOP = 17.0  # two periods after the start
# The shortest tracking run with a transition to measure: the first jump and half a period after it.
TRACKING_SHORTEST = SQUARE["start_time"] + SQUARE["period"] / 2


def wrap(angle):
    """Angle in (-pi, pi], as the controller wraps theta2 (docs/swing-up.md)."""
    a = np.mod(np.asarray(angle) + np.pi, 2 * np.pi) - np.pi
    return np.where(a == -np.pi, np.pi, a)


def _x0(args, default):
    """--x0 when given (whatever it equals), else the scenario's own start."""
    return tuple(args.x0) if "x0" in getattr(args, "given", ()) else default


# ---- swing-up


def swing_up_metrics(run, band=metrics.BAND):
    """Catch time, swings, peak voltage, arm excursion, settling after the catch."""
    c, p, t = run.controller, run.plant, run.time
    mode = c["mode"]
    switches = np.flatnonzero(np.diff(mode) != 0) + 1
    caught = len(switches) > 0 and mode[-1] == 1
    k_catch = switches[-1] if caught else None
    before = slice(0, switches[0] if len(switches) else len(t))
    w2 = p["omega2"][before]
    # a swing is a half oscillation: the pendulum's turning points before the first catch
    swings = int(np.count_nonzero(np.sign(w2[1:]) * np.sign(w2[:-1]) < 0))
    out = {
        "u_max (V)": float(run.settings["controller_parameters"]["u_max"]),
        "caught": caught,
        "time to catch (s)": float(t[k_catch]) if caught else np.nan,
        "swings before the catch": swings,
        "mode switches": len(switches),
        "peak voltage (V)": float(np.abs(c["u"]).max()),
        "arm excursion (rad)": float(np.abs(p["theta1"]).max()),
        "energy error at the catch (J)": float(c["energy_error"][k_catch]) if caught else np.nan,
    }
    if caught:
        # settling of the wrapped pendulum angle and of the arm after the catch (last exit from the band)
        after = slice(k_catch, None)
        theta2 = metrics.Hermite(t[after], wrap(p["theta2"][after]), p["omega2"][after])
        theta1 = metrics.Hermite(t[after], p["theta1"][after], p["omega1"][after])
        out["pendulum settling after the catch (s)"] = metrics.settling_time(theta2, band) - t[k_catch]
        out["arm settling after the catch (s)"] = metrics.settling_time(theta1, band) - t[k_catch]
    return out


def _save(fig, axes, title, path):
    """Grids and legends on every axis, the title on the first, then the PNG at `path`."""
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axes[0].set_title(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path


def swing_up_figure(run, path):
    c, p, t = run.controller, run.plant, run.time
    params = run.settings["controller_parameters"]
    catch = np.degrees(params.get("catch_angle", np.radians(20.0)))
    target = params.get("swing_energy_target", 0.0)
    fig = Figure(figsize=(8, 10.5))
    axes = fig.subplots(5, 1, sharex=True)
    axes[0].plot(*broken_at_wraps(t, np.degrees(wrap(p["theta2"])), 360.0), "C3", lw=1.2,
                 label=r"$\theta_2$ wrapped to (-180, 180]")
    axes[0].axhspan(-catch, catch, color="C2", alpha=0.15, label=f"catch region |angle| <= {catch:g} deg")
    axes[0].set_ylabel("pendulum (deg)")
    axes[0].set_yticks([-180, -90, 0, 90, 180])
    axes[1].plot(t, np.degrees(p["theta1"]), "C0", lw=1.2, label=r"$\theta_1$")
    axes[1].set_ylabel("arm (deg)")
    axes[2].plot(t, 1e3 * (c["energy_error"] + target), "C1", lw=1.2, label="pendulum energy")
    axes[2].axhline(1e3 * target, color="k", ls="--", lw=0.9, label="target (upright rest)")
    axes[2].set_ylabel("energy (mJ)")
    axes[3].plot(t, c["mode"], "k", lw=1.2, drawstyle="steps-post", label="mode")
    axes[3].set_yticks([0, 1], ["swing-up", "balance"])
    axes[3].set_ylim(-0.3, 1.3)
    axes[4].plot(t, c["u"], "C4", lw=0.9, drawstyle="steps-post", label="u")
    u_max = params["u_max"]
    axes[4].axhline(u_max, color="0.5", ls=":", lw=0.9, label=f"+-u_max = {u_max:g} V")
    axes[4].axhline(-u_max, color="0.5", ls=":", lw=0.9)
    axes[4].set_ylabel("u (V)")
    axes[4].set_xlabel("time (s)")
    switches = np.flatnonzero(np.diff(c["mode"]) != 0) + 1
    for ax in axes:
        for k in switches:
            ax.axvline(t[k], color="C2", lw=0.8, alpha=0.7)
    return _save(fig, axes, "Swing-up from hanging rest, catch and balance (green lines: mode switches)",
                 path)


def animation(run, path, until=None, fps=25):
    """GIF of the arm and pendulum in 3-D (matplotlib's Pillow writer), from the start until
    `until` (s; the whole run by default)."""
    from matplotlib.animation import FuncAnimation, PillowWriter

    t, p, mode = run.time, run.plant, run.controller["mode"]
    until = t[-1] if until is None else min(until, t[-1])
    frames = np.searchsorted(t, np.arange(t[0], until + 1e-9, 1.0 / fps))
    scene = Scene(l1=float(run.parameters.get("plant.l1", 0.16)), l2=2 * float(run.parameters.get("plant.c2", 0.08)),
                  frame_period=1.0 / fps)

    window = f"shown: {t[0]:g}-{until:.1f} s of {t[-1] - t[0]:g} s" if until < t[-1] else "the whole run"

    def draw(k):
        return scene.draw(p["theta1"][k], p["theta2"][k],
                          f"t = {t[k]:.2f} s  {'balance' if mode[k] == 1 else 'swing-up'}  "
                          f"u = {run.controller['u'][k]:+.1f} V\n({window})")

    anim = FuncAnimation(scene.figure, draw, frames=frames, blit=False)
    anim.save(path, writer=PillowWriter(fps=fps), dpi=scene.dpi)
    return path


def swing_up(args):
    out = Path(args.out) / "swing-up"
    out.mkdir(parents=True, exist_ok=True)
    controller = {"strategy": "swing_up", "u_max": U_MAX, **args.controller_parameters}
    x0 = _x0(args, HANGING)
    stop = args.stop_time if "stop_time" in getattr(args, "given", ()) else SWING_UP_STOP
    print(f"swing-up from x0 = {list(x0)} under u_max = {controller['u_max']} V, {stop} s ...")
    run = simulate(x0=x0, stop_time=stop, step=args.step, ordering=args.ordering,
                   plant_parameters=args.plant_parameters, controller_parameters=controller)
    m = swing_up_metrics(run)
    run.to_csv(out / "swing_up.csv")
    swing_up_figure(run, out / "swing_up.png")
    print("writing the animation ...")
    catch = m["time to catch (s)"]
    until = min((catch + 2.0) if np.isfinite(catch) else 6.0, run.time[-1])
    animation(run, out / "swing_up.gif", until=until)
    rows = [[k, f"{v:.4g}" if isinstance(v, float) else str(v)] for k, v in m.items()]
    text = text_table(["swing-up", "value"], rows)
    md = ["# Swing-up from hanging rest, catch and balance", "",
          f"x0 = {list(x0)}, strategy = swing_up, {stop} s at {args.step} s steps; controller parameters "
          f"{controller}; the balancing gain in use K = {np.round(run.gains, 4).tolist()}. The law is "
          "described in docs/swing-up.md.", "", markdown_table(["metric", "value"], rows), "",
          "- a swing is a half oscillation of the pendulum (turning points before the first catch);",
          "- settling after the catch: the last exit of the wrapped pendulum angle (and of the arm angle) "
          f"from +-{metrics.BAND} rad, minus the time of the catch.", "",
          "![swing-up](swing_up.png)", "",
          f"The animation shows t = {run.time[0]:g} to {until:.1f} s of the {run.time[-1] - run.time[0]:g} s run "
          f"({'until 2 s after the catch' if np.isfinite(catch) else 'no catch: its first 6 s'}; the whole run is "
          "in swing_up.csv and the figure above):", "", "![animation](swing_up.gif)", ""]
    (out / "report.md").write_text("\n".join(md))
    return text + f"\n\nwritten to {out}: report.md, swing_up.png, swing_up.gif, swing_up.csv"


# ---- tracking


def tracking_metrics(run):
    """Per transition of the square wave: overshoot of the arm beyond the new level (% of the
    jump) and the error at the end of the half period; the pendulum's excursion."""
    t, theta1 = run.time, run.plant["theta1"]
    ref = run.outputs["reference"]["theta1_ref"]
    jumps = np.flatnonzero(np.diff(ref) != 0) + 1
    ends = list(jumps[1:]) + [len(t)]
    # only transitions followed by half a period of the run (not one at its very end)
    half = 0.5 * run.settings["reference_parameters"]["period"]
    kept = [(k, end) for k, end in zip(jumps, ends) if t[end - 1] - t[k] >= half - 1.5 * run.settings["step"]]
    jumps, ends = [k for k, _ in kept], [end for _, end in kept]
    transitions = []
    for k, end in zip(jumps, ends):
        step = ref[k] - ref[k - 1]
        beyond = np.sign(step) * (theta1[k:end] - ref[k])
        transitions.append({
            "t (s)": float(t[k]),
            "jump (deg)": float(np.degrees(step)),
            "overshoot (%)": float(100 * max(beyond.max(), 0.0) / abs(step)),
            # the arm first moves away from the new level (the loop is non-minimum-phase in theta1)
            "reversal (%)": float(100 * max((-np.sign(step) * (theta1[k:end] - ref[k - 1])).max(), 0.0) / abs(step)),
            "error at the end (rad)": float(abs(theta1[end - 1] - ref[end - 1])),
        })
    error = theta1 - ref
    summary = {
        "rms arm error (rad)": float(np.sqrt(np.mean(error**2))),
        "worst steady-state error (rad)": max(tr["error at the end (rad)"] for tr in transitions),
        "pendulum excursion (rad)": float(np.abs(run.plant["theta2"]).max()),
        "peak voltage (V)": float(np.abs(run.controller["u"]).max()),
    }
    return transitions, summary


def tracking_figure(runs, path):
    fig = Figure(figsize=(8, 8))
    axes = fig.subplots(3, 1, sharex=True)
    ref_run = runs[0][1]
    axes[0].plot(ref_run.time, np.degrees(ref_run.outputs["reference"]["theta1_ref"]), "k--", lw=1.0,
                 label="reference")
    for i, (label, run) in enumerate(runs):
        axes[0].plot(run.time, np.degrees(run.plant["theta1"]), f"C{i}", lw=1.2, label=label)
        axes[1].plot(run.time, np.degrees(run.plant["theta2"]), f"C{i}", lw=1.2, label=label)
        axes[2].plot(run.time, run.controller["u"], f"C{i}", lw=0.9, drawstyle="steps-post", label=label)
    axes[0].set_ylabel("arm $\\theta_1$ (deg)")
    axes[1].set_ylabel("pendulum $\\theta_2$ (deg)")
    axes[2].set_ylabel("u (V)")
    axes[2].set_xlabel("time (s)")
    axes[2].set_xlim(ref_run.time[0], ref_run.time[-2])  # the last sample is the next edge of the square
    return _save(fig, axes, "Square wave of +-30 deg on the arm with the pendulum balanced (u_max = 10 V)",
                 path)


def tracking(args):
    out = Path(args.out) / "tracking"
    out.mkdir(parents=True, exist_ok=True)
    controller = {"u_max": U_MAX, **args.controller_parameters}
    x0 = _x0(args, (0.0, 0.0, 0.0, 0.0))
    stop = args.stop_time if "stop_time" in getattr(args, "given", ()) else TRACKING_STOP
    runs = []
    for label, design in (("LQR Q3", "dlqr"), ("FSF", "pole_placement")):
        print(f"tracking with {label}, {stop} s ...")
        run = simulate(design=design, x0=x0, stop_time=stop, step=args.step, ordering=args.ordering,
                       plant_parameters=args.plant_parameters, controller_parameters=controller,
                       reference_parameters=SQUARE)
        run.to_csv(out / f"tracking_{design}.csv")
        runs.append((label, run))
    tracking_figure(runs, out / "tracking.png")
    header = ["transition"] + [f"{label} {q}" for label, _ in runs
                               for q in ("overshoot (%)", "reversal (%)", "end error (rad)")]
    per_run = [tracking_metrics(run) for _, run in runs]
    rows = []
    for i, tr in enumerate(per_run[0][0]):
        row = [f"t = {tr['t (s)']:g} s, {tr['jump (deg)']:+.0f} deg"]
        for transitions, _ in per_run:
            tr_i = transitions[i]
            row += [f"{tr_i['overshoot (%)']:.2f}", f"{tr_i['reversal (%)']:.2f}", f"{tr_i['error at the end (rad)']:.2e}"]
        rows.append(row)
    summary_rows = [[k] + [f"{s[k]:.4g}" for _, s in per_run] for k in per_run[0][1]]
    summary_header = ["tracking"] + [label for label, _ in runs]
    text = text_table(header, rows) + "\n\n" + text_table(summary_header, summary_rows)
    md = ["# Tracking a +-30 deg square wave on the arm", "",
          f"ArmReference {SQUARE} wired to the controller's theta1_ref (a three-FMU loop), x0 = {list(x0)}, "
          f"{stop} s, controller parameters {controller}.", "",
          markdown_table(header, rows), "", markdown_table(summary_header, summary_rows), "",
          "- overshoot: how far the arm goes beyond the new level, in % of the jump;",
          "- reversal: how far the arm first moves away from the new level (beyond the old one), in % of the jump;",
          "- end error: |theta1 - theta1_ref| at the end of the half period.", "",
          "![tracking](tracking.png)", ""]
    (out / "report.md").write_text("\n".join(md))
    return text + f"\n\nwritten to {out}: report.md, tracking.png, tracking_*.csv"
