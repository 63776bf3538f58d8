"""./scripts/run: the paper's experiment (default) or one closed-loop scenario."""

import argparse
import math
import os
import re
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from . import experiment, paper, report
from .master import DESIGNS, ENGINES, ORDERINGS, ROOT, SimulationError

DESCRIPTION = """\
Closed loop of the rotary inverted pendulum FMUs (plant + state-feedback controller).

Without --design: the paper's experiment (Kamarudin et al. 2024, Tables 3 and 4): FSF with
poles -2+-1j, -5+-3j and discrete LQR with Q1 = I, Q2 = diag(15,1,1,1), Q3 = diag(100,20,10,1),
R = 1, Ts = 1 ms, from x0 = [0, 0.1, 0, 0] for 10 s. It prints the tables beside the paper's
values and checks the paper's three claims. --x0, --stop-time, --step, --ordering and --set
apply to it too.

With --design: one scenario with the chosen design.

With --rig NAME (or a .ssv parameter set): the plant and the controller's design model of that rig
(qube-servo-2, qube-servo-3, srv02-rotpen, paper), its voltage limit and encoders; without --design a
rig other than the paper's runs its own discrete LQR (Q3) design.

With --scenario NAME: one of the named studies below (SCENARIOS in rip/__main__.py).

Subcommands: python -m rip identify | validate | synthesize --help (fitting plant parameters to measured
runs, docs/identification.md)."""

EXAMPLES = """\
examples:
  ./scripts/run
  ./scripts/run --design pole_placement --poles -3+1j -3-1j -6+2j -6-2j
  ./scripts/run --design lqr --q 100 20 10 1 --r 0.5 --x0 0 0.2 0 0 --stop-time 5
  ./scripts/run --design dlqr --set controller.u_max=5 --set plant.b1=1e-4 --out out/limited
  ./scripts/run --design manual --gains -10 -140 -7 -19 --ordering jacobi
  ./scripts/run --design dlqr --x0 0 0 0 0 --ref 0.5@2 --stop-time 8
  ./scripts/run --rig qube-servo-2
  ./scripts/run --rig out/identify/identified.ssv --design lqr
"""


def _value(text):
    """A --set value: an integer, a number, true or false, or a text (the FMU variable's type
    decides its meaning); a number beyond a double's range is refused rather than set as inf or 0."""
    try:
        return int(text)
    except ValueError:
        pass
    try:
        x = float(text)
    except ValueError:
        return {"true": True, "false": False}.get(text.lower(), text)
    if math.isinf(x) and not text.strip().lstrip("+-").lower().startswith("inf"):
        raise ValueError(f"{text} is beyond the range of a double "
                         f"(at most {sys.float_info.max:.17g} in magnitude; inf is written inf)")
    if x == 0 and any(c in "123456789" for c in re.split("[eE]", text)[0]):
        raise ValueError(f"{text} is below the smallest double ({math.ulp(0.0):g}) and would be 0")
    return x


def _positive(text):
    """argparse type: a finite number > 0."""
    text = text.strip()  # the space parse_args puts before "-<digit>"
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (value > 0 and value < float("inf")):
        raise argparse.ArgumentTypeError(f"{text!r}: must be a finite number > 0")
    return value


def _set_point(text):
    """argparse type of --ref: VALUE@TIME, e.g. 0.5@2."""
    text = text.strip()
    value, at, time = text.partition("@")
    try:
        if not at:
            raise ValueError
        parsed = float(value), float(time)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected VALUE@TIME in rad and s, e.g. 0.5@2") from None
    if not all(abs(v) < float("inf") for v in parsed) or parsed[1] < 0:
        raise argparse.ArgumentTypeError(f"{text!r}: VALUE must be finite and TIME finite and >= 0")
    return parsed


# Options that only some designs use: (option, attribute, designs that use it, what it does otherwise)
DESIGN_OPTIONS = (
    ("--poles", "poles", ("pole_placement",), None),
    ("--gains", "gains", ("manual",), None),
    ("--q", "q", ("lqr", "dlqr", "mpc"), "does not change the gain; it only weights the controller's cost output"),
    ("--r", "r", ("lqr", "dlqr", "mpc"), "does not change the gain; it only weights the controller's cost output"),
    ("--horizon", "horizon", ("mpc",), None),
)
# The scenarios that run on either engine (--engine); the others run on fmpy.
ENGINE_SCENARIOS = ("paper", "design-space")
# The voltage limit of a --design mpc run on a rig without one (the design-space scenario's).
MPC_DEFAULT_U_MAX = 6.0


