"""./scripts/run: the paper's experiment end to end, one scenario, and the options."""

import csv
import subprocess

import numpy as np
import pytest

from rip import __main__ as cli
from rip import experiment, master, metrics

ROOT = master.ROOT
PAPER_FILES = ["report.md", "metrics.csv", "fig2_fsf.png", "fig3_lqr_q1_q3.png", "fig4_fsf_vs_lqr.png",
               "control_voltage.png"] + [f"trajectory_{s}.csv" for s in ("fsf", "dlqr_q1", "dlqr_q2", "dlqr_q3")]


def _read_metrics(path):
    """The metrics and gains of each run as numbers (settings columns left out, empty cells too)."""
    numeric = set(metrics.KEYS) | {"K1", "K2", "K3", "K4"}
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return {r["run"]: {k: (v == "True") if k == "settled" else float(v) for k, v in r.items()
                       if k in numeric and v != ""} for r in rows}


def _check_png(path):
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", path
    assert path.stat().st_size > 10_000, path


@pytest.fixture(scope="module")
def default_run(tmp_path_factory):
    """The real command with no arguments but --out: build, 4 runs of 10 s, report."""
    out = tmp_path_factory.mktemp("out")
    proc = subprocess.run([str(ROOT / "scripts" / "run"), "--out", str(out)], cwd=ROOT, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return out, proc.stdout


def test_default_run_writes_every_file(default_run):
    out, _ = default_run
    for name in PAPER_FILES:
        assert (out / name).is_file(), name
    for name in PAPER_FILES:
        if name.endswith(".png"):
            _check_png(out / name)
    traj = np.genfromtxt(out / "trajectory_dlqr_q3.csv", delimiter=",", names=True, deletechars="")
    assert len(traj) == 10001 and traj["time"][-1] == 10.0
    assert {"plant.theta1", "plant.theta2", "plant.energy", "controller.u", "controller.cost"} <= set(traj.dtype.names)
    report = (out / "report.md").read_text()
    for fig in ("fig2_fsf.png", "fig3_lqr_q1_q3.png", "fig4_fsf_vs_lqr.png", "control_voltage.png"):
        assert f"]({fig})" in report
    for section in ("## Table 3", "## Table 4", "## Gains", "## The paper's claims", "## Metric definitions"):
        assert section in report


def test_default_run_prints_the_tables_claims_and_where_results_are(default_run):
    out, stdout = default_run
    assert "[1/4] FSF" in stdout and "[4/4] LQR Q3" in stdout  # progress
    assert "Table 3" in stdout and "Table 4" in stdout
    assert "Settling time (s)" in stdout and "Rise time (s)" in stdout and "Peak value (rad)" in stdout
    assert "(4.7510)" in stdout  # a paper value beside ours (Table 3, Q1 pendulum settling)
    assert stdout.count("HOLDS]") == 3
    assert stdout.rstrip().splitlines()[-1].startswith("Results in") and out.name in stdout.splitlines()[-1]


def test_printed_claims_are_the_evaluation_of_the_written_metrics(default_run):
    out, stdout = default_run
    m = _read_metrics(out / "metrics.csv")
    assert set(m) == {"FSF", "LQR Q1", "LQR Q2", "LQR Q3"}
    assert all(r["settled"] for r in m.values())
    claims = experiment.evaluate_claims(m)
    for i, c in enumerate(claims, start=1):
        verdict = "HOLDS" if c.holds else "DOES NOT HOLD"
        assert f"{i}. [{verdict}] {c.statement}" in stdout
    # the paper's gains (Eq. 22-24) within the rounding of its model
    np.testing.assert_allclose([m["LQR Q3"][f"K{i}"] for i in range(1, 5)], [-9.8672, -137.6378, -6.8427, -18.7247],
                               rtol=5e-5)


def test_help_lists_the_scenario_options():
    proc = subprocess.run([str(ROOT / "scripts" / "run"), "--help"], cwd=ROOT, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    for option in ("--design", "--poles", "--q", "--r", "--x0", "--stop-time", "--step", "--out", "--ordering",
                   "--set", "pole_placement", "dlqr"):
        assert option in proc.stdout, option


def test_one_scenario(tmp_path, capsys):
    assert cli.main(["--design", "pole_placement", "--poles", "-3+1j", "-3-1j", "-6+2j", "-6-2j", "--x0", "0", "0.05",
                     "0", "0", "--stop-time", "3", "--out", str(tmp_path)]) == 0
    stdout = capsys.readouterr().out
    assert "Settling time (s)" in stdout and "Results in" in stdout
    for name in ("report.md", "metrics.csv", "trajectory.png", "control_voltage.png", "trajectory_pole_placement.csv"):
        assert (tmp_path / name).is_file(), name
    (row,) = _read_metrics(tmp_path / "metrics.csv").values()
    assert row["settled"]
    traj = np.genfromtxt(tmp_path / "trajectory_pole_placement.csv", delimiter=",", names=True, deletechars="")
    assert len(traj) == 3001 and traj["plant.theta2"][0] == 0.05


def test_paper_experiment_options_apply(tmp_path, capsys):
    assert cli.main(["--stop-time", "2", "--step", "0.0005", "--set", "plant.b2=1e-5", "--out", str(tmp_path)]) == 0
    capsys.readouterr()
    traj = np.genfromtxt(tmp_path / "trajectory_fsf.csv", delimiter=",", names=True, deletechars="")
    assert len(traj) == 4001 and traj["time"][-1] == 2.0
    assert (tmp_path / "fig4_fsf_vs_lqr.png").is_file()


def test_bad_arguments_are_refused(tmp_path):
    with pytest.raises(SystemExit) as e:
        cli.main(["--q", "1", "1", "1", "1", "--out", str(tmp_path)])  # --q without --design
    assert e.value.code == 2
    with pytest.raises(SystemExit):
        cli.main(["--set", "m2=0.03"])
    assert cli.main(["--design", "lqr", "--r", "-1", "--stop-time", "0.1", "--out", str(tmp_path)]) == 1


def test_rip_finds_its_fmus_where_rip_dist_says(tmp_path):
    """Outside a checkout: RIP_DIST names the folder of the FMUs. A copy of dist/ elsewhere
    runs the loop from there; an empty folder is refused, naming the missing FMU and RIP_DIST."""
    import os
    import shutil
    import sys

    copy = tmp_path / "release"
    shutil.copytree(master.DIST, copy, ignore=shutil.ignore_patterns("compatibility"))
    probe = ("from rip import master, ssp\n"
             "print(master.PLANT_FMU.parent, ssp.SSP.parent)\n"
             "r = master.simulate(stop_time=0.2)\n"
             "print(r.time[-1])\n")
    env = {**os.environ, "RIP_DIST": str(copy), "PYTHONPATH": str(ROOT / "scripts")}
    done = subprocess.run([sys.executable, "-c", probe], env=env, cwd=tmp_path, capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    folders, last_time = done.stdout.split("\n")[:2]
    assert folders == f"{copy} {copy}" and abs(float(last_time) - 0.2) < 1e-9, done.stdout
    (tmp_path / "empty").mkdir()
    env["RIP_DIST"] = str(tmp_path / "empty")
    done = subprocess.run([sys.executable, "-c", probe], env=env, cwd=tmp_path, capture_output=True,
                          text=True, timeout=120)
    assert done.returncode != 0
    assert "RotaryInvertedPendulum.fmu is missing" in done.stderr and "RIP_DIST" in done.stderr, done.stderr
