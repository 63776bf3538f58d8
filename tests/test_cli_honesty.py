"""./scripts/run (python -m rip) tells the truth off the paper's path: it refuses what it cannot
do, says when a run fails or falls, and writes a report of what actually ran."""

import csv
import subprocess
import sys

import numpy as np
import pytest

import rip
from rip import __main__ as cli
from rip import plots, report


def _run(tmp_path, *argv):
    """python -m rip in-process; (return code, report.md text, metrics.csv rows)."""
    code = cli.main([*argv, "--out", str(tmp_path)])
    md = (tmp_path / "report.md").read_text() if (tmp_path / "report.md").exists() else ""
    rows = list(csv.DictReader(open(tmp_path / "metrics.csv"))) if (tmp_path / "metrics.csv").exists() else []
    return code, md, rows


def _refused(capsys, *argv):
    with pytest.raises(SystemExit) as e:
        cli.main(list(argv))
    assert e.value.code == 2
    return capsys.readouterr().err


@pytest.mark.parametrize("value", ["0", "-0.001", "nan", "inf", "abc"])
def test_step_must_be_a_positive_number(capsys, value):
    err = _refused(capsys, "--design", "dlqr", "--step", value)
    assert f"argument --step: '{value}': must be a finite number > 0" in err or f"'{value}' is not a number" in err


def test_options_the_design_ignores_are_refused(capsys):
    assert "--poles is for --design pole_placement" in _refused(capsys, "--design", "dlqr", "--poles", "-1", "-2",
                                                                  "-3", "-4")
    assert "--gains is for --design manual" in _refused(capsys, "--design", "lqr", "--gains", "1", "2", "3", "4")
    assert "--design manual needs --gains" in _refused(capsys, "--design", "manual")
    assert "VALUE@TIME" in _refused(capsys, "--design", "dlqr", "--ref", "0.5")


def test_weights_with_pole_placement_are_a_warning_in_the_output(tmp_path, capsys):
    code, md, _ = _run(tmp_path, "--design", "pole_placement", "--q", "1", "1", "1", "1", "--stop-time", "0.2")
    err = capsys.readouterr().err
    assert code == 0
    assert "warning: --q with --design pole_placement does not change the gain" in err
    assert "warning: --q with --design pole_placement" in md


def test_a_mistyped_value_names_the_variable_and_the_type(tmp_path, capsys):
    code, _, _ = _run(tmp_path, "--design", "dlqr", "--set", "plant.m2=abc", "--stop-time", "0.1")
    err = capsys.readouterr().err
    assert code == 1 and "plant.m2 = 'abc'" in err and "Real" in err and "number" in err


@pytest.mark.parametrize("value, why", [("1e400", "is beyond the range of a double"),
                                        ("-1e400", "is beyond the range of a double"),
                                        ("1e-400", "is below the smallest double")])
def test_a_number_beyond_a_double_is_refused_as_written(capsys, value, why):
    err = _refused(capsys, "--design", "dlqr", "--set", f"plant.m2={value}")
    assert f"--set 'plant.m2={value}': {value} {why}" in err, err


def test_a_plant_the_design_model_does_not_share_is_stated(tmp_path, capsys):
    code, md, _ = _run(tmp_path, "--design", "dlqr", "--set", "plant.m2=0.05", "--stop-time", "0.5")
    out = capsys.readouterr().out
    note = "the controller designs on m2 = 0.022, the plant has 0.05"
    assert code == 0 and note in out and note in md
    # the same change in both FMUs: a design on the plant that runs, nothing to say
    code, md, _ = _run(tmp_path, "--design", "dlqr", "--set", "plant.m2=0.05", "--set", "controller.m2=0.05",
                       "--stop-time", "0.5")
    assert code == 0 and "designs on" not in capsys.readouterr().out and "designs on" not in md


def test_report_and_metrics_record_every_setting_that_ran(tmp_path, capsys):
    code, md, rows = _run(
        tmp_path, "--design", "lqr", "--q", "3", "5", "7", "2", "--r", "0.5", "--sample-period", "0.002",
        "--x0", "0", "0.05", "0", "0", "--stop-time", "1", "--step", "0.002", "--ordering", "jacobi",
        "--set", "plant.b1=0.0001", "--set", "controller.u_max=7", "--ref", "0.2@0.5")
    capsys.readouterr()
    assert code == 0
    (row,) = rows
    expected = {"design": "lqr", "q": "3 5 7 2", "r": "0.5", "sample_period": "0.002", "u_max": "7",
                "x0": "0 0.05 0 0", "stop_time": "1", "step": "0.002", "ordering": "jacobi", "set_point": "0.2@0.5"}
    assert {k: row[k] for k in expected} == expected
    for item in ("plant.b1=0.0001", "controller.u_max=7", "controller.q1=3", "controller.r=0.5",
                 "controller.design=2", "controller.sample_period=0.002", "plant.theta2_0=0.05"):
        assert item in row["non_default_parameters"], item
    for text in ("- design: lqr", "- Q = diag: 3 5 7 2", "- R: 0.5", "- sample period Ts (s): 0.002",
                 "- initial state x0: 0 0.05 0 0", "- stop time (s): 1", "- communication step (s): 0.002",
                 "- ordering: jacobi", "- arm set-point step VALUE@TIME: 0.2@0.5", "plant.b1=0.0001",
                 "--set controller.u_max=7"):
        assert text in md, text
    # nothing the options changed is reported at its default
    for stale in ("1 ms", "R = 1", "= 0.1 rad", "Ts = 0.001", "r = 1 "):
        assert stale not in md, stale
    # the gain in use, read from the run
    k = [float(row[f"K{i}"]) for i in range(1, 5)]
    assert " ".join(f"{v:.6g}" for v in k) in md
    # a single scenario has no paper columns
    assert not any(key.startswith("paper_") for key in row) and "paper" not in md.split("## Gains")[1].split("##")[0]


