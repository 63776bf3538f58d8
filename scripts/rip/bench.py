"""The 10 s paper loop at 1 kHz (discrete LQR Q3, x0 = [0, 0.1, 0, 0]) every way, side by side:

    python -m rip.bench [--runs N]

- the FMUs alone: each stepped through the 10 000 steps with its inputs replayed from a coupled
  run (fmi2Set + fmi2DoStep, nothing read: rip_cosim System.fmus_alone), the floor any master
  pays; "+ reads" adds, in those runs alone, reading what the loop reads of each FMU where the loop reads it
  (the calls, and the outputs these FMUs compute when they are read);
- native: the Rust master (cosim/) through the extension rip_cosim, recording the states and u
  and reading the effort and cost at the end (what rip.metrics needs, rip.metrics.NEEDS, as a
  sweep's runs read it), and through rip.native.Loop.run,
  which records every output and builds the Result as rip.simulate does;
- fmpy: the Python master on fmpy (rip.simulate), the same FMUs and calls, the same Result;
- scipy: what a Python user writes without FMUs: the same sampled loop, u(t_k) = -K x(t_k)
  held over each 1 ms step, the nonlinear plant integrated by solve_ivp (RK45) step by step.

CPU time of this process (time.process_time; the FMUs alone: of the thread running them),
median of repeated runs, taken in turns so that a change of load falls on all alike. Prints
the figures and how they compare with the targets (1,000x real time, the master <= 20 % over
the FMUs' doStep, >= 30x fmpy, >= 100x scipy); nothing is asserted.
"""

import argparse
import os
import time

import numpy as np
from scipy.integrate import solve_ivp

from . import paper
from .master import simulate
from .metrics import AT_END, NEEDS
from .native import Loop

STOP, STEP, Q3 = 10.0, 1e-3, (100, 20, 10, 1)


def cpu_time(f, runs):
    samples = []
    for _ in range(runs):
        start = time.process_time()
        f()
        samples.append(time.process_time() - start)
    return float(np.median(samples))


def plant_rhs(p, sin=np.sin, cos=np.cos):
    """dx/dt of the rotary inverted pendulum (Euler-Lagrange, armature inductance neglected); x
    a sequence of four numbers, or of four numpy rows with numpy's sin and cos (the default)."""
    m2, l1, c2, g = p["m2"], p["l1"], p["c2"], p["g"]

    def f(_t, x, u):
        _, theta2, omega1, omega2 = x
        s, c = sin(theta2), cos(theta2)
        m11 = p["J1"] + m2 * l1**2 + m2 * c2**2 * s**2
        m12 = m2 * l1 * c2 * c
        m22 = p["J2"] + m2 * c2**2
        tau1 = p["Kt"] * (u - p["Kb"] * omega1) / p["Rm"]
        r1 = tau1 - p["b1"] * omega1 - 2 * m2 * c2**2 * s * c * omega1 * omega2 + m2 * l1 * c2 * s * omega2**2
        r2 = m2 * c2**2 * s * c * omega1**2 + m2 * g * c2 * s - p["b2"] * omega2
        d = m11 * m22 - m12**2
        return [omega1, omega2, (m22 * r1 - m12 * r2) / d, (-m12 * r1 + m11 * r2) / d]

    return f