def parse_args(argv, prog="python -m rip"):
    p = argparse.ArgumentParser(prog=prog, description=DESCRIPTION, epilog=EXAMPLES,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenario", choices=SCENARIOS, default="paper",
                   help="what to run: " + "; ".join(f"{name}: {s.help}" for name, s in SCENARIOS.items()))
    p.add_argument("--design", choices=DESIGNS, help="run one scenario with this design")
    p.add_argument("--poles", nargs=4, type=complex, metavar="P",
                   help="pole_placement: 4 closed-loop poles, e.g. -2+1j -2-1j -5+3j -5-3j")
    p.add_argument("--q", nargs=4, type=float, metavar="Q", help="lqr/dlqr/mpc: diagonal of Q (default 100 20 10 1)")
    p.add_argument("--r", type=float, help="lqr/dlqr/mpc: R (default 1)")
    p.add_argument("--horizon", type=int, metavar="N",
                   help="mpc: prediction steps of the horizon (default 20); the voltage limit is controller.u_max "
                        f"({MPC_DEFAULT_U_MAX:g} V unless the rig or --set gives one)")
    p.add_argument("--gains", nargs=4, type=float, metavar="K", help="manual: K1..K4 of u = -K (x - x_ref)")
    p.add_argument("--sample-period", type=_positive, help="controller sample period Ts in s (default 0.001)")
    p.add_argument("--x0", nargs=4, type=float, metavar=("THETA1", "THETA2", "OMEGA1", "OMEGA2"),
                   help="initial state (default 0 0.1 0 0; swing-up and tracking start from their own)")
    p.add_argument("--stop-time", type=_positive,
                   help="end of the run in s (default 10; swing-up and tracking run for their own)")
    p.add_argument("--step", type=_positive, help="communication step in s (default 0.001)")
    p.add_argument("--ref", type=_set_point, metavar="VALUE@TIME",
                   help="arm set-point step: theta1_ref becomes VALUE rad at TIME s (e.g. 0.5@2); the arm's "
                        "metrics are then measured against the set-point")
    p.add_argument("--ordering", choices=ORDERINGS,
                   help="gauss-seidel (no extra delay, default), jacobi (fmpy's SSP master: one step late, "
                        "connectors from 0) or jacobi-ivp (Ecos and libcosim: one step late, connectors "
                        "from the initialized outputs)")
    p.add_argument("--engine", choices=ENGINES,
                   help="co-simulation engine of the paper's experiment, --design runs (default fmpy) and "
                        "--scenario design-space (default native where built): fmpy or native (the Rust master, "
                        "the same numbers bit for bit)")
    p.add_argument("--rig", metavar="NAME|FILE.ssv",
                   help="a rig preset (paper, qube-servo-2, qube-servo-3, srv02-rotpen) or a .ssv parameter set: "
                        "the plant and the controller's design model alike, with the rig's voltage limit; --set "
                        "overrides it")
    p.add_argument("--set", action="append", default=[], metavar="FMU.NAME=VALUE",
                   help="any parameter of either FMU, e.g. plant.m2=0.03 or controller.u_max=5 (repeatable)")
    p.add_argument("--out", type=Path, default=ROOT / "out", help="output folder (default: out/)")
    own_options = {}  # option string -> the scenario whose group it belongs to
    for name, scenario in SCENARIOS.items():
        if scenario.add_options is not None:
            group = p.add_argument_group(f"--scenario {name}")
            scenario.add_options(group)
            own_options.update({o: name for action in group._group_actions for o in action.option_strings})
    # argparse takes "-2+1j" for an option; a leading space makes any "-<digit>" a value
    args = p.parse_args([" " + a if re.match(r"-[0-9.]", a) else a for a in argv])
    for given in (a.split("=", 1)[0] for a in argv):
        if given in own_options and own_options[given] != args.scenario:
            p.error(f"{given} is an option of --scenario {own_options[given]}; --scenario {args.scenario} "
                    "does not take it")
    if args.scenario == "design-space":
        given = {a.split("=", 1)[0] for a in argv}
        if "--seed" in given and "robustness" not in args.analyses:
            p.error(f"--seed draws the samples of the robustness analysis; --analyses {' '.join(args.analyses)} "
                    "does not run it")
        if "--workers" in given and args.scheduler:
            p.error("--workers sizes the LocalCluster made here; with --scheduler the scheduler's own workers run")
    # What was given, whatever it equals (a scenario with defaults of its own honours an explicit value).
    args.given = {name for name in ("x0", "stop_time", "step", "ordering") if getattr(args, name) is not None}
    args.x0 = list(paper.X0) if args.x0 is None else args.x0
    args.stop_time = paper.STOP_TIME if args.stop_time is None else args.stop_time
    args.step = 1e-3 if args.step is None else args.step
    args.ordering = "gauss-seidel" if args.ordering is None else args.ordering
    if args.scenario == "hardware":
        ignored = sorted(f"--{n.replace('_', '-')}" for n in args.given) + [
            option for option, value in (("--set", args.set), ("--sample-period", args.sample_period),
                                         ("--ref", args.ref)) if value]
        if ignored:
            p.error(f"{', '.join(ignored)}: --scenario hardware runs its own fixed loop (docs/hardware.md) and takes "
                    "only --out")
    if args.scenario != "paper" and args.design is not None:
        p.error(f"--design runs one scenario of its own: it does not combine with --scenario {args.scenario}")
    if args.design is None and any(v is not None for v in (args.poles, args.q, args.r, args.gains, args.horizon)):
        p.error("--poles, --q, --r, --gains and --horizon choose one scenario: give --design too")
    if args.engine is not None and args.scenario not in ENGINE_SCENARIOS:
        p.error(f"--engine is for {', '.join(ENGINE_SCENARIOS)} (with --design runs); --scenario {args.scenario} "
                "runs on fmpy")
    if args.ref is not None and args.scenario != "paper":
        p.error(f"--ref is for the paper's experiment and --design runs; --scenario {args.scenario} "
                + ("follows its own square wave (the ArmReference FMU)" if args.scenario == "tracking"
                   else "keeps the arm's set-point at 0"))
    if args.ref is not None and args.ref[1] >= args.stop_time:
        p.error(f"--ref {args.ref[0]:g}@{args.ref[1]:g}: the set-point step at {args.ref[1]:g} s is not inside the "
                f"run (--stop-time {args.stop_time:g})")
    if args.scenario == "tracking" and "stop_time" in args.given:
        from .manoeuvres import TRACKING_SHORTEST

        if args.stop_time < TRACKING_SHORTEST:
            p.error(f"--stop-time {args.stop_time:g}: the tracking scenario measures the square wave's transitions, "
                    f"the first of which needs the run to last {TRACKING_SHORTEST:g} s (its jump at 1 s and half a "
                    "period after it)")
    if args.horizon is not None and not 1 <= args.horizon <= 1000:
        p.error(f"--horizon {args.horizon}: the MPC predicts 1 to 1000 steps")
    args.warnings = []
    for option, attr, used_by, otherwise in DESIGN_OPTIONS:
        if args.design is None or getattr(args, attr) is None or args.design in used_by:
            continue
        if otherwise is None:
            p.error(f"{option} is for --design {' or '.join(used_by)}; --design {args.design} ignores it")
        args.warnings.append(f"{option} with --design {args.design} {otherwise}")
    if args.rig is not None:
        from . import rigs

        if args.scenario != "paper":
            p.error(f"--rig applies to the paper's experiment and to --design runs; --scenario {args.scenario} "
                    "runs its own rig settings")
        try:
            rigs.parameters(args.rig)
        except ValueError as e:
            p.error(str(e))
        if args.design is None and args.rig != "paper":
            args.design = "dlqr"
            args.warnings.append(f"--rig {args.rig}: the paper's tables are for the paper's rig; this runs the "
                                 "rig's own discrete LQR design (Q3, R = 1, Ts = 1 ms; --design to choose another)")
    if args.design == "manual" and args.gains is None:
        p.error("--design manual needs --gains K1 K2 K3 K4 (u = -K (x - x_ref))")
    args.plant_parameters, args.controller_parameters = {}, {}
    for item in args.set:
        name, sep, value = item.partition("=")
        fmu, dot, var = name.partition(".")
        if not sep or not dot or fmu not in ("plant", "controller"):
            p.error(f"--set {item!r}: expected plant.NAME=VALUE or controller.NAME=VALUE")
        try:
            getattr(args, f"{fmu}_parameters")[var] = _value(value)
        except ValueError as e:
            p.error(f"--set {item!r}: {e}")
    if args.sample_period is not None:
        args.controller_parameters["sample_period"] = args.sample_period
    if args.horizon is not None:
        args.controller_parameters["horizon"] = args.horizon
    if args.design == "mpc" and "u_max" not in args.controller_parameters:
        from . import rigs

        limit = rigs.RIGS[args.rig].u_limit if args.rig in rigs.RIGS else math.inf
        if args.rig is not None and args.rig not in rigs.RIGS:
            limit = rigs.parameters(args.rig)[1].get("u_max", math.inf)
        if not limit < math.inf:
            args.controller_parameters["u_max"] = MPC_DEFAULT_U_MAX
            args.warnings.append(f"--design mpc: the rig has no voltage limit, so the MPC runs with "
                                 f"controller.u_max = {MPC_DEFAULT_U_MAX:g} V (--set controller.u_max=... to choose)")
    return args


