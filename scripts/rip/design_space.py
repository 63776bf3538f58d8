"""./scripts/run --scenario design-space: three analyses of the design space, run by rip.sweep.

1. Energy against speed: discrete LQR over a log-spaced grid of (q1, q2, R) and pole
   placement over a grid of pole radius and damping; effort (integral u^2) and cost against
   the pendulum and arm settling times, the Pareto front, the paper's four designs on it.
   Every cost uses the same weights, the paper's Q3 and R = 1 (an LQR design's own cost would
   weigh each run differently): LQR gains are first designed by the controller FMU (a one-step
   run), then run as 'manual' gains with the Q3 weights in the cost output.
2. Region of attraction: initial pendulum angle against the voltage limit u_max (at rest),
   and initial angle against initial rate (at one u_max), for FSF and LQR Q3: balanced or fell.
3. Robustness: Monte Carlo, uniform +-10 % on the plant's m2, J1, J2, Rm, Kt, Kb with each
   controller designed on the nominal values; failure rate, settling times and peak voltage.
"""

import math
import time
from pathlib import Path

import matplotlib
import numpy as np

from . import paper, report
from .sweep import ENGINES, dask_client, pareto_front, sweep, worker_count, write_table

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (after choosing the backend)

ANALYSES = ("energy", "attraction", "robustness")
Q3_COST = {"controller.q1": 100.0, "controller.q2": 20.0, "controller.q3": 10.0, "controller.q4": 1.0,
           "controller.r": 1.0}
# The paper's FSF: its second pole pair is 2.61 times as far from the origin as the first.
FSF_RADIUS_RATIO = abs(paper.FSF_POLES[2]) / abs(paper.FSF_POLES[0])
UNCERTAIN = ("m2", "J1", "J2", "Rm", "Kt", "Kb")
SPREAD = 0.10
PAPER_DESIGNS = ("FSF", "LQR Q1", "LQR Q2", "LQR Q3")
ROA_DESIGNS = ("FSF", "LQR Q3", "MPC")
# The MPC of the maps: Q3 and R = 1 as LQR Q3, the voltage limit as a hard bound, a horizon of
# 10 prediction steps of 40 ms (0.4 s; docs/mpc.md compares horizons: as far ahead as 40 steps of
# 10 ms, it catches as much for a tenth of the solve time).
MPC_HORIZON, MPC_BLOCK = 10, 40
ROA_STOP_TIME = 5.0  # s: a pendulum that is caught settles within 3 s; one that is not has fallen by then
ROA_RATE_U_MAX = 6.0  # V: the voltage limit of the angle-against-rate map
ROA_ANGLES, ROA_RATES, ROA_LIMITS = (0.05, 1.2), (-6.0, 6.0), (0.5, 30.0)  # rad, rad/s, V: the maps' ranges
MARKERS = {"FSF": "s", "LQR Q1": "^", "LQR Q2": "D", "LQR Q3": "*"}


def add_options(group):
    def add(flag, **kw):  # an option the parser may have already (another scenario's, e.g. --engine)
        if flag not in group._option_string_actions:
            group.add_argument(flag, **kw)

    add("--scheduler", metavar="ADDRESS",
        help="an existing Dask scheduler, e.g. tcp://10.0.0.5:8786 (default: a LocalCluster here)")
    add("--workers", type=worker_count, default=2, help="LocalCluster worker processes (default 2)")
    add("--engine", choices=ENGINES, help="co-simulation engine (default: native where built, else fmpy)")
    add("--analyses", nargs="+", choices=ANALYSES, default=list(ANALYSES), metavar="NAME",
        help=f"which analyses to run (default all: {' '.join(ANALYSES)})")
    add("--scale", type=float, default=1.0,
        help="fraction of the full grids and samples (default 1: 448 LQR and 400 pole-placement "
             "designs, 3 x 2 maps of 20 x 20, 1000 samples per design); 0.05 for a quick look")
    add("--seed", type=int, default=2024, help="seed of the Monte Carlo samples (default 2024)")


def _n(full, scale, least=2):
    return max(least, int(round(full * scale)))


def _axis(full, scale):
    """Points along one axis of a 2-D grid scaled to `scale` of its full size."""
    return _n(full, math.sqrt(scale))


def grid_sizes(scale):
    """The number of points along each grid of the three analyses at `scale` of the full size."""
    side = scale ** (1 / 3)
    return {"q1": _n(8, side), "q2": _n(7, side), "r": _n(8, side), "radius": _axis(20, scale),
            "damping": _axis(20, scale), "map": _axis(20, scale), "samples": _n(1000, scale)}