def test_a_fall_is_reported_and_its_transient_metrics_left_empty(tmp_path, capsys):
    code, md, rows = _run(tmp_path, "--design", "manual", "--gains", "0", "0", "0", "0", "--stop-time", "1")
    out = capsys.readouterr().out
    assert code == 0
    assert "the pendulum fell at t = 0.467 s" in out and "the pendulum fell at t = 0.467 s" in md
    (row,) = rows
    assert abs(float(row["fell_at"]) - 0.467) < 1e-3
    for key in ("theta2_settling_time", "theta2_overshoot", "theta2_rise_time", "theta1_settling_time"):
        assert row[key] == "", key
    assert row["settled"] == "False"


def test_a_balanced_run_has_an_empty_fell_at(tmp_path, capsys):
    code, _, (row,) = _run(tmp_path, "--design", "dlqr", "--stop-time", "3")
    capsys.readouterr()
    assert code == 0 and row["fell_at"] == "" and row["diverged_at"] == "" and float(row["theta2_settling_time"]) > 0


def test_a_refused_step_ends_the_run_with_the_fmu_time_and_log_and_keeps_the_trajectory(tmp_path, capsys):
    code, md, (row,) = _run(tmp_path, "--design", "manual", "--gains", "0", "0", "0", "1e9", "--x0", "0", "0", "0",
                            "1e-12", "--stop-time", "1")
    captured = capsys.readouterr()
    assert code == 1
    err = captured.err
    assert "error: manual: the plant FMU refused the step from t = 0.002 s" in err and "fmi2Discard" in err
    assert "step limit was reached" in err  # the FMU's own log line
    assert "the run ended early" in md and "the plant FMU refused" in row["error"]
    traj = np.genfromtxt(tmp_path / "trajectory_manual.csv", delimiter=",", names=True, deletechars="")
    assert traj["time"][-1] == pytest.approx(0.002) and len(traj) == 3


def test_a_diverging_run_is_flagged(tmp_path, capsys):
    code, md, (row,) = _run(tmp_path, "--design", "manual", "--gains", "0", "40", "0", "0", "--set", "plant.linear=true",
                            "--stop-time", "2")
    out = capsys.readouterr().out
    assert code == 0 and "the run diverged at t = " in out and "the run diverged at t = " in md
    assert float(row["diverged_at"]) > 0 and row["theta2_settling_time"] == ""
    # huge values stay readable
    assert "e+" in md.split("## Metrics")[1].split("##")[0]


def test_huge_values_are_formatted_with_4_significant_digits():
    assert report._num(1.234567e11) == "1.235e+11"
    assert report._num(12.3456) == "12.3456"
    assert report._num(float("nan")) == ""


def test_set_point_run_reports_the_arm_against_its_set_point(tmp_path, capsys):
    code, md, (row,) = _run(tmp_path, "--design", "dlqr", "--x0", "0", "0", "0", "0", "--ref", "0.5@2",
                            "--stop-time", "6")
    capsys.readouterr()
    assert code == 0 and row["set_point"] == "0.5@2"
    assert 2.0 < float(row["theta1_settling_time"]) < 6.0
    assert "10 % to 90 % time of its set-point step" in md


