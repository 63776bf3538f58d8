"""The ArmReference's parameters at hostile values, for every profile (FMI 2.0 and 3.0): each
either is refused by its setter or at the exit of initialization with the parameter named, or
gives a finite set-point over a run through the profile's changes; never a non-finite value
behind OK, never a crash (each case in a child process)."""

import math
from pathlib import Path

import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

from fmi_raw import extracted

ROOT = Path(__file__).resolve().parents[2]
PROFILES = ("constant", "step", "square", "sine", "smooth")
HOSTILE = {
    "amplitude": (1e308, -1e308, 5e-324, math.nan, math.inf),
    "period": (0.0, -1.0, 5e-324, 1e308, math.nan, math.inf),
    "offset": (1e308, -1e308, math.nan),
    "start_time": (1e308, -1e308, math.nan, -math.inf),
    "transition_time": (0.0, -1.0, 5e-324, 1e308, math.nan),
}
OK, ERROR = 0, 3


def run(standard, profile, name, value):
    """(where it stopped: 'set', 'init', 'get' or None, status, values, log)."""
    path = ROOT / "dist" / ("fmi3/" if standard == 3 else "") / "ArmReference.fmu"
    unzipdir, md = extracted(path)
    var = {v.name: v for v in md.modelVariables}
    log = []
    item = next(int(i.value) for i in var["profile"].declaredType.items if i.name == profile)
    if standard == 2:
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier="ArmReference", instanceName="ref")
        fmu.instantiate(loggingOn=False)
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        set_int, set_real, get_real = fmu.setInteger, fmu.setReal, fmu.getReal
    else:
        fmu = FMU3Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier="ArmReference", instanceName="ref")
        fmu.instantiate(loggingOn=False, logMessage=lambda _e, _s, _c, m: log.append(m.decode(errors="replace")))
        fmu.enterInitializationMode(startTime=0.0)
        set_int, set_real, get_real = fmu.setInt64, fmu.setFloat64, fmu.getFloat64
    stage = "set"
    try:
        set_int([var["profile"].valueReference], [item])
        set_real([var[name].valueReference], [value])
        stage = "init"
        fmu.exitInitializationMode()
        stage = "get"
        values, t = [], 0.0
        for h in (0.5, 0.6, 1.9, 4.0, 8.0, 100.0):
            values += get_real([var["theta1_ref"].valueReference])
            fmu.doStep(t, h)
            t += h
        values += get_real([var["theta1_ref"].valueReference])
        return None, OK, values, log
    except FMICallException as e:
        return stage, int(e.status), None, log


@pytest.mark.parametrize("standard", [2, 3])
@pytest.mark.parametrize("profile", PROFILES)
@pytest.mark.parametrize("name, value", [(n, v) for n, vs in HOSTILE.items() for v in vs])
def test_hostile_parameters_are_refused_or_give_finite_set_points(child, standard, profile, name, value):
    stage, status, values, log = child(run, standard, profile, name, value)
    if stage is None:
        assert all(math.isfinite(v) for v in values), f"{name} = {value}: {values} behind OK"
        return
    assert status == ERROR, (stage, status)
    if standard == 3:
        assert any(name in m or "not a finite number" in m for m in log), log
