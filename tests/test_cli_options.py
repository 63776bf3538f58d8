"""One rule for the command line, proved for every scenario and every option: an option either
changes what the scenario writes (its report, tables and trajectories) or is refused before
anything runs, with a message naming it.

The options come from the parser itself, so a new option without an entry in VALUES fails
here. Each scenario runs once as a baseline (shortened where it takes --stop-time) and once
per option it accepts."""

import argparse
import contextlib
import io
import re

import pytest

from rip import __main__ as cli

# A value differing from the default, per option (argv fragments after the option).
VALUES = {
    "--design": ["lqr"],
    "--poles": ["-3", "-4", "-5", "-6"],
    "--q": ["50", "20", "10", "1"],
    "--r": ["2"],
    "--horizon": ["10"],
    "--gains": ["-5", "-60", "-4", "-8"],
    "--sample-period": ["0.002"],
    "--x0": ["0", "0.05", "0", "0"],
    "--stop-time": ["0.7"],  # tracking: OTHER_VALUES
    "--step": ["0.002"],
    "--ref": ["0.2@0.3"],
    "--ordering": ["jacobi"],
    "--engine": ["fmpy"],
    "--rig": ["qube-servo-2"],
    "--set": ["plant.b1=0.001"],
    "--scheduler": ["SCHEDULER"],  # the address of a cluster the test starts
    "--workers": ["2"],
    "--analyses": ["attraction"],
    "--scale": ["0.02"],
    "--seed": ["7"],
}
NOT_ENUMERATED = {"--help", "--out", "--scenario"}  # --out is where; --scenario is the axis below
# Where the baseline already has VALUES' value: another one.
OTHER_VALUES = {("paper", "--engine"): ["native"], ("one design", "--engine"): ["native"],
                ("tracking", "--stop-time"): ["6"]}

# Each scenario's baseline: the cheapest run of it that still shows what an option changes.
BASELINES = {
    "paper": ["--stop-time", "0.5"],
    "one design": ["--design", "dlqr", "--stop-time", "0.5"],
    "swing-up": ["--scenario", "swing-up", "--stop-time", "1"],
    "tracking": ["--scenario", "tracking", "--stop-time", "5.5"],
    "hardware": ["--scenario", "hardware"],
    "design-space": ["--scenario", "design-space", "--scale", "0.01", "--analyses", "energy", "--workers", "1",
                     "--engine", "native"],
}


def parser_options():
    """Every option string of the CLI's parser (its last, long form)."""
    seen = {}
    original = argparse.ArgumentParser.parse_args

    def keep(self, *args, **kwargs):
        seen["parser"] = self
        return original(self, *args, **kwargs)

    argparse.ArgumentParser.parse_args = keep
    try:
        cli.parse_args([])
    finally:
        argparse.ArgumentParser.parse_args = original
    return {a.option_strings[-1] for a in seen["parser"]._actions if a.option_strings}


def test_every_option_has_a_value_here():
    assert parser_options() - NOT_ENUMERATED == set(VALUES)


# Options of the baseline that an option replaces: an existing scheduler brings its own workers.
REPLACES = {"--scheduler": ("--workers",)}


def with_option(scenario, option):
    """The baseline's argv with the option's value in place of the baseline's own, if any."""
    base = list(BASELINES[scenario])
    for replaced in (option, *REPLACES.get(option, ())):
        if replaced in base:
            k = base.index(replaced)
            del base[k:k + 1 + len(VALUES[replaced])]
    return base + [option, *OTHER_VALUES.get((scenario, option), VALUES[option])]


def refusal(argv):
    """The parser's message if it refuses argv, else None."""
    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err):
            cli.parse_args(argv)
    except SystemExit as e:
        assert e.code == 2
        return err.getvalue()
    return None


CASES = [(s, o) for s in BASELINES for o in sorted(VALUES)]
ACCEPTED = [(s, o) for s, o in CASES if refusal(with_option(s, o)) is None]


@pytest.mark.parametrize(("scenario", "option"), [c for c in CASES if c not in ACCEPTED],
                         ids=[f"{s}-{o}" for s, o in CASES if (s, o) not in ACCEPTED])
def test_a_refused_option_is_named_in_the_message(scenario, option):
    message = refusal(with_option(scenario, option))
    assert option in message or option.lstrip("-") in message, message


def test_what_each_scenario_accepts():
    """The accepted options, written out: a change here is a change of the CLI's rule."""
    accepted = {s: sorted(o for t, o in ACCEPTED if t == s) for s in BASELINES}
    common = ["--ordering", "--sample-period", "--set", "--step", "--stop-time", "--x0"]
    assert accepted == {
        "paper": sorted(common + ["--design", "--engine", "--ref", "--rig"]),
        "one design": sorted(common + ["--design", "--engine", "--q", "--r", "--ref", "--rig"]),
        "swing-up": common,
        "tracking": common,
        "hardware": [],
        # --seed only with the robustness analysis, which the baseline does not run
        "design-space": sorted(common + ["--analyses", "--engine", "--scale", "--scheduler", "--workers"]),
    }


VOLATILE = re.compile(r"\d+\.\d+|\d+ s in all")  # wall times: seconds to one decimal, or whole


def written(out, argv):
    """What a run writes, without what always differs between two runs: the command line and
    the wall times."""
    files = {}
    for path in sorted(out.rglob("*")):
        if path.suffix not in (".md", ".csv") or not path.is_file():
            continue
        lines = []
        timing = False
        for line in path.read_text().splitlines():
            if "python -m rip" in line or str(out) in line:
                continue
            timing = timing or line.startswith("## Wall time")
            lines.append(VOLATILE.sub("#", line) if timing or "wall" in line.lower() else line)
        files[str(path.relative_to(out))] = "\n".join(lines)
    return files


@pytest.fixture(scope="module")
def scheduler():
    from distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        yield cluster.scheduler_address


def run(tmp_path_factory, argv, scheduler_address):
    argv = [scheduler_address if a == "SCHEDULER" else a for a in argv]
    out = tmp_path_factory.mktemp("cli")
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        code = cli.main([*argv, "--out", str(out)])
    assert code == 0, argv
    return written(out, argv)


@pytest.fixture(scope="module")
def baselines(tmp_path_factory, scheduler):
    cache = {}

    def get(scenario):
        if scenario not in cache:
            cache[scenario] = run(tmp_path_factory, BASELINES[scenario], scheduler)
        return cache[scenario]

    return get


@pytest.mark.parametrize(("scenario", "option"), ACCEPTED, ids=[f"{s}-{o}" for s, o in ACCEPTED])
def test_an_accepted_option_changes_what_the_scenario_writes(scenario, option, baselines, tmp_path_factory,
                                                           scheduler):
    base = baselines(scenario)
    changed = run(tmp_path_factory, with_option(scenario, option), scheduler)
    assert changed != base, f"{option} changed nothing that --scenario {scenario} writes"
