"""What the MPC (controller design = mpc) costs per sample and what it buys, printed side by side:

    python -m rip.mpc_bench [--grid N] [--figure PATH]

1. Solve time per sample, as the controller FMU measures it (its output qp_solve_time, wall
   clock), in a closed loop released from theta2 = 0.15 rad at u_max = 6 V for 3 s (the DLQR
   move would be 20 V, so the limit is active for the first samples): horizons of 10, 20 and
   40 steps at the 1 ms sample period, and horizons of 0.4 s in 40, 20 and 10 prediction steps
   (mpc_block 10, 20, 40). Median and 99th percentile over the samples that solved a QP,
   against the 1 ms sample period.
2. Region of attraction at u_max = 6 V: FSF, LQR Q3 (their moves clipped at 6 V) and the MPC
   of the same weights with the default horizon (20 x 1 ms) and the three 0.4 s horizons,
   released from theta2(0) and omega2(0) on an N x N grid with the arm at rest, balanced or
   fell within 4 s (the criterion of the design-space scenario). The area of the balanced
   cells (rad x rad/s), and the largest angle caught at rest found by bisection (to 1 mrad).

Nothing is asserted; the measured figures are in docs/mpc.md.
"""

import argparse
import time
from pathlib import Path

import numpy as np

from . import design_space, paper
from .master import simulate
from .sweep import sweep

U_MAX = 6.0
SAMPLE_PERIOD = 1e-3
HORIZONS = ((10, 1), (20, 1), (40, 1), (40, 10), (20, 20), (10, 40))


def _mpc(horizon, block):
    return {**design_space.paper_point("MPC"), "controller.horizon": horizon, "controller.mpc_block": block}


ROA_DESIGNS = {
    "FSF": design_space.paper_point("FSF"),
    "LQR Q3": design_space.paper_point("LQR Q3"),
    "MPC 20 x 1 ms": _mpc(20, 1),
    "MPC 40 x 10 ms": _mpc(40, 10),
    "MPC 20 x 20 ms": _mpc(20, 20),
    "MPC 10 x 40 ms": _mpc(10, 40),
}
ROA_STOP_TIME = 4.0
ANGLES = (0.0, 0.4)
RATES = (-3.0, 3.0)


def solve_times():
    rows = []
    for horizon, block in HORIZONS:
        start = time.perf_counter()
        run = simulate(design="mpc", x0=(0, 0.15, 0, 0), stop_time=3.0, engine="native",
                       controller_parameters={"u_max": U_MAX, "horizon": horizon, "mpc_block": block})
        wall = time.perf_counter() - start
        status = run.controller["qp_status"]
        solved = status == 2
        t = run.controller["qp_solve_time"][solved] * 1e6
        it = run.controller["qp_iterations"][solved]
        check = run.controller["qp_solve_time"][status == 1] * 1e6
        rows.append([f"{horizon} x {block * SAMPLE_PERIOD * 1e3:g} ms", str(int(solved.sum())),
                     f"{np.median(it):g}", f"{np.median(t):.0f}", f"{np.percentile(t, 99):.0f}",
                     f"{np.percentile(t, 99) / (SAMPLE_PERIOD * 1e6):.0%}", f"{np.median(check):.2f}",
                     f"{wall:.2f}", str(int(np.count_nonzero(status == 3)))])
    header = ["horizon", "QPs solved", "iterations (median)", "QP time median (us)", "QP time p99 (us)",
              "p99 / sample period", "no-QP sample (us)", "3 s run wall (s)", "fallbacks"]
    return header, rows


def balanced(design, angle, rate=0.0, engine="native"):
    point = ROA_DESIGNS[design]
    params = {k.removeprefix("controller."): v for k, v in point.items() if k.startswith("controller.")}
    run = simulate(design=point["design"], x0=(0, angle, 0, rate), stop_time=ROA_STOP_TIME, engine=engine,
                   controller_parameters={**params, "u_max": U_MAX})
    theta2 = run.plant["theta2"]
    return bool(np.max(np.abs(theta2)) < np.pi / 2 and abs(theta2[-1]) < 2e-3)


