"""The benchmark commands (python -m rip.bench, rip.gym_bench, rip.mpc_bench,
rip.instruction_bench) refuse an option
that would make their figures meaningless, or never end, before they measure anything: a
median of no run printed NaN and called a target missed."""

import pytest

from rip import bench, gym_bench, instruction_bench, mpc_bench


@pytest.mark.parametrize("main, argv, message", [
    (bench.main, ["--runs", "0"], "--runs 0: a median needs at least 1 run"),
    (bench.main, ["--fmpy-runs", "-1"], "--fmpy-runs -1: a median needs at least 1 run"),
    (gym_bench.main, ["--envs", "0"], "--envs 0: a vector environment has at least 1 sub-environment"),
    (gym_bench.main, ["--seconds", "nan"], "--seconds nan: must be a finite number of seconds > 0"),
    (gym_bench.main, ["--seconds", "inf"], "--seconds inf: must be a finite number of seconds > 0"),
    (gym_bench.main, ["--seconds", "0"], "--seconds 0.0: must be a finite number of seconds > 0"),
    (mpc_bench.main, ["--grid", "1"], "--grid 1: at least 2 points per axis"),
    (instruction_bench.main, ["--runs", "0"], "argument --runs: '0': a count needs at least 1 run"),
    (instruction_bench.main, ["--stop-time", "0.0015"], "--stop-time 0.0015: stop_time - start_time = 0.0015 is not "
                                                        "a multiple of step = 0.001"),
    (instruction_bench.main, ["--stop-time", "0.001"], "--stop-time 0.001: at least 2 steps of 1 ms"),
    (instruction_bench.main, ["--stop-time", "inf"], "--stop-time inf: stop_time = inf: must be a finite number"),
    (instruction_bench.main, ["--stop-time", "-1"], "--stop-time -1: stop_time = -1.0 must be after start_time"),
])
def test_a_benchmark_refuses_an_option_that_measures_nothing(capsys, main, argv, message):
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2 and message in capsys.readouterr().err
