"""Tables (terminal text and Markdown), metrics.csv, trajectory CSVs, figures and report.md."""

import csv
from pathlib import Path

import numpy as np

from . import experiment, metrics, paper, plots

TABLE_ROWS = (("rise_time", "Rise time (s) (a)"), ("settling_time", "Settling time (s)"), ("peak", "Peak value (rad) (b)"))
ANGLES = (("theta2", "pendulum"), ("theta1", "arm"))
PAPER_KEY = {"rise_time": "rise", "settling_time": "settling", "peak": "peak"}

PAPER_NOTE = ("Paper values in parentheses (Kamarudin et al. 2024, Tables 3 and 4). Its initial condition is "
              "garbled ('X = [1 1 0]^T') and its Simulink setup unknown, so the numbers are not expected to "
              "match; the qualitative claims are checked below (docs/model.md, section 8).")
PEAK_NOTE = ("(b) Peak value: max |y| over the run, so the release angle for the pendulum. The paper's pendulum "
             "'peak value' is below any start it could have had and its text calls it the overshoot "
             "post-stability: compare it with our pendulum overshoot (marked *).")


def rise_note(run):
    """Footnote (a), with the run's own release angle and set-point."""
    theta2_0 = abs(float(run.result.plant["theta2"][0]))
    arm = ("for the arm the 10 % to 90 % time to its peak |theta1|" if not _has_set_point(run) else
           "for the arm the 10 % to 90 % time of its set-point step (measured on theta1 minus the set-point)")
    return ("(a) Rise time: for the pendulum the 90 % to 10 % fall time of |theta2| (levels relative to "
            f"|theta2(t0)| = {theta2_0:.4g} rad, each the first time |theta2| reaches it); {arm}. "
            "The paper does not define its rise time.")


def definitions(runs):
    """The metric definitions, with the values in force in these runs (docs/model.md, section 7)."""
    steps = sorted({r.result.settings["step"] for r in runs})
    periods = sorted({_parameter(r, "controller.sample_period") for r in runs})
    rs = sorted({_parameter(r, "controller.r") for r in runs})
    grid = " and ".join(f"{h:g} s" for h in steps)
    return [
        f"Dense data: between communication points ({grid}) each angle is the cubic Hermite interpolant of "
        "its samples with the angular velocity (a plant output) as the derivative; crossings and extrema "
        "are roots of these cubics and of their derivatives, not sample values.",
        f"Settling time: the last time |y| leaves the band |y| <= {metrics.BAND} rad, y the angle minus its "
        "set-point (0 for the pendulum; for the arm theta1_ref, from its last change on). Empty when y is "
        "outside the band at the end of the run.",
        "Peak: max |y| over the run. Overshoot: max |y| after the first zero crossing of y.",
        "Rise time: pendulum, the 90 %-to-10 % fall time of |theta2| relative to |theta2(t0)|; arm, the "
        "10 %-to-90 % time to its peak (or of its set-point step).",
        f"Fall: while balancing, the first time |theta2| (wrapped) reaches pi/2; rise, settling and overshoot "
        f"are then left empty. Divergence: the first communication point with |omega1| or |omega2| > "
        f"{metrics.DIVERGED_RATE:g} rad/s.",
        "Effort: integral u^2 dt. Peak voltage: max |u|. Cost: integral (x'Qx + r u^2) dt with the run's "
        f"q1..q4 and r (r = {', '.join(f'{v:g}' for v in rs)} here). Effort and cost are the controller FMU's "
        f"outputs at the end of the run: the rectangle rule on the communication grid, exact for the held u "
        f"(sample period {', '.join(f'{v:g} s' for v in periods)}).",
    ]


def _num(v, fmt=".4f"):
    """Four decimals, as the paper prints its tables; %.4g for huge values; empty for a
    metric that does not apply (nan)."""
    if isinstance(v, float | np.floating) and np.isnan(v):
        return ""
    if isinstance(v, float | np.floating) and (abs(v) >= 1e5 or not np.isfinite(v)):
        return f"{v:.4g}"
    return f"{v:{fmt}}"


def _parameter(run, name):
    return run.result.parameters.get(name, np.nan)


def _has_set_point(run):
    return bool(np.any(metrics.set_point_of(run.result) != 0))


def text_table(header, rows):
    """Aligned plain-text table."""
    cells = [header] + rows
    widths = [max(len(r[i]) for r in cells) for i in range(len(header))]
    fmt = lambda r: "  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths)))  # noqa: E731
    line = "-" * len(fmt(header))
    return "\n".join([fmt(header), line] + [fmt(r) for r in rows])


