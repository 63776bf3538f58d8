"""./scripts/run --scenario hardware: the LQR Q3 loop on a hardware-true plant.

The plant has 2048-count encoders with noise, Coulomb friction on both joints, an amplifier
limit and a disturbance tap on the pendulum; the controller (discrete LQR Q3, told the same
voltage limit) runs with full-state feedback of the true states (the ideal reference), and
with the derivative filter, the observer and the Kalman filter on the encoder readings, each
with and without integral action. Written to OUT/hardware/: report.md, metrics.csv,
trajectory_*.csv and the figures (docs/hardware.md describes the models).
"""

from pathlib import Path

import numpy as np

from . import master, plots

RIG = {
    "encoder_counts": 2048,
    "noise_std_1": 5e-4,
    "noise_std_2": 5e-4,
    "noise_seed": 1,
    "tau_c1": 2e-3,
    "tau_c2": 5e-5,
    "u_sat": 5.0,
}
U_MAX = 5.0
X0 = (0.0, 0.1, 0.0, 0.0)
TAP_TIME, TAP_DURATION, TAP_TORQUE = 5.0, 0.02, 5e-3  # a 0.1 mN.m.s push on the pendulum
STOP_TIME, STEP = 10.0, 1e-3
STEADY = (3.0, 5.0)  # the window of the steady-state figures, before the tap
RECOVERY_BAND = 0.02  # rad, about 6.5 encoder counts
ESTIMATORS = {
    "full state": "none",
    "derivative filter": "derivative_filter",
    "observer": "observer",
    "Kalman": "kalman",
}
# noisy lines first, the full-state reference on top
DRAW_ORDER = ("derivative filter", "observer", "Kalman", "full state")
CONTROLLER = {
    "design": "dlqr",
    "u_max": U_MAX,
    "q_i": 30.0,
    "observer_speed": 3.0,
    # the encoder's rounding, (2 pi / 2048)^2 / 12 = 7.8e-7, plus the noise's 2.5e-7
    "kalman_r1": 1e-6,
    "kalman_r2": 1e-6,
    # the estimators start from the first encoder reading of the angles
    "theta2_hat_0": X0[1],
}
MEASURED = (
    ("plant", "theta1_meas", "controller", "theta1"),
    ("plant", "theta2_meas", "controller", "theta2"),
    ("controller", "u", "plant", "u"),
)


def tap(t):
    """The disturbance torque on the pendulum joint at time t."""
    return TAP_TORQUE if TAP_TIME - 1e-9 <= t < TAP_TIME + TAP_DURATION - 1e-9 else 0.0


def run_one(estimator, integral_action):
    plant = dict(RIG, **{f"{s}_0": v for s, v in zip(master.STATE, X0, strict=True)})
    controller = dict(CONTROLLER, estimator=estimator, integral_action=integral_action)
    components = {"plant": (master.PLANT_FMU, plant), "controller": (master.CONTROLLER_FMU, controller)}
    connections = master.CONNECTIONS if estimator == "none" else MEASURED
    return master.cosimulate(components, connections, stop_time=STOP_TIME, step=STEP,
                             driven=("plant", "tau_dist", tap))


ARM_AT_REST = 0.01  # rad peak to peak, about 3 encoder counts: below it the arm is at rest
SETTLE_HOLD = 1.0  # s: back in the band "for good" means for at least this long before the end
END_WINDOW = 3.0  # s: the arm's motion at the end of the run, from the tap's transient on


def arm_motion(t, theta1):
    """(mean, peak to peak, period) of the arm over a window; the period (s) of its oscillation
    about the mean when it crosses the mean at least three times (one period) and moves more
    than ARM_AT_REST, else nan."""
    mean = float(np.mean(theta1))
    swing = float(np.ptp(theta1))
    side = np.sign(theta1 - mean)
    crossings = t[1:][(side[1:] * side[:-1]) < 0]
    period = float(2 * np.mean(np.diff(crossings))) if swing > ARM_AT_REST and len(crossings) >= 3 else np.nan
    return mean, swing, period