def paper_or_single(args):
    """The paper's experiment, or one scenario when --design is given; returns the printed text."""
    common = {"x0": tuple(args.x0), "stop_time": args.stop_time, "step": args.step, "ordering": args.ordering,
              "set_point": args.ref}
    if args.engine is not None:
        common["engine"] = args.engine
    if args.rig is not None:
        common["rig"] = args.rig
    for warning in args.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    if args.design is None:
        print("The paper's experiment: FSF and discrete LQR Q1..Q3")
        runs = experiment.paper_runs(plant_parameters=args.plant_parameters,
                                     controller_parameters=args.controller_parameters, **common)
        experiment.run_all(runs)
        claims = experiment.evaluate_claims({r.label: r.metrics for r in runs})
        print("writing the report and figures ...")
        text = report.paper_report(runs, claims, args.out, command=args.command)
    else:
        kw = dict(common, design=args.design, poles=args.poles, q=args.q, r=args.r, gains=args.gains,
                  plant_parameters=args.plant_parameters, controller_parameters=args.controller_parameters)
        runs = [experiment.Run(args.design, args.design, kw)]
        experiment.run_all(runs)
        print("writing the report and figures ...")
        text = report.single_report(runs[0], args.out, command=args.command, warnings=args.warnings)
    failed = [r for r in runs if r.error]
    if failed:
        raise RunFailed(text, [f"{r.label}: {r.error}" for r in failed])
    return text