def grid_lines(args):
    """What the scale chose, for the report: every grid and its resolution."""
    g = grid_sizes(args.scale)
    n = g["map"]
    lines = [f"Scale {args.scale:g} of the full grids (`--scale`; 1 is the full size):", ""]
    if "energy" in args.analyses:
        lines.append(f"- energy: {g['q1']} x {g['q2']} x {g['r']} = {g['q1'] * g['q2'] * g['r']} LQR designs "
                     f"(q1, q2, R log-spaced) and {g['radius']} x {g['damping']} = {g['radius'] * g['damping']} "
                     "pole placements, and the paper's four;")
    if "attraction" in args.analyses:
        lines.append(f"- region of attraction: maps of {n} x {n} per design; theta2(0) from {ROA_ANGLES[0]:g} to "
                     f"{ROA_ANGLES[1]:g} rad in steps of {np.ptp(ROA_ANGLES) / (n - 1):.3g} rad, omega2(0) from "
                     f"{ROA_RATES[0]:g} to {ROA_RATES[1]:g} rad/s in steps of {np.ptp(ROA_RATES) / (n - 1):.3g} rad/s, "
                     f"{n} voltage limits log-spaced from {ROA_LIMITS[0]:g} to {ROA_LIMITS[1]:g} V;")
    if "robustness" in args.analyses:
        lines.append(f"- robustness: {g['samples']} plants per design.")
    return lines + [""]


def paper_point(label):
    """A paper design as a sweep point (its own design method and weights)."""
    if label == "FSF":
        point = {"design": "pole_placement"}
        for i, p in enumerate(paper.FSF_POLES, start=1):
            point[f"controller.p{i}_re"], point[f"controller.p{i}_im"] = p.real, p.imag
        return point
    if label == "MPC":
        return {"design": "mpc", **{f"controller.q{i}": v for i, v in enumerate(paper.Q["Q3"], start=1)},
                "controller.r": paper.R, "controller.horizon": MPC_HORIZON, "controller.mpc_block": MPC_BLOCK}
    q = paper.Q[label.split()[-1]]
    return {"design": "dlqr", **{f"controller.q{i}": v for i, v in enumerate(q, start=1)}, "controller.r": paper.R}


def _common(args):
    x0 = dict(zip(("theta1_0", "theta2_0", "omega1_0", "omega2_0"), args.x0))
    point = {"stop_time": args.stop_time, "step": args.step, "ordering": args.ordering}
    point.update({f"plant.{k}": v for k, v in x0.items()})
    point.update({f"plant.{k}": v for k, v in args.plant_parameters.items()})
    point.update({f"controller.{k}": v for k, v in args.controller_parameters.items()})
    return point


def _sweep(points, args, what):
    start = time.perf_counter()
    print(f"{what}: {len(points)} runs ...")
    table = sweep(points, engine=args.engine, client=args.client)
    seconds = time.perf_counter() - start
    engine = table["engine"].iloc[0] if len(table) else args.engine
    print(f"{what}: {len(points)} runs in {seconds:.1f} s ({engine})")
    return table, {"what": what, "runs": len(points), "seconds": seconds, "engine": engine}


def _balanced(table):
    """The pendulum stayed up (no fall past 90 degrees, no divergence: rip.metrics) and ended in
    its settling band for good."""
    return ((table["status"] == "ok") & table["fell_at"].isna() & table["diverged_at"].isna()
            & np.isfinite(table["theta2_settling_time"]))


# ---- 1. energy against speed ---------------------------------------------------------------

