"""The native master's messages print numbers in a short form: a step of 5e-324 is "5e-324",
not 324 zeros (Rust's plain `{}` of a float has no exponent)."""

import subprocess

import pytest

from rip import master, ssp

CLI = master.ROOT / "target" / "release" / "cosim"


@pytest.mark.parametrize("step, shown", [("5e-324", "5e-324"), ("1e-300", "1e-300"), ("1e300", "1e300")])
def test_a_refused_step_is_printed_short(step, shown):
    done = subprocess.run([str(CLI), "run", str(ssp.SSP), "--step", step, "--stop-time", "1"],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode != 0
    assert f"step = {shown}" in done.stderr and len(done.stderr) < 300, done.stderr


@pytest.mark.parametrize("option, value, shown", [("--stop-time", "-1", "stop_time"), ("--step", "-0.001", "step"),
                                                  ("--start-time", "-5", None)])
def test_a_negative_time_is_a_value_with_the_masters_own_verdict(option, value, shown):
    """A negative number after a time option is that option's value (not "an unexpected
    argument"): a negative stop time or step is refused by the master, naming it; a negative
    start time is a valid start."""
    args = {"--step": "0.001", "--stop-time": "0.01"}
    args[option] = value
    done = subprocess.run([str(CLI), "run", str(ssp.SSP), *[x for kv in args.items() for x in kv]],
                          capture_output=True, text=True, timeout=60)
    assert "unexpected argument" not in done.stderr, done.stderr
    if shown is None:
        assert done.returncode == 0, done.stderr
    else:
        assert done.returncode != 0 and shown in done.stderr and value.lstrip("-") in done.stderr, done.stderr