def metrics(run):
    """The table's figures of one run (definitions in the report)."""
    t = run.time
    theta1, theta2 = run.outputs["plant"]["theta1"], run.outputs["plant"]["theta2"]
    u = run.outputs["plant"]["u_applied"]
    steady = (t >= STEADY[0]) & (t < STEADY[1])
    after = t >= TAP_TIME
    outside = np.nonzero(after & (np.abs(theta2) > RECOVERY_BAND))[0]
    fell = bool(np.max(np.abs(theta2)) > np.pi / 2)
    hunts = bool(np.max(np.abs(theta2[steady])) > RECOVERY_BAND)
    left_band = len(outside) > 0
    last_exit = float(t[outside[-1]]) if left_band else np.nan
    # a return within SETTLE_HOLD of the end is no evidence that it stays
    settled = not (fell or hunts) and (not left_band or t[-1] - last_exit >= SETTLE_HOLD)
    arm_mean, arm_swing, _ = arm_motion(t[steady], theta1[steady])
    end = t >= t[-1] - END_WINDOW
    _, end_swing, end_period = arm_motion(t[end], theta1[end])
    return {
        "rms_theta2": float(np.sqrt(np.mean(theta2[steady] ** 2))),
        "arm_mean": arm_mean,
        "arm_peak_to_peak": arm_swing,
        "arm_end_peak_to_peak": end_swing,
        "arm_end_cycle_period": end_period,
        "peak_voltage": float(np.max(np.abs(u))),
        "rms_voltage": float(np.sqrt(np.mean(u**2))),
        "chatter": float(np.sum(np.abs(np.diff(u[steady]))) / (STEADY[1] - STEADY[0])),
        "peak_theta2_after_tap": float(np.max(np.abs(theta2[after]))),
        "left_band": left_band,
        "recovery_time": float(last_exit - TAP_TIME) if settled and left_band else np.nan,
        "settled": settled,
        "fell": fell,
        "hunts": hunts,
    }


def write_trajectory(run, path):
    cols = {"time": run.time}
    for comp, values in run.outputs.items():
        cols.update({f"{comp}.{n}": values[n] for n in values.dtype.names})
    np.savetxt(path, np.column_stack(list(cols.values())), delimiter=",", header=",".join(cols),
               comments="", fmt="%.17g")


def figures(runs, out):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colours = dict(zip(ESTIMATORS, ("black", "tab:orange", "tab:blue", "tab:green"), strict=True))
    fig, axes = plt.subplots(3, 2, figsize=(12, 9), sharex="col")
    for col, integral in enumerate((False, True)):
        for label in DRAW_ORDER:
            run = runs[(label, integral)]
            t = run.time
            p, c = run.outputs["plant"], run.outputs["controller"]
            kw = dict(color=colours[label], lw=0.8, label=label)
            axes[0, col].plot(t, p["theta2"], **kw)
            axes[1, col].plot(t, p["theta1"], **kw)
            axes[2, col].plot(t, c["u"], **kw)
        axes[0, col].set_title("LQR Q3" if not integral else "LQI (q_i = 30)")
        for ax in axes[:, col]:
            ax.axvline(TAP_TIME, color="grey", ls=":", lw=0.8)
            ax.grid(alpha=0.3)
        axes[2, col].set_xlabel("time (s)")
    # both columns on one pendulum scale that holds every curve, the release's dip included
    for ax in axes[0]:
        plots.fit_y(ax, 0.0, STOP_TIME)
    low = min(ax.get_ylim()[0] for ax in axes[0])
    high = max(ax.get_ylim()[1] for ax in axes[0])
    for ax in axes[0]:
        ax.set_ylim(low, high)
    axes[0, 0].set_ylabel("pendulum angle theta2 (rad)")
    axes[1, 0].set_ylabel("arm angle theta1 (rad)")
    axes[2, 0].set_ylabel("controller voltage u (V)")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    order = [labels.index(name) for name in ESTIMATORS]
    axes[0, 0].legend([handles[i] for i in order], list(ESTIMATORS), loc="upper right", fontsize=8)
    axes[0, 0].annotate("tap", (TAP_TIME, 0.92), xycoords=("data", "axes fraction"),
                        xytext=(TAP_TIME + 0.2, 0.92), textcoords=("data", "axes fraction"), fontsize=8)
    fig.suptitle("2048-count encoders with noise, Coulomb friction, 5 V amplifier limit, tap on the pendulum "
                 "at t = 5 s")
    fig.tight_layout()
    fig.savefig(out / "hardware_loop.png", dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(1, 2, figsize=(12, 3.8), sharey=True)
    window = (4.8, 5.6)
    for ax, integral in zip(axes, (False, True), strict=True):
        for label in DRAW_ORDER:
            run = runs[(label, integral)]
            w = (run.time >= window[0]) & (run.time <= window[1])
            ax.step(run.time[w], run.outputs["controller"]["u"][w], where="post", color=colours[label], lw=0.8,
                    label=label)
        ax.axvline(TAP_TIME, color="grey", ls=":", lw=0.8)
        ax.set_title(("LQR Q3" if not integral else "LQI") + ": voltage around the tap at t = 5 s")
        ax.set_xlabel("time (s)")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("controller voltage u (V)")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "hardware_voltage.png", dpi=110)
    plt.close(fig)