def largest_angle_at_rest(design):
    lo, hi = 0.05, 0.4
    while hi - lo > 1e-3:
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if balanced(design, mid) else (lo, mid)
    return lo


def region_of_attraction(n, figure):
    angles, rates = np.linspace(*ANGLES, n), np.linspace(*RATES, n)
    points = []
    for label, design in ROA_DESIGNS.items():
        for a in angles:
            for w in rates:
                points.append({**design, "stop_time": ROA_STOP_TIME, "plant.theta2_0": a, "plant.omega2_0": w,
                               "controller.u_max": U_MAX, "meta.design": label})
    start = time.perf_counter()
    table = sweep(points, engine="native", progress=False)
    wall = time.perf_counter() - start
    table["balanced"] = design_space._balanced(table)
    cell = (angles[1] - angles[0]) * (rates[1] - rates[0])
    header = ["design", "balanced cells", f"area (rad x rad/s, of {np.ptp(ANGLES) * np.ptp(RATES):g})",
              "largest angle at rest (rad)"]
    rows = []
    for label in ROA_DESIGNS:
        ok = table.loc[table["meta.design"] == label, "balanced"]
        rows.append([label, f"{int(ok.sum())} of {len(ok)}", f"{ok.sum() * cell:.3f}",
                     f"{largest_angle_at_rest(label):.3f}"])
    _figure(table, angles, rates, figure)
    return header, rows, wall, len(points)


def _figure(table, angles, rates, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    cmap = ListedColormap(["#d62728", "#2ca02c"])
    fig, axes = plt.subplots(2, 3, figsize=(13, 8.4), sharex=True, sharey=True)
    for ax, label in zip(axes.flat, ROA_DESIGNS):
        rows = table[table["meta.design"] == label]
        grid = rows["balanced"].to_numpy(dtype=float).reshape(len(angles), len(rates)).T
        ax.pcolormesh(design_space._edges(angles), design_space._edges(rates), grid, cmap=cmap, vmin=0, vmax=1)
        ax.set_title(f"{label}: {int(rows['balanced'].sum())} of {len(rows)} balanced", fontsize=10)
    for ax in axes[-1]:
        ax.set_xlabel("initial pendulum angle theta2(0) (rad)")
    for ax in axes[:, 0]:
        ax.set_ylabel("initial pendulum rate omega2(0) (rad/s)")
    fig.legend(handles=[Patch(color="#2ca02c", label="balanced"), Patch(color="#d62728", label="fell")],
               loc="lower center", ncol=2, fontsize=9)
    fig.suptitle(f"Region of attraction at u_max = {U_MAX:g} V, arm at rest, within {ROA_STOP_TIME:g} s: the "
                 "clipped FSF and LQR Q3 against the MPC of Q3 (horizon x prediction step)", fontsize=10)
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None):
    from .sweep import output_folder

    p = argparse.ArgumentParser(prog="python -m rip.mpc_bench", description=__doc__.split("\n\n")[0])
    p.add_argument("--grid", type=int, default=16, help="points per axis of the region-of-attraction grid")
    p.add_argument("--figure", type=Path, default=Path("out") / "mpc_region_of_attraction.png",
                   help="where to write the region-of-attraction figure (default out/mpc_region_of_attraction.png)")
    args = p.parse_args(argv)
    if args.grid < 2:
        p.error(f"--grid {args.grid}: at least 2 points per axis")
    output_folder(p, "--figure", args.figure, file=True)
    from .report import text_table

    print(f"Solve time per sample, measured in the FMU (released from 0.15 rad at {U_MAX:g} V, sample period "
          f"{SAMPLE_PERIOD * 1e3:g} ms, Q3, R = {paper.R:g})")
    print(text_table(*solve_times()))
    print()
    header, rows, wall, n = region_of_attraction(args.grid, args.figure)
    print(f"Region of attraction at {U_MAX:g} V: theta2(0) in {ANGLES} rad x omega2(0) in {RATES} rad/s, "
          f"{args.grid} x {args.grid} grid ({n} runs of {ROA_STOP_TIME:g} s in {wall:.0f} s on Dask, native engine)")
    print(text_table(header, rows))
    print(f"\nFigure: {args.figure}")


if __name__ == "__main__":
    main()