def energy_points(args):
    """LQR (q1, q2, R) and pole-placement (radius, damping) designs, and the paper's four."""
    common = _common(args)
    g = grid_sizes(args.scale)
    n_q1, n_q2, n_r = g["q1"], g["q2"], g["r"]
    lqr = []
    for q1 in np.logspace(0, 3, n_q1):
        for q2 in np.logspace(0, 3, n_q2):
            for r in np.logspace(-2, 1, n_r):
                lqr.append({"design": "dlqr", "controller.q1": q1, "controller.q2": q2, "controller.q3": 1.0,
                            "controller.q4": 1.0, "controller.r": r, "meta.family": "LQR", "meta.paper": ""})
    lqr += [{**paper_point(label), "meta.family": "LQR", "meta.paper": label} for label in PAPER_DESIGNS[1:]]
    pp = []
    n_w, n_z = g["radius"], g["damping"]
    for radius in np.logspace(np.log10(1.0), np.log10(12.0), n_w):
        for zeta in np.linspace(0.35, 0.95, n_z):
            point = {"design": "pole_placement", "meta.family": "pole placement", "meta.paper": "",
                     "meta.radius": radius, "meta.damping": zeta}
            for i, (w, sign) in enumerate(((radius, 1), (radius, -1), (radius * FSF_RADIUS_RATIO, 1),
                                           (radius * FSF_RADIUS_RATIO, -1)), start=1):
                point[f"controller.p{i}_re"] = -zeta * w
                point[f"controller.p{i}_im"] = sign * w * math.sqrt(1 - zeta * zeta)
            pp.append(point)
    pp.append({**paper_point("FSF"), "meta.family": "pole placement", "meta.paper": "FSF",
               "meta.radius": abs(paper.FSF_POLES[0]), "meta.damping": -paper.FSF_POLES[0].real / abs(paper.FSF_POLES[0])})
    return [{**common, **p} for p in lqr], [{**common, **p, **Q3_COST} for p in pp]


def energy(args, out):
    lqr, pp = energy_points(args)
    # LQR: the controller FMU designs K (a one-step run), then the loop runs with those gains
    # and the common Q3 cost weights.
    designed, t1 = _sweep([{**p, "stop_time": p["step"] + 0.0} for p in lqr], args, "energy: LQR gains")
    manual = []
    for p, (_, row) in zip(lqr, designed.iterrows(), strict=True):
        weights = {f"meta.design_{k.split('.')[1]}": p[k] for k in ("controller.q1", "controller.q2", "controller.q3",
                                                                     "controller.q4", "controller.r")}
        gains = {f"controller.manual_K{i}": row[f"K{i}"] for i in range(1, 5)}
        rest = {k: v for k, v in p.items() if not k.startswith(("controller.q", "controller.r"))}
        manual.append({**rest, **weights, **gains, **Q3_COST, "design": "manual"})
    table, t2 = _sweep([p for p, (_, row) in zip(manual, designed.iterrows()) if row["status"] == "ok"] + pp,
                       args, "energy: LQR and pole-placement runs")
    write_table(table, out / "energy")
    figure = energy_figure(table, out / "energy_vs_speed.png")
    return table, energy_summary(table), [figure], [t1, t2]


FRONTS = (("effort", "theta2_settling_time"), ("effort", "theta1_settling_time"),
          ("cost", "theta2_settling_time"), ("cost", "theta1_settling_time"))
LABELS = {"effort": "effort $\\int u^2 dt$ (V$^2$ s)", "cost": "cost $\\int x'Q_3x + u^2 dt$",
          "theta2_settling_time": "pendulum settling time (s)", "theta1_settling_time": "arm settling time (s)"}


def energy_figure(table, path):
    fig, axes = plt.subplots(2, 2, figsize=(11, 8.5))
    for ax, (energy_col, time_col) in zip(axes.flat, FRONTS):
        for family, colour in (("LQR", "C0"), ("pole placement", "C1")):
            rows = table[table["meta.family"] == family]
            ax.scatter(rows[time_col], rows[energy_col], s=7, color=colour, alpha=0.45, lw=0,
                       label=f"{family} ({np.isfinite(rows[time_col]).sum()} settled)")
        front = table[pareto_front(table[time_col], table[energy_col])].sort_values(time_col)
        ax.step(front[time_col], front[energy_col], where="post", color="k", lw=1.2, marker="o", ms=3,
                label="Pareto front")
        for label in PAPER_DESIGNS:
            row = table[table["meta.paper"] == label]
            ax.scatter(row[time_col], row[energy_col], marker=MARKERS[label], s=70, color="C3", edgecolor="k",
                       zorder=5, label=label)
        ax.set_yscale("log")
        ax.set_xlabel(LABELS[time_col])
        ax.set_ylabel(LABELS[energy_col])
        ax.grid(alpha=0.3, which="both")
    axes[0, 0].legend(fontsize=8, loc="upper right")
    fig.suptitle("Energy against speed: discrete LQR and pole-placement designs, released from theta2 = 0.1 rad")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def energy_summary(table):
    """The paper's four designs: effort, cost, settling times and how many designs beat them."""
    header = ["design", "effort (V^2 s)", "cost (Q3)", "pendulum settling (s)", "arm settling (s)",
              "dominated by (effort, arm settling)"]
    rows = []
    t, e = table["theta1_settling_time"].to_numpy(), table["effort"].to_numpy()
    for label in PAPER_DESIGNS:
        row = table[table["meta.paper"] == label].iloc[0]
        better = int(np.sum((t <= row["theta1_settling_time"]) & (e <= row["effort"])
                            & ((t < row["theta1_settling_time"]) | (e < row["effort"]))))
        place = "not settled" if np.isnan(row["theta1_settling_time"]) else (
            "on the front" if better == 0 else f"{better} designs")
        rows.append([label, f"{row['effort']:.4g}", f"{row['cost']:.4g}", f"{row['theta2_settling_time']:.3f}",
                     f"{row['theta1_settling_time']:.3f}", place])
    for family in ("LQR", "pole placement"):
        rows_f = table[table["meta.family"] == family]
        front = pareto_front(t, e) & (table["meta.family"] == family).to_numpy()
        rows.append([f"all {family} ({len(rows_f)})", f"{rows_f['effort'].min():.4g} min",
                     f"{rows_f['cost'].min():.4g} min", f"{rows_f['theta2_settling_time'].min():.3f} min",
                     f"{rows_f['theta1_settling_time'].min():.3f} min", f"{int(front.sum())} on the front"])
    return header, rows


