"""The test kit's child processes (tests/isolation.py): a crash, an exception or a hang in the
child fails the calling test with the signal, the child's traceback or the timeout, and the
last case the child reached; it never takes pytest down."""

import os
import time

import pytest

from isolation import in_child, reached


def crash():
    os.abort()


def crash_in_the_second_case():
    reached("first")
    reached("second")
    os.abort()


def fail():
    raise ValueError("the child's own message")


def hang():
    time.sleep(600)


def environment(name):
    return os.environ.get(name)


def test_a_crash_in_the_child_fails_the_test_with_its_signal():
    with pytest.raises(AssertionError, match=r"crashed \(signal 6\)"):
        in_child(crash)


def test_a_crash_names_the_last_case_the_child_reached():
    with pytest.raises(AssertionError, match=r"crashed \(signal 6\) after 2 cases; last case reached: second"):
        in_child(crash_in_the_second_case)


def test_an_exception_in_the_child_fails_the_test_with_its_traceback():
    with pytest.raises(AssertionError, match=r"(?s)failed.*ValueError: the child's own message"):
        in_child(fail)


def test_the_child_gets_the_environment_and_returns_its_result():
    assert in_child(environment, "RIP_ISOLATION_PROBE", env={"RIP_ISOLATION_PROBE": "set"}) == "set"
    assert "RIP_ISOLATION_PROBE" not in os.environ


def test_a_hang_in_the_child_fails_the_test_at_its_timeout():
    timeout = 5
    started = time.monotonic()
    with pytest.raises(AssertionError, match=f"timed out after {timeout} s"):
        in_child(hang, timeout=timeout)
    # killed when the timeout is up, not after a second wait as long
    assert time.monotonic() - started < 2 * timeout


def extract_the_plant_then(end):
    """Extract the plant FMU as the suite's tests do (fmpy.extract, into a temporary folder), name
    the folder as the case reached, then end as `end` says."""
    import fmpy

    from rip.engine import PLANT_FMU

    folder = str(fmpy.extract(str(PLANT_FMU)))
    reached(folder)
    if end == "crash":
        os.abort()
    return folder


@pytest.mark.parametrize("end", ["return", "crash"])
def test_what_a_child_extracts_is_removed_when_it_ends(end):
    # The child ends with os._exit (no cleanup at exit) or a signal; the parent removes its
    # temporary folder, so thousands of children do not fill the disk.
    if end == "return":
        folder = in_child(extract_the_plant_then, end)
    else:
        with pytest.raises(AssertionError, match="crashed") as crashed:
            in_child(extract_the_plant_then, end)
        folder = str(crashed.value).split("last case reached: ")[1].split(":\n")[0]
    assert os.path.isabs(folder)
    assert not os.path.exists(folder)