def markdown_table(header, rows):
    out = ["| " + " | ".join(header) + " |", "|" + "|".join(["---"] + ["---:"] * (len(header) - 1)) + "|"]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(out)


def paper_table(runs, labels):
    """Tables 3/4 shape: metric rows, (run, angle) columns, 'ours (paper)' cells."""
    by = {r.label: r for r in runs}
    header = [""] + [f"{lab} {name}" for lab in labels for _, name in ANGLES]
    rows = []
    for key, title in TABLE_ROWS:
        row = [title]
        for lab in labels:
            for sig, _ in ANGLES:
                ours = _num(by[lab].metrics[f"{sig}_{key}"])
                theirs = paper.PAPER_TABLE.get(lab, {}).get((sig, PAPER_KEY[key]))
                row.append(ours if theirs is None else f"{ours} ({theirs:.4f})")
        rows.append(row)
    return header, rows


def extra_table(runs):
    """Beyond the paper's tables: overshoot, voltage, effort, cost."""
    header = ["run", "pendulum overshoot (rad)", "first zero of theta2 (s)", "peak voltage (V)", "effort (V^2 s)",
              "cost", "fell at (s)"]
    rows = []
    for r in runs:
        theirs = paper.PAPER_TABLE.get(r.label, {}).get(("theta2", "peak"))
        os_ = _num(r.metrics["theta2_overshoot"])
        rows.append([
            r.label,
            os_ if theirs is None else f"{os_} ({theirs:.4f}*)",
            _num(r.metrics["theta2_first_zero"]),
            _num(r.metrics["peak_voltage"]),
            _num(r.metrics["effort"]),
            _num(r.metrics["cost"]),
            _num(r.metrics["fell_at"]) or "no",
        ])
    return header, rows


def gains_table(runs, with_paper=True):
    header = ["run", "K (ours)"] + (["K (paper)"] if with_paper else []) + ["closed-loop poles (s-plane)"]
    rows = []
    for r in runs:
        k = " ".join(f"{v:.6g}" for v in r.result.gains)
        theirs = paper.PAPER_GAINS.get(r.label)
        poles = ", ".join(f"{p.real:.5g}{p.imag:+.5g}j" if p.imag else f"{p.real:.5g}" for p in r.result.closed_loop_poles)
        paper_cell = [" ".join(str(v) for v in theirs) if theirs else ""] if with_paper else []
        rows.append([r.label, k] + paper_cell + [poles])
    return header, rows


def claims_lines(claims):
    return [f"{i}. [{'HOLDS' if c.holds else 'DOES NOT HOLD'}] {c.statement} ({c.evidence})"
            for i, c in enumerate(claims, start=1)]


def single_table(run):
    header = ["metric", "pendulum (theta2)", "arm (theta1)"]
    m = run.metrics
    rows = [[title, _num(m[f"theta2_{key}"]), _num(m[f"theta1_{key}"])] for key, title in TABLE_ROWS]
    rows.append(["Overshoot (rad)", _num(m["theta2_overshoot"]), _num(m["theta1_overshoot"])])
    rows.append(["Fell at (s)", _num(m["fell_at"]) or "no", ""])
    rows.append(["Diverged at (s)", _num(m["diverged_at"]) or "no", ""])
    rows.append(["Peak voltage (V)", _num(m["peak_voltage"]), ""])
    rows.append(["Effort (V^2 s)", _num(m["effort"]), ""])
    rows.append(["Cost", _num(m["cost"]), ""])
    return header, rows


def settings_of(run):
    """The settings in force in a run, by name, from what ran (the FMUs' parameters after
    initialization), for metrics.csv and the report."""
    r, p = run.result, run.result.parameters
    s = r.settings
    design = s["design"]
    out = {"design": design}
    if design == "pole_placement":
        out["poles"] = " ".join(_complex(complex(p[f"controller.p{i}_re"], p[f"controller.p{i}_im"]))
                                for i in range(1, 5))
    out["q"] = " ".join(f"{p[f'controller.q{i}']:g}" for i in range(1, 5))
    out["r"] = f"{p['controller.r']:g}"
    out["sample_period"] = f"{p['controller.sample_period']:g}"
    out["u_max"] = f"{p['controller.u_max']:g}"
    if design == "mpc":
        out["horizon"] = f"{int(p['controller.horizon'])}"
        out["mpc_block"] = f"{int(p['controller.mpc_block'])}"
        out["theta1_max"] = f"{p['controller.theta1_max']:g}"
    out["x0"] = " ".join(f"{p[f'plant.{n}_0']:g}" for n in ("theta1", "theta2", "omega1", "omega2"))
    out["start_time"] = f"{s['start_time']:g}"
    out["stop_time"] = f"{s['stop_time']:g}"
    out["step"] = f"{s['step']:g}"
    out["ordering"] = s["ordering"]
    if run.kwargs.get("engine") is not None:
        out["engine"] = run.kwargs["engine"]
    out["set_point"] = "" if s.get("set_point") is None else "{:g}@{:g}".format(*s["set_point"])
    out["non_default_parameters"] = " ".join(f"{k}={_value_text(v)}" for k, v in non_defaults(run).items())
    return out


