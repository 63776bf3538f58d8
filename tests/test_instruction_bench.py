"""python -m rip.instruction_bench counts the paper's loop in instructions with callgrind. The
coupled loop makes every call the FMUs alone make (the sets and the steps), and the reads and
the master's own work besides: it must count more than the FMUs alone, and both must be of the
size of a step of these FMUs (thousands of instructions, not the tens a broken subtraction of
the runs of one step would leave, nor the millions of an instantiation). The metrics of a run,
counted apart, scan its samples: tens to hundreds of instructions per step."""

import re

from rip import instruction_bench


def test_the_coupled_loop_counts_more_instructions_than_the_fmus_alone(capsys):
    assert instruction_bench.main(["--runs", "1", "--stop-time", "0.05", "--ordering", "gauss-seidel"]) == 0
    out = capsys.readouterr().out
    assert "instructions per 1 ms step of the paper's loop (callgrind; 1 run of 0.05 s" in out, out
    row = re.search(r"gauss-seidel +([\d,]+) +([\d,]+) +([\d.]+)% +([\d,]+) +([\d.]+)%", out)
    assert row, out
    coupled, alone, metrics = (int(row.group(i).replace(",", "")) for i in (1, 2, 4))
    assert 1_000 < alone < coupled < 100_000, out
    assert abs(float(row.group(3)) - 100 * (coupled / alone - 1)) < 0.1, out
    # the metrics scan the run's samples: some instructions per step, fewer than the FMUs' step
    assert 10 < metrics < alone, out
    assert abs(float(row.group(5)) - 100 * metrics / alone) < 0.1, out