# ---- 2. region of attraction ---------------------------------------------------------------

def attraction_points(args):
    common = {**_common(args), "stop_time": min(args.stop_time, ROA_STOP_TIME)}
    n = grid_sizes(args.scale)["map"]
    angles = np.linspace(*ROA_ANGLES, n)
    limits = np.logspace(*np.log10(ROA_LIMITS), n)
    rates = np.linspace(*ROA_RATES, n)
    points = []
    for label in ROA_DESIGNS:
        design = {**common, **paper_point(label), "meta.design": label}
        for a in angles:
            for u in limits:
                points.append({**design, "meta.map": "angle-voltage", "plant.theta2_0": a, "plant.omega2_0": 0.0,
                               "controller.u_max": u})
            for w in rates:
                points.append({**design, "meta.map": "angle-rate", "plant.theta2_0": a, "plant.omega2_0": w,
                               "controller.u_max": ROA_RATE_U_MAX})
    return points


def attraction(args, out):
    table, t = _sweep(attraction_points(args), args, "region of attraction")
    table["balanced"] = _balanced(table)
    write_table(table, out / "attraction")
    return table, attraction_summary(table), [attraction_figure(table, out / "region_of_attraction.png")], [t]


def attraction_figure(table, path):
    from matplotlib.colors import ListedColormap

    cmap = ListedColormap(["0.55", "#d62728", "#2ca02c"])  # run stopped, fell, balanced
    fig, axes = plt.subplots(2, len(ROA_DESIGNS), figsize=(5 * len(ROA_DESIGNS), 8.5), squeeze=False)
    for j, label in enumerate(ROA_DESIGNS):
        for i, (kind, ycol, ylabel) in enumerate((("angle-voltage", "controller.u_max", "voltage limit u_max (V)"),
                                                  ("angle-rate", "plant.omega2_0",
                                                   "initial pendulum rate omega2(0) (rad/s)"))):
            rows = table[(table["meta.design"] == label) & (table["meta.map"] == kind)]
            xs, ys = np.unique(rows["plant.theta2_0"]), np.unique(rows[ycol])
            grid = np.full((len(ys), len(xs)), np.nan)
            state = np.where(rows["status"] != "ok", 0, np.where(rows["balanced"], 2, 1))
            for x, y, s in zip(rows["plant.theta2_0"], rows[ycol], state):
                grid[np.searchsorted(ys, y), np.searchsorted(xs, x)] = s
            ax = axes[i, j]
            ax.pcolormesh(_edges(xs), _edges(ys, log=kind == "angle-voltage"), grid, cmap=cmap, vmin=-0.5, vmax=2.5)
            if kind == "angle-voltage":
                ax.set_yscale("log")
            ax.set_xlabel("initial pendulum angle theta2(0) (rad)")
            ax.set_ylabel(ylabel)
            at = "at rest" if kind == "angle-voltage" else f"u_max = {ROA_RATE_U_MAX:g} V"
            ax.set_title(f"{label}: {at}", fontsize=10)
    from matplotlib.patches import Patch

    fig.legend(handles=[Patch(color="#2ca02c", label="balanced"), Patch(color="#d62728", label="fell"),
                        Patch(color="0.55", label="run stopped (an FMU refused a step)")],
               loc="lower center", ncol=3, fontsize=9)
    fig.suptitle(f"Region of attraction: released from theta2(0) with the arm at rest, balanced or fell "
                 f"within {table['stop_time'].iloc[0]:g} s")
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _edges(centres, log=False):
    c = np.log(centres) if log else centres
    mid = (c[1:] + c[:-1]) / 2
    e = np.concatenate([[c[0] - (mid[0] - c[0])], mid, [c[-1] + (c[-1] - mid[-1])]])
    return np.exp(e) if log else e


