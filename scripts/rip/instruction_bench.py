"""The native master's share of the paper's loop, counted in instructions:

    python -m rip.instruction_bench [--runs N] [--stop-time T]

callgrind (valgrind) counts the instructions of the loop coupled (cosim's System::run) and of
the FMUs alone (System::fmus_alone: each FMU stepped through the same points with its inputs
replayed, fmi2Set + fmi2DoStep, nothing read; the coupled run it makes first to capture those
inputs, and their gathering into a row of sets per step, are left out), less the same runs of
one step (instantiation and initialization, as cargo bench -p cosim takes its loop), on the
paper's SSP (dist/RotaryInvertedPendulumLoop.ssp, discrete LQR Q3, 1 ms steps, as a sweep's
runs: recording the states and u, and reading the effort and cost at the end, what the metrics
need), in each ordering. Beside them, the metrics
a sweep computes after each run (cosim::batch::metrics_of), per step of the run: work a
sweep does beyond the coupled loop, which the FMUs alone do not. An instruction count does not change with the machine's load, which the
CPU-time benchmarks (cargo bench -p cosim, python -m rip.bench) do: this is the figure to
compare two builds by. It is not the time: the coupled loop also loses time to the FMUs and the
master taking the caches from each other in turns, which instructions do not show.

It builds the example cosim/examples/loop_instructions.rs (cargo, release) and runs it under
valgrind: about a minute per ordering with the defaults. Nothing is asserted.
"""

import argparse
import re
import shutil
import subprocess
import sys

from .engine import ROOT, grid_steps
from .sweep import whole_number

EXAMPLE = ROOT / "target" / "release" / "examples" / "loop_instructions"
ORDERINGS = ("gauss-seidel", "jacobi", "jacobi-ivp")
STEP = 1e-3


def build():
    """The example, built as the FMUs are (release, optimized across crates)."""
    subprocess.run(["cargo", "build", "--release", "--quiet", "-p", "cosim", "--example", "loop_instructions"],
                   cwd=ROOT, check=True)


def collected(mode, runs, ordering, stop_time, *functions):
    """Instructions callgrind counts while the example is inside one of `functions` (each
    toggles the count on entry and off on exit, so a function inside another is left out)."""
    command = ["valgrind", "--tool=callgrind", "--callgrind-out-file=/dev/null",
               *(f"--toggle-collect={f}" for f in functions),
               str(EXAMPLE), mode, str(runs), ordering, repr(stop_time)]
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    found = re.search(r"Collected : (\d+)", done.stderr)
    if done.returncode != 0 or found is None:
        raise RuntimeError(f"{' '.join(command)} failed ({done.returncode}):\n{done.stderr[-2000:]}")
    return int(found.group(1))


# What the count of the FMUs alone leaves out, toggled at these functions of cosim: the coupled
# run that captures their inputs, and the gathering of those inputs into rows.
REPLAY_WORK = {"*run_capturing*": "the coupled run that captures their inputs",
               "*Replay*new*": "the gathering of their inputs into rows"}


# The example's function that computes a run's metrics, and nothing else.
METRICS = "*metrics_of_run*"


def check_toggles():
    """Refused if callgrind never enters one of REPLAY_WORK (inlined): the FMUs alone could then
    not be told from it; nor METRICS, whose count would be 0."""
    for function, what in REPLAY_WORK.items():
        if collected("alone", 1, "gauss-seidel", STEP, function) == 0:
            raise RuntimeError(f"callgrind saw no call of cosim's {function.strip('*')} (inlined?): the FMUs "
                               f"alone cannot be told from {what}")
    if collected("metrics", 1, "gauss-seidel", 2 * STEP, METRICS) == 0:
        raise RuntimeError(f"callgrind saw no call of the example's {METRICS.strip('*')} (inlined?): the "
                           "metrics cannot be counted")


def measure(runs, ordering, stop_time):
    """(coupled, FMUs alone) instructions per step of `runs` runs of `stop_time`, less those of
    runs of one step (instantiation, initialization, the plan), as cargo bench -p cosim
    takes its loop = run - init."""
    steps = runs * (round(stop_time / STEP) - 1)

    def loop(mode, *functions):
        return (collected(mode, runs, ordering, stop_time, *functions)
                - collected(mode, runs, ordering, STEP, *functions)) / steps

    return loop("coupled", "*coupled_runs*"), loop("alone", "*alone_runs*", *REPLAY_WORK)


def metrics_per_step(runs, ordering, stop_time):
    """Instructions of the metrics of `runs` runs of `stop_time`, per step of those runs."""
    steps = runs * round(stop_time / STEP)
    return collected("metrics", runs, ordering, stop_time, METRICS) / steps


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m rip.instruction_bench", description=__doc__.split("\n\n")[0])
    p.add_argument("--runs", type=lambda t: whole_number(t, "a count needs at least 1 run"), default=2,
                   help="runs counted per figure (default 2)")
    p.add_argument("--stop-time", type=float, default=10.0, help="length of each run in s (default 10)")
    p.add_argument("--ordering", choices=ORDERINGS, action="append",
                   help="the orderings to count (default: all three)")
    args = p.parse_args(argv)
    try:
        n_steps = grid_steps("gauss-seidel", args.stop_time, STEP, 0.0)  # the runs' grid: 1 ms steps from 0
    except ValueError as e:
        p.error(f"--stop-time {args.stop_time:g}: {e}")
    if n_steps < 2:
        p.error(f"--stop-time {args.stop_time:g}: at least 2 steps of 1 ms (a figure is a run less one of one step)")
    if shutil.which("valgrind") is None:
        p.error("valgrind is not installed (Debian: apt-get install valgrind; ./scripts/system-deps.sh does it)")
    try:
        build()
        check_toggles()
        runs = f"{args.runs} run{'s' if args.runs > 1 else ''}"
        print(f"instructions per 1 ms step of the paper's loop (callgrind; {runs} of {args.stop_time:g} s less "
              "the same of one step, recording the states and u, the effort and cost read at the end)")
        print(f"{'ordering':>12} {'coupled':>9} {'FMUs alone':>11} {'master+%':>9} {'metrics':>8} {'metrics+%':>10}")
        for ordering in args.ordering or ORDERINGS:
            coupled, alone = measure(args.runs, ordering, args.stop_time)
            metrics = metrics_per_step(args.runs, ordering, args.stop_time)
            print(f"{ordering:>12} {coupled:>9,.0f} {alone:>11,.0f} {100 * (coupled / alone - 1):>8.1f}% "
                  f"{metrics:>8,.0f} {100 * metrics / alone:>9.1f}%")
    except (RuntimeError, subprocess.CalledProcessError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    print("master+% = coupled / FMUs alone - 1, in instructions (the target, <= 20 %, is in CPU time: "
          "cargo bench -p cosim)")
    print("metrics+% = a run's metrics (computed after it, as python -m rip.sweep does) / FMUs alone, per step")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
