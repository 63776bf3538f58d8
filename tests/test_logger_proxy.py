"""The test helpers' use of fmpy's native logger proxy (tests/fmpy_logger_proxy.py).

The proxy calls one process-wide Python logger. A helper that registered its own and was then
freed left it dangling, and the next FMU logging through the proxy (fmpy's default callbacks,
as in fmpy.simulate_fmu) crashed the process: a segfault when test_controller_sampling.py and
test_tracking.py ran in one pytest process. Run in a child process, so a crash fails this test
instead of ending the suite.
"""

import subprocess
import sys
import textwrap
from pathlib import Path

TESTS = Path(__file__).resolve().parent
REFERENCE = TESTS.parent / "dist" / "ArmReference.fmu"

CHILD = textwrap.dedent(
    f"""
    import gc
    import fmpy
    import controller_helpers as ch

    # A controller instance whose logger goes through the proxy, freed and collected.
    c = ch.Controller(logging_on=True)
    c.setup()
    c.set(sample_period=-1.0)
    assert c.exit_init() >= ch.fmi2Error  # refused, and logged to this instance
    assert any("sample_period" in m[2] for m in c.messages if m[0] >= ch.fmi2Error), c.messages
    c.free()
    del c
    gc.collect()

    def refused_by_fmpy():
        try:
            fmpy.simulate_fmu({str(REFERENCE)!r}, stop_time=1.0, start_values={{"period": 0.0}})
        except Exception as e:
            return type(e).__name__
        raise SystemExit("period = 0 was accepted")

    # fmpy's default callbacks log the refusal through the proxy (this crashed).
    print("refused:", refused_by_fmpy())

    # A live instance: another FMU's messages must not reach it.
    live = ch.Controller(logging_on=True)
    live.messages.clear()
    print("refused:", refused_by_fmpy())
    assert live.messages == [], live.messages
    live.free()
    print("ok")
    """
)


def test_a_freed_helper_leaves_no_dangling_logger():
    done = subprocess.run(
        [sys.executable, "-X", "faulthandler", "-c", CHILD],
        cwd=TESTS,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, (done.returncode, done.stdout, done.stderr[-3000:])
    assert done.stdout.strip().endswith("ok"), done.stdout