HEADER = ("| estimator | integral action | RMS theta2 (rad) | arm mean (rad) | arm peak to peak (rad) | "
          "arm in the last {END_WINDOW:g} s | "
          "peak voltage (V) | RMS voltage (V) | chatter (V/s) | after the tap |\n"
          "|---|---|---|---|---|---|---|---|---|---|").replace("{END_WINDOW:g}", f"{END_WINDOW:g}")


def after_the_tap(m):
    if m["fell"]:
        return "fell"
    if m["hunts"]:
        return "hunts beyond the band before the tap"
    if not m["left_band"]:
        return f"never left the band (peak {m['peak_theta2_after_tap']:.4f} rad)"
    if not m["settled"]:
        return f"not back in the band for good by the end (peak {m['peak_theta2_after_tap']:.4f} rad)"
    return f"back in the band after {m['recovery_time']:.3f} s (peak {m['peak_theta2_after_tap']:.4f} rad)"


def arm_at_the_end(m):
    if m["arm_end_peak_to_peak"] <= ARM_AT_REST:
        return "at rest"
    swing = f"{m['arm_end_peak_to_peak']:.3f} rad peak to peak"
    if np.isfinite(m["arm_end_cycle_period"]):
        return f"limit cycle, {swing}, period {m['arm_end_cycle_period']:.2f} s"
    return f"moving, {swing}, no cycle"


def table(rows):
    lines = [HEADER]
    for (label, integral), m in rows.items():
        lines.append(f"| {label} | {'yes' if integral else 'no'} | {m['rms_theta2']:.2e} | {m['arm_mean']:+.4f} | "
                     f"{m['arm_peak_to_peak']:.4f} | {arm_at_the_end(m)} | {m['peak_voltage']:.2f} | "
                     f"{m['rms_voltage']:.3f} | {m['chatter']:.1f} | {after_the_tap(m)} |")
    return "\n".join(lines)


def main(args):
    out = Path(args.out) / "hardware"
    out.mkdir(parents=True, exist_ok=True)
    runs, rows = {}, {}
    for label, estimator in ESTIMATORS.items():
        for integral in (False, True):
            print(f"  {label}, integral action {'on' if integral else 'off'} ...")
            run = runs[(label, integral)] = run_one(estimator, integral)
            rows[(label, integral)] = metrics(run)
            name = f"{estimator}{'_lqi' if integral else ''}"
            write_trajectory(run, out / f"trajectory_{name}.csv")
    with open(out / "metrics.csv", "w") as f:
        keys = list(next(iter(rows.values())))
        f.write("estimator,integral_action," + ",".join(keys) + "\n")
        for (label, integral), m in rows.items():
            f.write(f"{ESTIMATORS[label]},{str(integral).lower()}," + ",".join(f"{m[k]!r}" for k in keys) + "\n")
    figures(runs, out)
    text = table(rows)
    rig = ", ".join(f"{k} = {v}" for k, v in RIG.items())
    report = f"""# The hardware-true loop

LQR Q3 (discrete, Ts = 1 ms, u_max = {U_MAX} V) from x0 = {list(X0)} for {STOP_TIME:g} s, plant
with {rig}; a tap of {TAP_TORQUE * 1e3:g} mN.m for {TAP_DURATION * 1e3:g} ms on the pendulum at
t = {TAP_TIME:g} s. "full state" feeds the controller the plant's true states (the ideal
reference); the other rows feed it the encoder readings theta1_meas, theta2_meas only.
Controller settings: {CONTROLLER}.

{text}

Definitions: RMS theta2, the arm's mean and its peak-to-peak swing over t in [{STEADY[0]:g},
{STEADY[1]:g}) s, before the tap; the arm in the last {END_WINDOW:g} s of the run: "at rest"
within {ARM_AT_REST} rad peak to peak, a "limit cycle" when theta1 crosses its mean at least three
times (the period is twice the mean time between crossings); peak and RMS of the applied voltage
u_applied over the run; chatter = total variation of u per second over the steady window; after
the tap: whether the true theta2 left the band +-{RECOVERY_BAND} rad (about 6.5 encoder counts)
and when it was back in it for good (at least {SETTLE_HOLD:g} s before the end of the run), with
the peak |theta2| after the tap; "hunts" when the loop is already beyond that band before the
tap.

![angles and voltage](hardware_loop.png)

![voltage around the tap](hardware_voltage.png)
"""
    (out / "report.md").write_text(report)
    return f"Results in {out}/: report.md, metrics.csv, trajectory_*.csv, hardware_*.png\n\n{text}"
