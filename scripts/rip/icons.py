"""The FMUs' icons, drawn by the build (scripts/build) before the FMUs are packed:

    python -m rip.icons --out target/icons

writes RotaryInvertedPendulum.png (the arm on its motor and the pendulum),
StateFeedbackController.png (the feedback u = -K x) and ArmReference.png (a set-point profile),
256 x 256 pixels each. The packers put them in the FMUs: model.png (FMI 2.0) and
terminalsAndIcons/icon.png (FMI 3.0).
"""

import argparse
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import FancyArrowPatch, FancyBboxPatch, Rectangle

SIZE_PX, DPI = 256, 64
NAMES = ("RotaryInvertedPendulum", "StateFeedbackController", "ArmReference")


def _canvas():
    fig = Figure(figsize=(SIZE_PX / DPI, SIZE_PX / DPI), dpi=DPI)
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_xlim(-1, 1)
    ax.set_ylim(-1, 1)
    ax.set_aspect("equal")
    ax.axis("off")
    ax.add_patch(FancyBboxPatch((-0.94, -0.94), 1.88, 1.88, boxstyle="round,pad=0,rounding_size=0.12",
                                facecolor="white", edgecolor="0.3", lw=3))
    return fig, ax


def pendulum():
    fig, ax = _canvas()
    ax.add_patch(Rectangle((-0.22, -0.85), 0.44, 0.55, facecolor="0.55", edgecolor="0.25", lw=2))  # motor
    ax.plot([0, 0], [-0.3, -0.18], color="0.25", lw=6)  # shaft
    ax.plot([0, 0.62], [-0.18, 0.02], color="C0", lw=9, solid_capstyle="round")  # arm
    tip = np.array([0.62, 0.02])
    end = tip + 0.66 * np.array([np.sin(0.25), np.cos(0.25)])
    ax.plot([tip[0], end[0]], [tip[1], end[1]], color="C3", lw=7, solid_capstyle="round")  # pendulum
    ax.plot(*end, "o", color="C3", markersize=14)
    ax.add_patch(FancyArrowPatch((-0.62, -0.05), (-0.12, 0.1), connectionstyle="arc3,rad=-0.5",
                                 arrowstyle="-|>", mutation_scale=18, color="0.35", lw=2))  # the arm turns
    return fig


def controller():
    fig, ax = _canvas()
    ax.add_patch(FancyBboxPatch((-0.42, -0.32), 0.84, 0.64, boxstyle="round,pad=0,rounding_size=0.08",
                                facecolor="#dbe9f6", edgecolor="C0", lw=3))
    ax.text(0, 0, "K", fontsize=34, ha="center", va="center", color="C0", weight="bold")
    arrow = dict(arrowstyle="-|>", mutation_scale=18, color="0.3", lw=3)
    ax.add_patch(FancyArrowPatch((-0.88, 0), (-0.44, 0), **arrow))
    ax.add_patch(FancyArrowPatch((0.44, 0), (0.88, 0), **arrow))
    ax.text(-0.68, 0.1, "x", fontsize=18, ha="center", color="0.3", style="italic")
    ax.text(0.66, 0.1, "u", fontsize=18, ha="center", color="0.3", style="italic")
    ax.text(0, -0.62, "u = -K x", fontsize=15, ha="center", color="0.3")
    return fig


def reference():
    fig, ax = _canvas()
    t = np.linspace(-0.8, 0.8, 400)
    square = 0.45 * np.tanh(12 * np.sin(2 * np.pi * (t + 0.8) / 1.6 * 1.5))
    ax.plot([-0.8, 0.8], [0, 0], color="0.6", lw=2)
    ax.plot(t, square, color="C2", lw=6)
    ax.text(0, -0.72, "theta1_ref", fontsize=14, ha="center", color="0.3")
    return fig


DRAWINGS = {"RotaryInvertedPendulum": pendulum, "StateFeedbackController": controller, "ArmReference": reference}


def write_all(out):
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name in NAMES:
        path = out / f"{name}.png"
        DRAWINGS[name]().savefig(path, dpi=DPI)
        paths.append(path)
    return paths


def main(argv=None):
    from .sweep import output_folder

    p = argparse.ArgumentParser(prog="python -m rip.icons", description=__doc__.split("\n\n")[0])
    p.add_argument("--out", required=True, help="folder of the PNG files")
    args = p.parse_args(argv)
    output_folder(p, "--out", args.out)
    for path in write_all(args.out):
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
