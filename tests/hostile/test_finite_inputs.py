"""No getter answers OK with a value that is not a finite number, even when every input is
finite (docs/architecture.md, the FMU edge): plant u or tau_dist = +-1e308 overflow the
accelerations, a controller omega2 = 1e200 its energy error, an ArmReference sine started at
-1e308 its set-point. Each getter answers fmi2Error / fmi3Error naming the variable and the
inputs, or a finite value with OK; FMI 2.0 through fmpy's FMU2Slave, FMI 3.0 through FMU3Slave.
Every case runs in a child process."""

import math
from pathlib import Path

import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

import fmi_raw

ROOT = Path(__file__).resolve().parents[2]
FMUS = {
    "plant": "RotaryInvertedPendulum.fmu",
    "controller": "StateFeedbackController.fmu",
    "reference": "ArmReference.fmu",
}
ERROR = 3


def read_after_set(standard, which, parameters, inputs, outputs):
    """Instantiate, set parameters, initialize, set inputs, read outputs: (status, values, log)."""
    path = ROOT / "dist" / ("fmi3/" if standard == 3 else "") / FMUS[which]
    unzipdir, md = fmi_raw.extracted(path)
    vr = {v.name: v for v in md.modelVariables}
    log = []
    if standard == 2:
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.coSimulation.modelIdentifier,
                        instanceName=which)
        recorder = fmi_raw.LogRecorder()
        fmu.instantiate(loggingOn=False, callbacks=recorder.callbacks)
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
    else:
        def logger(_env, status, _category, message):
            log.append(message.decode(errors="replace"))

        fmu = FMU3Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.coSimulation.modelIdentifier,
                        instanceName=which)
        fmu.instantiate(loggingOn=False, logMessage=logger)
        fmu.enterInitializationMode(startTime=0.0)

    def set_values(values):
        for name, value in values.items():
            v = vr[name]
            if isinstance(value, str):  # an enumeration item by name
                value = next(int(i.value) for i in v.declaredType.items if i.name == value)
            if standard == 3 and v.type == "Enumeration":  # FMI 3.0 enumerations are Int64
                fmu.setInt64([v.valueReference], [int(value)])
            elif v.type in ("Enumeration", "Integer", "Int32"):
                (fmu.setInteger if standard == 2 else fmu.setInt32)([v.valueReference], [int(value)])
            else:
                (fmu.setReal if standard == 2 else fmu.setFloat64)([v.valueReference], [float(value)])

    set_values(parameters)
    fmu.exitInitializationMode()
    set_values(inputs)
    try:
        values = (fmu.getReal if standard == 2 else fmu.getFloat64)([vr[n].valueReference for n in outputs])
        status = 0
    except FMICallException as e:
        values, status = None, int(e.status)
    if standard == 2:
        log = [m[2] for m in recorder.messages]
    return status, values, log


CASES = [
    ("plant", {}, {"u": 1e308}, ["alpha1", "alpha2"], "u = 1e308"),
    ("plant", {}, {"u": -1e308}, ["alpha1", "alpha2"], "u = -1e308"),
    ("plant", {}, {"tau_dist": 1e308}, ["alpha1", "alpha2"], "tau_dist = 1e308"),
    ("plant", {}, {"tau_dist": -1e308}, ["alpha1", "alpha2"], "tau_dist = -1e308"),
    ("controller", {}, {"omega2": 1e200}, ["energy_error"], "omega2 = 1e200"),
    ("reference", {"profile": "sine", "start_time": -1e308}, {}, ["theta1_ref"], "theta1_ref"),
]


@pytest.mark.parametrize("standard", [2, 3])
@pytest.mark.parametrize("which, parameters, inputs, outputs, named", CASES)
def test_finite_inputs_never_give_a_non_finite_value_behind_ok(child, standard, which, parameters, inputs, outputs,
                                                               named):
    status, values, log = child(read_after_set, standard, which, parameters, inputs, outputs)
    if status == 0:
        assert all(math.isfinite(v) for v in values), f"{dict(zip(outputs, values))} behind OK"
        return
    assert status == ERROR, status
    assert any("not a finite number" in m and named in m for m in log), log