def test_plots_take_a_simulate_result_and_choose_no_backend(tmp_path):
    done = subprocess.run(
        [sys.executable, "-c", "import sys, rip, rip.plots, rip.report; "
                               "assert 'matplotlib.pyplot' not in sys.modules, 'pyplot imported'"],
        capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    run = rip.simulate(stop_time=0.5)
    for draw in (plots.angles, plots.voltage):
        path = tmp_path / f"{draw.__name__}.png"
        assert draw(run, path, "a run") == path
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_results_convert_to_a_pandas_dataframe_and_rip_is_installed():
    pd = pytest.importorskip("pandas")
    run = rip.simulate(stop_time=0.05)
    df = run.to_dataframe()
    assert isinstance(df, pd.DataFrame) and df.index.name == "time"
    assert list(df.index) == list(run.time) and (df["plant.theta2"].to_numpy() == run.plant["theta2"]).all()
    from importlib.metadata import distribution

    assert distribution("rip").version == "0.1.0"  # scripts/pyproject.toml, installed by python-env.sh


@pytest.mark.parametrize("workers", ["0", "-2", "two"])
def test_a_cluster_without_workers_is_refused_before_anything_runs(capsys, workers):
    err = _refused(capsys, "--scenario", "design-space", "--workers", workers)
    assert "--workers" in err and workers in err


def test_a_set_point_step_outside_the_run_is_refused(capsys):
    err = _refused(capsys, "--design", "dlqr", "--ref", "0.5@20")
    assert "--ref 0.5@20" in err and "--stop-time 10" in err
    err = _refused(capsys, "--design", "dlqr", "--ref", "0.5@3", "--stop-time", "3")
    assert "not inside the run" in err


def test_the_fmus_warnings_reach_the_report(tmp_path, capsys):
    """Poles asked for in the right half plane: the controller warns at initialization, and the
    warning is in the console and in report.md, not only the fall it leads to."""
    code, md, _ = _run(tmp_path, "--design", "pole_placement", "--poles", "1+1j", "1-1j", "-5+3j", "-5-3j",
                       "--stop-time", "1")
    out = capsys.readouterr().out
    for text in (out, md):
        assert "p1 = 1+1j, p2 = 1-1j are not in the open left half plane" in text
    assert "## What went wrong or differs" in md


def test_the_usage_names_the_command_that_was_called(capsys, monkeypatch):
    """python -m rip --help shows 'python -m rip'; ./scripts/run (which sets RIP_PROG) shows itself."""
    monkeypatch.delenv("RIP_PROG", raising=False)
    with pytest.raises(SystemExit):
        cli.main(["--help"])
    assert capsys.readouterr().out.startswith("usage: python -m rip")
    done = subprocess.run([str(rip.master.ROOT / "scripts" / "run"), "--help"], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0 and done.stdout.startswith("usage: ./scripts/run"), done.stdout[:200]


def test_the_engine_option_is_honoured_or_refused(tmp_path, capsys):
    """--engine native runs a --design run on the native master (the same numbers as fmpy, and
    the report says which engine ran); the scenarios that only run on fmpy refuse it."""
    code, md, rows = _run(tmp_path / "native", "--design", "dlqr", "--engine", "native", "--stop-time", "1")
    assert code == 0 and "co-simulation engine: native" in md and "native engine" in md
    code, _, rows_fmpy = _run(tmp_path / "fmpy", "--design", "dlqr", "--stop-time", "1")
    same = [k for k in rows_fmpy[0] if k.startswith(("theta", "effort", "cost", "peak"))]
    assert same and all(rows[0][k] == rows_fmpy[0][k] for k in same)
    for scenario in ("swing-up", "tracking", "hardware"):
        err = _refused(capsys, "--scenario", scenario, "--engine", "native")
        assert "--engine is for paper, design-space" in err and scenario in err


def test_an_explicit_value_is_honoured_whatever_it_equals():
    """--x0 0 0.1 0 0 and --stop-time 10 are the options' defaults, yet given to --scenario
    swing-up (which starts hanging and runs 8 s by default) they are what runs."""
    args = cli.parse_args(["--scenario", "swing-up", "--x0", "0", "0.1", "0", "0", "--stop-time", "10"])
    assert args.given == {"x0", "stop_time"}
    from rip import manoeuvres

    assert manoeuvres._x0(args, (0, 3.14, 0, 0)) == (0, 0.1, 0, 0)
    assert manoeuvres._x0(cli.parse_args(["--scenario", "swing-up"]), (0, 3.14, 0, 0)) == (0, 3.14, 0, 0)


@pytest.mark.parametrize("option", [["--x0", "0", "0.2", "0", "0"], ["--stop-time", "3"], ["--step", "0.002"],
                                    ["--set", "controller.u_max=1"], ["--ordering", "jacobi"],
                                    ["--sample-period", "0.002"]])
def test_the_hardware_scenario_refuses_the_options_it_does_not_take(capsys, option):
    err = _refused(capsys, "--scenario", "hardware", *option)
    assert option[0] in err and "takes only --out" in err


@pytest.mark.parametrize("option", [["--scale", "0.1"], ["--workers", "1"], ["--analyses", "energy"],
                                    ["--seed", "3"]])
def test_another_scenarios_options_are_refused(capsys, option):
    """The design-space options change nothing elsewhere: given to another scenario, refused."""
    err = _refused(capsys, "--scenario", "swing-up", *option)
    assert f"{option[0]} is an option of --scenario design-space" in err
    err = _refused(capsys, "--design", "dlqr", *option)
    assert "--scenario paper does not take it" in err


def test_an_output_folder_that_cannot_be_made_is_said_before_the_run(tmp_path, capsys):
    blocker = tmp_path / "a file"
    blocker.write_text("")
    assert cli.main(["--design", "dlqr", "--stop-time", "0.01", "--out", str(blocker / "results")]) == 1
    err = capsys.readouterr().err
    assert f"error: --out {blocker / 'results'}: the results cannot be written there" in err, err
    assert "Traceback" not in err