def _complex(z):
    return f"{z.real:g}{z.imag:+g}j" if z.imag else f"{z.real:g}"


def _value_text(v):
    return ("true" if v else "false") if isinstance(v, bool) else f"{v:g}"


def non_defaults(run):
    """Every parameter of both FMUs whose value in the run differs from its start value in
    the model description (what --set, the design options and x0 changed)."""
    from .master import CONTROLLER_FMU, PLANT_FMU, load

    files = {"plant": load(run.kwargs.get("plant_fmu", PLANT_FMU)),
             "controller": load(run.kwargs.get("controller_fmu", CONTROLLER_FMU))}
    out = {}
    for key, value in run.result.parameters.items():
        fmu, name = key.split(".", 1)
        var = files[fmu].variables[name]
        start = var.start
        if var.type == "Boolean":
            default = str(start).lower() in ("true", "1")
        elif start is None:
            default = None
        else:
            default = float("inf") if str(start).upper() == "INF" else float(start)
        if default is None or value != default:
            out[key] = value
    return out


def write_metrics_csv(runs, path, with_paper=True):
    """One row per run: its settings, the gain in use, every metric (empty where it does not
    apply) and, for the paper's runs, the paper's values."""
    keys = [k for k in runs[0].metrics]
    setting_keys = list(dict.fromkeys(k for r in runs for k in settings_of(r)))
    paper_keys = [f"paper_{sig}_{key}" for key in PAPER_KEY for sig, _ in ANGLES] if with_paper else []
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["run"] + setting_keys + ["K1", "K2", "K3", "K4"] + keys + ["error"] + paper_keys)
        for r in runs:
            theirs = paper.PAPER_TABLE.get(r.label, {})
            settings = settings_of(r)
            w.writerow(
                [r.label] + [settings.get(k, "") for k in setting_keys]
                + [repr(float(v)) for v in r.result.gains]
                + [_csv_number(r.metrics[k]) for k in keys] + [r.error]
                + ([repr(theirs[(sig, PAPER_KEY[key])]) if (sig, PAPER_KEY[key]) in theirs else ""
                    for key in PAPER_KEY for sig, _ in ANGLES] if with_paper else [])
            )
    return path


def _csv_number(v):
    if isinstance(v, bool):
        return str(v)
    return "" if np.isnan(v) else repr(float(v))


def write_trajectories(runs, out):
    return [r.result.to_csv(out / f"trajectory_{r.stem}.csv") for r in runs]


def _setup_lines(runs):
    """What ran, from the runs themselves: the settings every run shares, then each run's own."""
    per_run = [settings_of(r) for r in runs]
    shared = {k: v for k, v in per_run[0].items() if all(s.get(k) == v for s in per_run)}
    names = {"design": "design", "poles": "poles", "q": "Q = diag", "r": "R", "sample_period": "sample period Ts (s)",
             "u_max": "voltage limit u_max (V)", "x0": "initial state x0", "start_time": "start time (s)",
             "stop_time": "stop time (s)", "step": "communication step (s)", "ordering": "ordering",
             "engine": "co-simulation engine",
             "set_point": "arm set-point step VALUE@TIME", "non_default_parameters": "non-default parameters",
             "horizon": "MPC horizon (steps)", "mpc_block": "MPC samples per prediction step",
             "theta1_max": "MPC arm bound theta1_max (rad)"}
    lines = [f"- {names.get(k, k)}: {v if v != '' else 'none'}" for k, v in shared.items()]
    for r, s in zip(runs, per_run):
        own = {k: v for k, v in s.items() if k not in shared}
        if own:
            lines.append(f"- {r.label}: " + "; ".join(f"{names.get(k, k)} {v if v != '' else 'none'}"
                                                    for k, v in own.items()))
    tolerances = sorted({_parameter(r, "plant.tolerance") for r in runs})
    linear = any(_parameter(r, "plant.linear") for r in runs)
    law = ("u = -K (x - x_ref) sampled every Ts and held" if all(s["design"] != "mpc" for s in per_run) else
           "the MPC's first move (a QP over the horizon, |u| <= u_max) sampled every Ts and held")
    lines.append(f"- plant FMU: RotaryInvertedPendulum, {'linearized' if linear else 'nonlinear'}, internal "
                 f"Dormand-Prince 5(4) at tolerance {', '.join(f'{v:g}' for v in tolerances)}; controller FMU: "
                 f"StateFeedbackController, {law}")
    return lines