def scipy_loop(k, x0, p, rtol=1e-8, atol=1e-10):
    f = plant_rhs(p)
    x = np.array(x0, dtype=float)
    n = int(round(STOP / STEP))
    xs = np.empty((n + 1, 4))
    xs[0] = x
    for i in range(n):
        u = -k @ x
        sol = solve_ivp(f, (i * STEP, (i + 1) * STEP), x, args=(u,), method="RK45", rtol=rtol, atol=atol)
        x = sol.y[:, -1]
        xs[i + 1] = x
    return xs


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m rip.bench", description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=21, help="native runs per figure (default: %(default)s)")
    parser.add_argument("--fmpy-runs", type=int, default=3, help="fmpy runs (default: %(default)s)")
    args = parser.parse_args(argv)
    for option, value in (("--runs", args.runs), ("--fmpy-runs", args.fmpy_runs)):
        if value < 1:
            parser.error(f"{option} {value}: a median needs at least 1 run")
    loop = Loop()
    scenario = dict(design="dlqr", q=Q3, r=1.0, x0=(0, 0.1, 0, 0), stop_time=STOP, step=STEP)
    reference = loop.run(**scenario)
    params = paper.ssp_parameters()["plant"]
    table2 = {n: params[n] for n in ("m1", "l1", "c1", "J1", "m2", "l2", "c2", "J2", "Rm", "Kb", "Kt", "g")}
    table2.update(b1=0.0, b2=0.0)
    # the same scenario as the extension's own argument list
    parameters = [("plant", "theta2_0", 0.1), ("controller", "design", "dlqr")] + [
        ("controller", f"q{i}", float(q)) for i, q in enumerate(Q3, start=1)] + [("controller", "r", 1.0)]
    system, record, at_end = loop.system, [n for n in NEEDS if n not in AT_END], list(AT_END)

    samples = {k: [] for k in ("plant", "controller", "reads", "init", "raw", "loop")}
    for _ in range(args.runs):
        alone = {c: s for c, s, _ in system.fmus_alone(STOP, STEP, parameters=parameters, record=record)}
        samples["plant"].append(alone["plant"])
        samples["controller"].append(alone["controller"])
        reading = {c: s for c, s, _ in system.fmus_alone(STOP, STEP, parameters=parameters, record=record,
                                                        read=True)}
        samples["reads"].append(sum(reading.values()) - sum(alone.values()))
        samples["init"].append(cpu_time(lambda: system.run(STEP, STEP, parameters=parameters, record=record,
                                                           at_end=at_end), 1))
        samples["raw"].append(cpu_time(lambda: system.run(STOP, STEP, parameters=parameters, record=record,
                                                          at_end=at_end), 1))
        samples["loop"].append(cpu_time(lambda: loop.run(**scenario), 1))
    m = {k: float(np.median(v)) for k, v in samples.items()}
    fmpy = cpu_time(lambda: simulate(**scenario), args.fmpy_runs)
    xs = None

    def run_scipy():
        nonlocal xs
        xs = scipy_loop(reference.gains, (0, 0.1, 0, 0), table2)

    scipy = cpu_time(run_scipy, 1)
    gap = np.abs(xs - reference.state).max()

    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"10 s closed loop at 1 kHz, discrete LQR Q3: CPU time per run, median (native {args.runs} runs, "
          f"fmpy {args.fmpy_runs}, scipy 1); load average {load:.1f} on {os.cpu_count()} cores")
    stepping = m["plant"] + m["controller"]
    native = m["raw"]
    rows = [
        ("FMUs alone: plant fmi2DoStep (inputs replayed)", m["plant"], ""),
        ("FMUs alone: controller fmi2DoStep (inputs replayed)", m["controller"], ""),
        ("FMUs alone: + reading what the loop reads of them", m["reads"], ""),
        ("native: instantiation and initialization", m["init"], ""),
        ("native master (rip_cosim, records states, u)", native,
         f"loop {1e3 * (native - m['init']):.2f} ms = doStep + {100 * ((native - m['init']) / stepping - 1):.0f} %"),
        ("native master (rip.native.Loop.run -> Result)", m["loop"], "every output, the Result built"),
        ("fmpy master (rip.simulate -> Result)", fmpy, ""),
        ("scipy solve_ivp loop (RK45, rtol 1e-8)", scipy, ""),
    ]
    print(f"{'':52s} {'ms per run':>10s} {'x real time':>11s}")
    for name, t, note in rows:
        print(f"{name:52s} {t * 1e3:10.2f} {STOP / t:11.0f}  {note}")
    own = (native - m["init"]) / (stepping + m["reads"]) - 1

    def verdict(ok):
        return "met" if ok else "MISSED"

    print("targets:")
    print(f"  native >= 1000x real time (<= 10 ms):    {STOP / native:7.0f}x  {verdict(native <= 0.01)}")
    over = (native - m["init"]) / stepping - 1
    print(f"  master adds <= 20 % to the FMUs' doStep: {100 * over:6.0f} %  {verdict(over <= 0.2)}"
          f"  (of which the fmi2GetReal calls that read the FMUs where the loop reads them: {100 * m['reads'] / stepping:.0f} %, "
          f"the master's own work: {100 * own:.0f} % of doStep + reads)")
    print(f"  >= 30x the fmpy master (Result to Result): {fmpy / m['loop']:6.0f}x  {verdict(fmpy / m['loop'] >= 30)}"
          f"  ({fmpy / native:.0f}x recording states and u)")
    print(f"  >= 100x the scipy loop:                  {scipy / native:7.0f}x  {verdict(scipy / native >= 100)}"
          f"  ({scipy / m['loop']:.0f}x with the Result of every output)")
    print(f"scipy loop against the FMUs: max |x difference| {gap:.2e} (rad, rad/s)")
    print("note: the inputs the FMUs alone replay are gathered into a row per step before the clock starts: "
          "their loop is the fmi2Set and fmi2DoStep calls, nothing of the replay's own bookkeeping")
    if own < 0:
        print(f"warning: the master's own work came out at {100 * own:.0f} %, less than nothing: this machine's "
              "timing noise is larger than it in this run")


if __name__ == "__main__":
    main()