class RunFailed(Exception):
    """A run ended early (a refused step); its report and files are written all the same."""

    def __init__(self, text, errors):
        super().__init__("\n".join(errors))
        self.text = text


def design_space(args):
    from . import design_space as study  # imports Dask only when asked for

    return study.main(args)


def design_space_options(group):
    from . import design_space as study

    study.add_options(group)


def _hardware():
    from . import hardware

    return hardware


def _manoeuvres():
    from . import manoeuvres

    return manoeuvres


@dataclass(frozen=True)
class Scenario:
    help: str
    run: Callable  # run(args) -> text printed at the end; writes its results to args.out / folder
    add_options: Callable | None = None  # add_options(argument_group): options of its own
    folder: str = ""  # the sub-folder of --out its results go to


# --scenario NAME: add an entry to run another study (its options in an argument group).
SCENARIOS = {
    "paper": Scenario("the paper's experiment (default), or one scenario with --design", paper_or_single),
    "design-space": Scenario("sweeps on Dask (written to OUT/design-space/): energy against speed, region of "
                             "attraction, robustness", design_space, design_space_options, folder="design-space"),
    "swing-up": Scenario("energy swing-up from hanging rest under 10 V, catch and balance (written to "
                         "OUT/swing-up/, with an animation)", lambda args: _manoeuvres().swing_up(args),
                         folder="swing-up"),
    "hardware": Scenario("LQR Q3 under 2048-count encoders, noise, Coulomb friction, a 5 V limit and a tap, "
                         "with full-state feedback, derivative filter, observer and Kalman filter, with and "
                         "without integral action (written to OUT/hardware/)",
                         lambda args: _hardware().main(args), folder="hardware"),
    "tracking": Scenario("a +-30 deg square wave on the arm with the pendulum balanced, LQR Q3 and FSF "
                         "(written to OUT/tracking/)", lambda args: _manoeuvres().tracking(args),
                         folder="tracking"),
}


SUBCOMMANDS = ("identify", "validate", "synthesize")


def main(argv=None, prog=None):
    """The command line; `prog` is how it was called (scripts/run says so through RIP_PROG)."""
    prog = prog or os.environ.get("RIP_PROG", "python -m rip")
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv and argv[0] in SUBCOMMANDS:
        from . import identify

        return identify.main(argv)
    args = parse_args(argv, prog)
    args.command = " ".join([prog, *argv])
    try:  # before the run: a folder that cannot be made is said at once, not after the run
        args.out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        print(f"error: --out {args.out}: the results cannot be written there ({e.strerror})", file=sys.stderr)
        return 1
    status = 0
    try:
        text = SCENARIOS[args.scenario].run(args)
    except RunFailed as e:
        text, status = e.text, 1
        print(f"error: {e}", file=sys.stderr)
    except (SimulationError, KeyError, ValueError, ConnectionError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    print()
    print(text)
    print()
    out = (args.out / SCENARIOS[args.scenario].folder).resolve()
    shown = out.relative_to(Path.cwd()) if out.is_relative_to(Path.cwd()) else out
    print(f"Results in {shown}/: report.md, *.csv, *.png")
    return status


def main_entry():
    """The `rip` console script of the installed package."""
    sys.exit(main(prog=os.environ.get("RIP_PROG", "rip")))


if __name__ == "__main__":
    sys.exit(main())