def _outcome_lines(runs, warnings=()):
    """Failures, falls, divergence, design-model mismatches and option warnings, as list items."""
    lines = [f"- warning: {w}" for w in warnings]
    for r in runs:
        prefix = f"{r.label}: " if len(runs) > 1 else ""
        lines += [f"- {prefix}{line}" for line in experiment.outcome(r) + experiment.design_mismatch(r.result)]
    return lines


def _command_lines(command):
    return ["Command:", "", "```sh", command, "```", ""] if command else []


def paper_report(runs, claims, out, command=None):
    """Everything for the paper's experiment in out/; returns the text printed to the terminal."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    by = {r.label: r for r in runs}
    lqr = [by[f"LQR Q{i}"] for i in (1, 2, 3)]
    periods = sorted({_parameter(r, "controller.sample_period") for r in lqr})
    ts = ", ".join(f"{v * 1e3:g} ms" for v in periods)
    figs = {
        "fig2_fsf.png": plots.angles([by["FSF"]], out / "fig2_fsf.png", "Fig. 2: arm and pendulum angle with FSF (pole placement)"),
        "fig3_lqr_q1_q3.png": plots.angles(lqr, out / "fig3_lqr_q1_q3.png", f"Fig. 3: LQR with Q1, Q2, Q3 (discrete, Ts = {ts})"),
        "fig4_fsf_vs_lqr.png": plots.angles([by["FSF"], by["LQR Q3"]], out / "fig4_fsf_vs_lqr.png", "Fig. 4: FSF against LQR (Q3)"),
        "control_voltage.png": plots.voltage(runs, out / "control_voltage.png"),
    }
    write_metrics_csv(runs, out / "metrics.csv")
    write_trajectories(runs, out)

    t3 = paper_table(runs, ["LQR Q1", "LQR Q2", "LQR Q3"])
    t4 = paper_table(runs, ["FSF", "LQR Q3"])
    ex, gn = extra_table(runs), gains_table(runs)
    notes = [rise_note(by["FSF"]), PEAK_NOTE, PAPER_NOTE]
    outcome = _outcome_lines(runs)
    text = "\n\n".join([
        "Table 3: pendulum and arm angle with respect to the weighting matrix Q, ours (paper)\n" + text_table(*t3),
        "Table 4: FSF against LQR (Q3), ours (paper)\n" + text_table(*t4),
        "Beyond the paper's tables\n" + text_table(*ex),
        "\n".join(notes + ["(*) the paper's pendulum 'peak value', see (b)."]),
        "The paper's claims, evaluated on the numbers above:\n" + "\n".join(claims_lines(claims)),
    ] + (["What went wrong or differs:\n" + "\n".join(outcome)] if outcome else []))

    q = {r.label: settings_of(r)["q"] for r in runs}
    md = ["# Closed loop: the paper's experiment", "",
          "FSF (pole placement) and discrete LQR with Q1, Q2, Q3 (ZOH model), the plant and controller FMUs "
          "coupled by rip.master. The settings below are read back from the FMUs after initialization.", ""]
    md += _command_lines(command)
    md += ["## Settings", ""] + _setup_lines(runs) + [""]
    md += [f"- Q of {label}: diag({v.replace(' ', ', ')})" for label, v in q.items()] + [""]
    if outcome:
        md += ["## What went wrong or differs", ""] + outcome + [""]
    md += ["## Table 3: LQR with Q1, Q2, Q3", "", markdown_table(*t3), ""]
    md += ["## Table 4: FSF against LQR (Q3)", "", markdown_table(*t4), ""]
    md += ["## Beyond the paper's tables", "", markdown_table(*ex), ""]
    md += [f"- {n}" for n in notes] + ["- (*) the paper's pendulum 'peak value', see (b).", ""]
    md += ["## The paper's claims", "", "Evaluated from the metrics above at each run:", ""]
    md += claims_lines(claims) + [""]
    md += ["## Gains", "", "u = -K (x - x_ref), computed by the controller FMU at initialization; the paper's "
           "from its rounded model (Eq. 19, 22-24).", "", markdown_table(*gn), ""]
    md += ["## Metric definitions", ""] + [f"- {d}" for d in definitions(runs)] + [""]
    md += ["## Figures", ""] + [f"![{name}]({name})\n" for name in figs]
    md += ["## Files", "", "- `metrics.csv`: the settings, the gain and every metric of every run, with the "
           "paper's values",
           "- " + ", ".join(f"`trajectory_{r.stem}.csv`" for r in runs)
           + ": every output of both FMUs at every communication point", ""]
    (out / "report.md").write_text("\n".join(md))
    return text


def qp_lines(run):
    """The MPC's solves over the run (design = mpc), as list items; [] for the other designs.
    Each communication point of the loop is a sample instant (the step is the sample period)."""
    if run.kwargs.get("design") != "mpc" or run.result is None:
        return []
    cols = run.result.columns()
    if "controller.qp_status" not in cols:
        return []
    status = np.asarray(cols["controller.qp_status"], dtype=int)
    iterations = np.asarray(cols["controller.qp_iterations"], dtype=int)
    solve_time = np.asarray(cols["controller.qp_solve_time"], dtype=float)
    names = {0: "no MPC move", 1: "unconstrained (the DLQR move keeps every bound, no QP)", 2: "QP solved",
             3: "QP failed: the limited DLQR move applied"}
    lines = [f"- {names[k]}: {np.count_nonzero(status == k)} of {len(status)} samples" for k in (1, 2, 3, 0)
             if np.count_nonzero(status == k)]
    solved = status >= 2
    if solved.any():
        it = iterations[solved]
        lines.append(f"- interior-point iterations per QP: median {np.median(it):g}, max {it.max()}")
        t = solve_time[solved] * 1e6
        lines.append(f"- time per QP, measured in the FMU: median {np.median(t):.0f} us, 99th percentile "
                     f"{np.percentile(t, 99):.0f} us, max {t.max():.0f} us")
    moves = status >= 1
    if moves.any():
        t = solve_time[moves] * 1e6
        lines.append(f"- time per sample with the unconstrained check: median {np.median(t):.1f} us")
    return lines


def single_report(run, out, command=None, warnings=()):
    """report.md, metrics.csv, the trajectory and figures of one scenario; returns the printed text."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    figs = {
        "trajectory.png": plots.angles([run], out / "trajectory.png", f"{run.label}: arm and pendulum angle"),
        "control_voltage.png": plots.voltage([run], out / "control_voltage.png"),
    }
    write_metrics_csv([run], out / "metrics.csv", with_paper=False)
    write_trajectories([run], out)
    table, gains = single_table(run), gains_table([run], with_paper=False)
    outcome = _outcome_lines([run], warnings)
    text = f"{run.label}\n" + text_table(*table) + "\n\n" + text_table(*gains) + "\n\n" + rise_note(run)
    if outcome:
        text += "\n\n" + "\n".join(line.removeprefix("- ") for line in outcome)
    qp = qp_lines(run)
    if qp:
        text += "\n\nMPC solves:\n" + "\n".join(line.removeprefix("- ") for line in qp)
    md = [f"# Closed loop: {run.label}", "", f"Scenario: {experiment.describe(run.kwargs)}.", ""]
    if run.kwargs.get("rig") is not None:
        from . import rigs

        title, source = rigs.describe(run.kwargs["rig"])
        md += [f"Rig: {title}. Source: {source}. Its parameters set the plant and the controller's design model "
               "alike (plant.u_sat and controller.u_max are its voltage limit); --set overrides them.", ""]
    md += _command_lines(command)
    md += ["## Settings", "", "Read back from the FMUs after initialization.", ""] + _setup_lines([run]) + [""]
    if outcome:
        md += ["## What went wrong or differs", ""] + outcome + [""]
    md += ["## Metrics", "", markdown_table(*table), "", f"- {rise_note(run)}", ""]
    md += ["## Gains", "", markdown_table(*gains), ""]
    if qp:
        md += ["## MPC solves", "", "The QP statistics of every sample (controller outputs qp_status, "
               "qp_iterations, qp_solve_time; the times are wall-clock on the machine that ran it).", ""] + qp + [""]
    md += ["## Metric definitions", ""] + [f"- {d}" for d in definitions([run])] + [""]
    md += ["## Figures", ""] + [f"![{name}]({name})\n" for name in figs]
    md += ["## Files", "", "- `metrics.csv`: the settings, the gain and every metric",
           f"- `trajectory_{run.stem}.csv`: every output of both FMUs at every communication point"
           + (" up to the refused step" if run.error else ""), ""]
    (out / "report.md").write_text("\n".join(md))
    return text
