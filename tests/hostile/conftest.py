"""The standing hostile suite: inputs at the FMU edge that once gave wrong numbers behind
fmi2OK, misleading messages or a crash. One test file per family (test_<family>.py); the
number of cases of each family and how they ended are printed at the end of the run, so a
family that silently shrinks (or re-opens) is visible."""

from collections import Counter, defaultdict
from pathlib import Path

import pytest

import controller_helpers
import fmi_raw
from isolation import in_child

HERE = Path(__file__).resolve().parent
# family -> outcome -> number of cases
_TALLY: dict[str, Counter] = defaultdict(Counter)


def _family(nodeid: str) -> str | None:
    path = Path(nodeid.split("::", 1)[0])
    if path.parent.name != HERE.name or not path.stem.startswith("test_"):
        return None
    return path.stem.removeprefix("test_")


def pytest_runtest_logreport(report):
    family = _family(report.nodeid)
    if family is None:
        return
    # One outcome per case: the call phase, or setup when it never got there (skip, error).
    if report.when == "call" or (report.when == "setup" and not report.passed):
        outcome = "xfailed" if hasattr(report, "wasxfail") else report.outcome
        _TALLY[family][outcome] += 1


def pytest_terminal_summary(terminalreporter):
    if not _TALLY:
        return
    terminalreporter.section("hostile cases per family")
    for family in sorted(_TALLY):
        outcomes = _TALLY[family]
        detail = ", ".join(f"{n} {outcome}" for outcome, n in sorted(outcomes.items()))
        terminalreporter.write_line(f"{family}: {sum(outcomes.values())} cases ({detail})")


@pytest.fixture(scope="session")
def fmu_env(plant_dir):
    """Where a child process finds this session's FMUs: the extracted plant directory and the
    private copy of the controller FMU."""
    return {fmi_raw.DIR_ENV: str(plant_dir), "CONTROLLER_FMU_COPY": controller_helpers.fmu_copy_path()}


@pytest.fixture
def child(fmu_env):
    """`child(function, *args)`: `in_child` with this session's FMUs."""
    return lambda function, *args, **kw: in_child(function, *args, env=fmu_env, **kw)
