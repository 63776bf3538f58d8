"""./scripts/run --scenario hardware: the table's figures recomputed from its own CSV files,
and the trajectory CSV layout of runs without the realism (unchanged)."""

import csv
import types

import numpy as np
import pytest

from rip import hardware, simulate


@pytest.fixture(scope="module")
def scenario(tmp_path_factory):
    out = tmp_path_factory.mktemp("hardware_out")
    text = hardware.main(types.SimpleNamespace(out=out))
    return out / "hardware", text


def test_every_variant_ran_and_is_reported(scenario):
    out, text = scenario
    rows = list(csv.DictReader(open(out / "metrics.csv")))
    assert [(r["estimator"], r["integral_action"]) for r in rows] == [
        (e, i) for e in hardware.ESTIMATORS.values() for i in ("false", "true")
    ]
    for name in ("report.md", "hardware_loop.png", "hardware_voltage.png"):
        assert (out / name).stat().st_size > 0
    assert text.count("\n| ") == 1 + len(rows)  # the header and one line per run
    # the ideal reference keeps the pendulum up through the tap
    full = next(r for r in rows if r["estimator"] == "none" and r["integral_action"] == "false")
    assert full["fell"] == "False" and float(full["rms_theta2"]) < 0.01


def test_the_table_follows_from_the_trajectories(scenario):
    out, _ = scenario
    rows = {(r["estimator"], r["integral_action"]): r for r in csv.DictReader(open(out / "metrics.csv"))}
    for (estimator, integral), row in rows.items():
        name = f"{estimator}{'_lqi' if integral == 'true' else ''}"
        data = np.genfromtxt(out / f"trajectory_{name}.csv", delimiter=",", names=True, deletechars="")
        t, u = data["time"], data["plant.u_applied"]
        steady = (t >= hardware.STEADY[0]) & (t < hardware.STEADY[1])
        assert float(row["rms_theta2"]) == pytest.approx(np.sqrt(np.mean(data["plant.theta2"][steady] ** 2)), rel=1e-12)
        assert float(row["peak_voltage"]) == pytest.approx(np.max(np.abs(u)), rel=1e-12)
        assert float(row["peak_voltage"]) <= hardware.RIG["u_sat"]
        chatter = np.sum(np.abs(np.diff(u[steady]))) / (hardware.STEADY[1] - hardware.STEADY[0])
        assert float(row["chatter"]) == pytest.approx(chatter, rel=1e-12)
        theta1 = data["plant.theta1"][steady]
        assert float(row["arm_mean"]) == pytest.approx(np.mean(theta1), rel=1e-12, abs=1e-15)
        assert float(row["arm_peak_to_peak"]) == np.ptp(theta1)
        # the encoders read whole counts
        q = 2 * np.pi / hardware.RIG["encoder_counts"]
        counts = data["plant.theta2_meas"] / q
        assert np.max(np.abs(counts - np.round(counts))) < 1e-9


def synthetic_run(theta1, theta2):
    t = np.arange(0.0, hardware.STOP_TIME + 5e-4, 1e-3)
    outputs = {"plant": {"theta1": theta1(t), "theta2": theta2(t), "u_applied": np.zeros_like(t)}}
    return types.SimpleNamespace(time=t, outputs=outputs)


def bump(t, at, width=0.1, height=0.05):
    return np.where((t >= at) & (t < at + width), height, 0.0)


def test_the_arm_is_described_by_what_it_does():
    """An oscillation is a limit cycle with its period and peak-to-peak swing, not a mean
    offset; an arm within a few counts is at rest; a drift is no cycle."""
    cycle = hardware.metrics(synthetic_run(lambda t: 0.1 + 0.275 * np.sin(2 * np.pi * t / 0.8), np.zeros_like))
    assert cycle["arm_end_peak_to_peak"] == pytest.approx(0.55, rel=1e-4)
    assert cycle["arm_end_cycle_period"] == pytest.approx(0.8, rel=1e-2)  # from mean crossings
    assert cycle["arm_mean"] == pytest.approx(0.1, abs=2e-3)
    assert hardware.arm_at_the_end(cycle) == "limit cycle, 0.550 rad peak to peak, period 0.80 s"
    rest = hardware.metrics(synthetic_run(lambda t: 0.02 + 0.002 * np.sin(t), np.zeros_like))
    assert hardware.arm_at_the_end(rest) == "at rest"
    drift = hardware.metrics(synthetic_run(lambda t: 0.05 * t, np.zeros_like))
    assert hardware.arm_at_the_end(drift) == "moving, 0.150 rad peak to peak, no cycle"
    # a cycle the tap starts: at rest before it, cycling at the end
    started = hardware.metrics(synthetic_run(
        lambda t: np.where(t > hardware.TAP_TIME, 0.04 * np.sin(2 * np.pi * t / 1.2), 0.0), np.zeros_like))
    assert started["arm_peak_to_peak"] == 0.0
    assert hardware.arm_at_the_end(started).startswith("limit cycle, 0.080 rad peak to peak, period 1.20 s")


def test_after_the_tap_says_what_happened():
    never = hardware.metrics(synthetic_run(np.zeros_like, lambda t: 0.01 * np.sin(t)))
    assert hardware.after_the_tap(never).startswith("never left the band")
    assert np.isnan(never["recovery_time"])
    back = hardware.metrics(synthetic_run(np.zeros_like, lambda t: bump(t, hardware.TAP_TIME)))
    assert back["settled"] and back["recovery_time"] == pytest.approx(0.099, abs=1e-9)
    assert hardware.after_the_tap(back).startswith("back in the band after 0.099 s")
    # back in the band only near the end of the run: no claim that it stays
    late = hardware.metrics(synthetic_run(np.zeros_like, lambda t: bump(t, hardware.STOP_TIME - 0.6)))
    assert not late["settled"] and np.isnan(late["recovery_time"])
    assert hardware.after_the_tap(late).startswith("not back in the band for good by the end")
    hunting = hardware.metrics(synthetic_run(np.zeros_like, lambda t: 0.03 * np.sin(20 * t)))
    assert hardware.after_the_tap(hunting) == "hunts beyond the band before the tap"


def test_runs_without_the_realism_keep_their_csv_layout(tmp_path):
    plain = simulate(stop_time=0.01)
    header = open(plain.to_csv(tmp_path / "plain.csv")).readline().strip().split(",")
    assert not any(name.endswith(("_meas", "_hat", "u_applied")) for name in header)
    rig = simulate(stop_time=0.01, plant_parameters={"encoder_counts": 2048})
    header = open(rig.to_csv(tmp_path / "rig.csv")).readline().strip().split(",")
    assert "plant.theta1_meas" in header and "controller.theta2_hat" in header