def attraction_summary(table):
    """The largest initial angle (at rest) each design still catches, per voltage limit."""
    rows_av = table[table["meta.map"] == "angle-voltage"]
    limits = np.unique(rows_av["controller.u_max"])
    shown = limits[np.linspace(0, len(limits) - 1, min(5, len(limits))).round().astype(int)]
    header = ["design"] + [f"u_max = {u:.3g} V" for u in shown] + [f"caught at {ROA_RATE_U_MAX:g} V (angle x rate)"]
    rows = []
    for label in ROA_DESIGNS:
        mine = rows_av[rows_av["meta.design"] == label]
        cells = [label]
        for u in shown:
            ok = mine[(mine["controller.u_max"] == u) & mine["balanced"]]
            cells.append(f"{ok['plant.theta2_0'].max():.3f} rad" if len(ok) else "none")
        rate = table[(table["meta.map"] == "angle-rate") & (table["meta.design"] == label)]
        cells.append(f"{rate['balanced'].mean():.0%} of the map")
        rows.append(cells)
    return header, rows


# ---- 3. robustness -------------------------------------------------------------------------

def robustness_points(args):
    common = _common(args)
    rng = np.random.default_rng(args.seed)
    n = grid_sizes(args.scale)["samples"]
    # the same plants for every design (common random numbers): the designs differ, not the draws
    factors = rng.uniform(1 - SPREAD, 1 + SPREAD, size=(n, len(UNCERTAIN)))
    points = []
    for label in PAPER_DESIGNS:
        design = {**common, **paper_point(label), "meta.design": label}
        if label == "FSF":
            design.update(Q3_COST)
        for k, f in enumerate(factors):
            plant = {f"plant.{name}": paper.TABLE2[name] * x for name, x in zip(UNCERTAIN, f)}
            points.append({**design, **plant, "meta.sample": k})
    return points


def robustness(args, out):
    table, t = _sweep(robustness_points(args), args, "robustness")
    table["balanced"] = _balanced(table)
    table["failed"] = ~(table["balanced"] & np.isfinite(table["theta1_settling_time"]))
    write_table(table, out / "robustness")
    return table, robustness_summary(table), [robustness_figure(table, out / "robustness.png")], [t]


