"""Test code in a child process: a crash in an FMU (a segfault, an abort, a panic across the C
boundary) then fails the test that caused it, with the signal or the child's traceback, instead
of killing pytest. Code that runs many cases in one child calls `reached(case)` before each: a
crash or a hang then names the last case reached.

Every child is a fork of one forkserver that has imported the heavy modules once: a fresh
process, as with spawn, without paying the imports each time. What runs there is a module-level
function (the forkserver imports it by name, so its module's name must be unique: not a
conftest), with picklable arguments and result.

A child ends with os._exit, so nothing it leaves behind is cleaned up at exit; its temporary
files (FMUs fmpy extracts, among them) go to a folder of its own that the parent removes when
the child has ended, crashed or been killed.
"""

import multiprocessing
import os
import shutil
import tempfile
import time
import traceback

# What the forkserver imports once, before it forks the children.
PRELOAD = ["numpy", "pytest", "fmpy.fmi2", "fmi_raw"]

_context = None
# In a child: where reached() reports (the parent's pipe).
_report = None


def _forkserver():
    global _context
    if _context is None:
        _context = multiprocessing.get_context("forkserver")
        _context.set_forkserver_preload(PRELOAD)
    return _context


def reached(case):
    """In a child of in_child: `case` is about to run (the parent names it if the child dies)."""
    if _report is not None:
        _report.send(("case", case))


def _child_main(function, args, env, scratch, report):
    global _report
    _report = report
    os.environ.update(env)
    os.environ["TMPDIR"] = scratch  # the C and Rust code it calls too
    tempfile.tempdir = scratch
    try:
        result = function(*args)
    except BaseException:
        report.send(("error", traceback.format_exc()))
        report.close()
        os._exit(1)
    report.send(("ok", result))
    report.close()
    os._exit(0)  # no interpreter teardown: only the function's own calls are under test


def in_child(function, *args, env=None, timeout=120):
    """`function(*args)` in a fresh child process, with the environment variables `env` set
    there; its result. An exception in the child, a crash or a hang fails the calling test with
    the child's traceback, the signal or the timeout, and the last case the child reached."""
    scratch = tempfile.mkdtemp(prefix="rip-child-")
    try:
        return _run_child(function, args, env, scratch, timeout)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def _run_child(function, args, env, scratch, timeout):
    ctx = _forkserver()
    receive, send = ctx.Pipe(duplex=False)
    child = ctx.Process(target=_child_main, args=(function, args, dict(env or {}), scratch, send))
    child.start()
    send.close()
    deadline = time.monotonic() + timeout
    cases, last = 0, None
    while True:
        if not receive.poll(max(0.0, deadline - time.monotonic())):
            # neither a report nor an exit in time: a hang, killed now
            child.kill()
            child.join()
            raise AssertionError(f"child process timed out after {timeout} s{_where(cases, last)}")
        try:
            kind, value = receive.recv()
        except EOFError:  # the child died before reporting
            kind, value = "error", "no report"
        if kind != "case":
            break
        cases, last = cases + 1, value
    child.join(timeout)  # a report is followed by os._exit at once
    if child.exitcode != 0 or kind != "ok":
        how = f"crashed (signal {-child.exitcode})" if child.exitcode < 0 else "failed"
        raise AssertionError(f"child process {how}{_where(cases, last)}:\n{value}")
    return value


def _where(cases, last):
    return f" after {cases} cases; last case reached: {last}" if cases else ""