def robustness_figure(table, path):
    cols = (("theta2_settling_time", "pendulum settling time (s)"), ("theta1_settling_time", "arm settling time (s)"),
            ("peak_voltage", "peak voltage max |u| (V)"))
    fig, axes = plt.subplots(1, 3, figsize=(12, 4.6))
    for ax, (col, label) in zip(axes, cols):
        data = [table.loc[(table["meta.design"] == d) & ~table["failed"], col].to_numpy() for d in PAPER_DESIGNS]
        ax.violinplot(data, showmedians=True, showextrema=True)
        failed = [table.loc[table["meta.design"] == d, "failed"].mean() for d in PAPER_DESIGNS]
        ax.set_xticks(range(1, len(PAPER_DESIGNS) + 1), [f"{d}\n{f:.0%} failed" for d, f in zip(PAPER_DESIGNS, failed)])
        ax.set_ylabel(label)
        ax.grid(alpha=0.3, axis="y")
    n = int(table["meta.sample"].max()) + 1
    fig.suptitle(f"Robustness: {n} plants with m2, J1, J2, Rm, Kt, Kb uniform within +-10 %, controllers "
                 "designed on the nominal model (runs that failed left out)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def robustness_summary(table):
    header = ["design", "samples", "failure rate", "pendulum settling (s) median [5 %, 95 %]",
              "arm settling (s) median [5 %, 95 %]", "peak voltage (V) median [5 %, 95 %]"]
    rows = []
    for label in PAPER_DESIGNS:
        mine = table[table["meta.design"] == label]
        ok = mine[~mine["failed"]]
        cells = [label, str(len(mine)), f"{mine['failed'].mean():.1%}"]
        for col in ("theta2_settling_time", "theta1_settling_time", "peak_voltage"):
            if len(ok) == 0:
                cells.append("n/a")
                continue
            lo, med, hi = np.percentile(ok[col], [5, 50, 95])
            cells.append(f"{med:.3f} [{lo:.3f}, {hi:.3f}]")
        rows.append(cells)
    return header, rows


# ---- the scenario --------------------------------------------------------------------------

TITLES = {"energy": "Energy against speed", "attraction": "Region of attraction", "robustness": "Robustness"}
DESCRIPTIONS = {
    "energy": "Discrete LQR (Ts = 1 ms) over q1 in [1, 1000], q2 in [1, 1000] and R in [0.01, 10], log-spaced, "
              "q3 = q4 = 1, and pole placement with two pole pairs of one damping in [0.35, 0.95], the first at "
              "radius 1 to 12 rad/s (log-spaced) and the second 2.61 times as far (the ratio of the paper's FSF "
              "poles), each released from theta2 = 0.1 rad. The paper's four designs are run too and marked. Effort "
              "is the controller's integral of u^2; every cost is weighted with Q3 = diag(100, 20, 10, 1), R = 1 "
              "(the LQR gains are designed by the controller FMU, then run as manual gains with those weights). "
              "The Pareto front (black) is over all designs: no other design settles sooner with less effort "
              "(or cost). Runs that did not settle are left out of the plots.",
    "attraction": "FSF, LQR Q3 and MPC released from theta2(0) with the arm at rest, against the voltage limit "
                  "u_max (top), and against the initial pendulum rate omega2(0) at u_max = 6 V (bottom). FSF and "
                  "LQR clip their unbounded move at u_max; the MPC (Q3, R = 1, a horizon of 10 prediction steps "
                  "of 40 ms, the terminal cost of the DLQR at 40 ms) plans with |u| <= u_max. Balanced: "
                  "|theta2| stayed below 90 degrees and ended inside the 0.002 rad band for good; a run "
                  "an FMU stopped (a refused step) is shown apart.",
    "robustness": "Each of the paper's four designs, its gains designed on the nominal (Table 2) model, run on "
                  "plants whose m2, J1, J2, Rm, Kt and Kb are drawn uniformly within +-10 % of nominal (the same "
                  "draws for every design). Failed: fell, or the pendulum or arm did not settle within the run. Without a "
                  "voltage limit the peak voltage is the first sample, -K x0, the same for every plant.",
}
RUNNERS = {"energy": energy, "attraction": attraction, "robustness": robustness}


def main(args):
    """Run the chosen analyses, write out/design-space/ and return the text to print."""
    if not (0 < args.scale < math.inf):
        raise ValueError(f"--scale {args.scale}: must be a finite number > 0")
    out = Path(args.out) / "design-space"
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    sections, timings, md = [], [], ["# Design space: sweeps on Dask", "", *grid_lines(args)]
    with dask_client(args.scheduler, args.workers) as args.client:
        results = [(name, *RUNNERS[name](args, out)) for name in args.analyses]
    for name, table, summary, figures, t in results:
        timings += t
        sections.append(f"{TITLES[name]}\n" + report.text_table(*summary))
        md += [f"## {TITLES[name]}", "", DESCRIPTIONS[name], "", report.markdown_table(*summary), ""]
        md += [f"![{f.name}]({f.name})\n" for f in figures]
        parquet = f", `{name}.parquet`" if (out / f"{name}.parquet").exists() else ""
        md += [f"Every run, one row each: `{name}.csv`{parquet}", ""]
    total = time.perf_counter() - start
    header = ["sweep", "runs", "wall time (s)", "per run (ms)", "engine"]
    rows = [[t["what"], str(t["runs"]), f"{t['seconds']:.1f}", f"{1e3 * t['seconds'] / t['runs']:.2f}", t["engine"]]
            for t in timings]
    workers = "the scheduler's workers" if args.scheduler else f"a LocalCluster of {args.workers} worker processes"
    sections.append(f"Wall time on {workers} ({total:.0f} s in all)\n" + report.text_table(header, rows))
    md += ["## Wall time", "", f"On {workers}; {total:.0f} s in all, figures included.", "",
           report.markdown_table(header, rows), ""]
    (out / "report.md").write_text("\n".join(md))
    return "\n\n".join(sections)
