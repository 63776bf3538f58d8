"""Every parameter of the plant and the controller at hostile values, FMI 2.0 and 3.0: the
physical parameters and every option built since (friction, amplifier limits, encoders, noise,
disturbances, estimators, integral action, swing-up, MPC). Each value is either refused, with a
message naming the parameter, by its setter or at the exit of initialization, or the FMU runs
0.05 s with every output finite behind OK; a step may also be refused, with a message. Never a
crash, never a non-finite value behind OK.

The parameters are read from each FMU's modelDescription.xml, so a parameter added later is in
this family without a line here. Each (FMU, standard, parameter) runs in its own child process,
one fresh instance per value."""

import math
from pathlib import Path

import fmpy
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions
from fmpy.fmi2 import fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE
from fmpy.fmi3 import FMU3Slave

import fmpy_logger_proxy
from fmi_raw import extracted

ROOT = Path(__file__).resolve().parents[2]
FMUS = {"plant": "RotaryInvertedPendulum", "controller": "StateFeedbackController"}
REAL_VALUES = (math.nan, math.inf, -math.inf, 1e308, -1e308, -1.0, 0.0, 5e-324)
OK, WARNING, DISCARD, ERROR = 0, 1, 2, 3
STEPS, STEP = 50, 1e-3
# The configurations each parameter is tried in, so that the options are in use when their
# parameters are hostile (set first; the hostile value is set after them).
CONFIGURATIONS = {
    "plant": {
        "ideal": {},
        "rig": {"tau_c1": 0.005, "tau_c2": 1e-4, "u_sat": 5.0, "encoder_counts": 2048, "noise_std_1": 1e-4,
                "noise_std_2": 1e-4, "noise_seed": 7, "b1": 1e-4, "b2": 1e-5, "J2_long": 1e-6, "J2_cross": 1e-7},
    },
    "controller": {
        "dlqr": {},
        "observer, integral action": {"estimator": 2, "integral_action": True},
        "pole placement, kalman": {"design": 1, "estimator": 3},
        "lqr, kalman, voltage limit": {"design": 2, "estimator": 3, "u_max": 10.0},
        "manual, derivative filter": {"design": 4, "estimator": 1, "manual_K1": -1.0, "manual_K2": -50.0,
                                      "manual_K3": -1.0, "manual_K4": -7.0},
        "swing-up": {"strategy": 1, "u_max": 10.0},
        "mpc": {"design": 5, "u_max": 10.0, "theta1_max": 1.0, "horizon": 10},
    },
}


def fmu_path(fmu, standard):
    return ROOT / "dist" / ("fmi3" if standard == 3 else "") / f"{FMUS[fmu]}.fmu"


def parameters(fmu, standard):
    md = fmpy.read_model_description(str(fmu_path(fmu, standard)))
    return [v.name for v in md.modelVariables if v.causality == "parameter" and v.type != "Boolean"
            and v.type != "String"]


def hostile_values(var):
    if var.type in ("Real", "Float64"):
        return REAL_VALUES
    if var.type == "Enumeration":
        items = [int(i.value) for i in var.declaredType.items]
        return (min(items) - 1, max(items) + 1, -(2**31))
    return (-1, 2**31 - 1, -(2**31))


class Instance:
    """One instance of an FMU, through fmpy, with its log recorded."""

    def __init__(self, fmu, standard, md, unzipdir):
        self.standard, self.log = standard, []
        self.var = {v.name: v for v in md.modelVariables}
        identifier = md.coSimulation.modelIdentifier
        if standard == 2:
            def record(_env, _name, status, _category, message):
                self.log.append((message or b"").decode(errors="replace"))

            cb = fmi2CallbackFunctions()
            cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
            cb.freeMemory = fmi2CallbackFreeMemoryTYPE(fmpy.free)
            self._route = fmpy_logger_proxy.route(cb, record)
            self._cb = cb
            self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=identifier,
                                 instanceName=fmu)
            self.fmu.instantiate(callbacks=cb, loggingOn=False)
            self.fmu.setupExperiment(startTime=0.0)
            self.fmu.enterInitializationMode()
        else:
            self.fmu = FMU3Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=identifier,
                                 instanceName=fmu)
            self.fmu.instantiate(loggingOn=False, logMessage=lambda _e, _s, _c, m: self.log.append(
                m.decode(errors="replace")))
            self.fmu.enterInitializationMode(startTime=0.0)

    def set(self, name, value):
        v = self.var[name]
        if v.type == "Boolean":
            self.fmu.setBoolean([v.valueReference], [bool(value)])
        elif v.type in ("Real", "Float64"):
            (self.fmu.setReal if self.standard == 2 else self.fmu.setFloat64)([v.valueReference], [value])
        elif self.standard == 2:
            self.fmu.setInteger([v.valueReference], [value])
        else:
            (self.fmu.setInt32 if v.type == "Int32" else self.fmu.setInt64)([v.valueReference], [value])

    def get_reals(self, names):
        refs = [self.var[n].valueReference for n in names]
        return (self.fmu.getReal if self.standard == 2 else self.fmu.getFloat64)(refs)


def run(fmu, standard, configuration, name):
    """For each hostile value of one parameter in a configuration: (value, where it stopped: 'set', 'init', 'step'
    or None, the status, the log, the non-finite outputs read behind OK)."""
    path = fmu_path(fmu, standard)
    unzipdir, md = extracted(path)
    reals = [v.name for v in md.modelVariables if v.type in ("Real", "Float64")
             and v.causality in ("output", "calculatedParameter")]
    inputs = [v.name for v in md.modelVariables if v.type in ("Real", "Float64") and v.causality == "input"]
    outcomes = []
    for value in hostile_values({v.name: v for v in md.modelVariables}[name]):
        inst = Instance(fmu, standard, md, unzipdir)
        stage, status, bad = "set", OK, []
        for option, setting in CONFIGURATIONS[fmu][configuration].items():
            inst.set(option, setting)
        try:
            inst.set(name, value)
            stage = "init"
            inst.fmu.exitInitializationMode()
            stage = "step"
            t = 0.0
            for _ in range(STEPS):
                for i in inputs:
                    inst.set(i, 0.01)
                bad += [(n, x) for n, x in zip(reals, inst.get_reals(reals)) if not math.isfinite(x)]
                inst.fmu.doStep(t, STEP)
                t += STEP
            bad += [(n, x) for n, x in zip(reals, inst.get_reals(reals)) if not math.isfinite(x)]
            stage = None
        except FMICallException as e:
            status = int(e.status)
        outcomes.append((value, stage, status, list(inst.log), bad))
        try:
            inst.fmu.freeInstance()
        except Exception:
            pass
    return outcomes


CASES = [(fmu, standard, configuration, name) for fmu in FMUS for standard in (2, 3)
         for configuration in CONFIGURATIONS[fmu] for name in parameters(fmu, standard)]


@pytest.mark.parametrize("fmu, standard, configuration, name", CASES)
def test_a_hostile_parameter_is_refused_naming_it_or_runs_finite(child, fmu, standard, configuration, name):
    problems = []
    for value, stage, status, log, bad in child(run, fmu, standard, configuration, name):
        case = f"{name} = {value}"
        if bad:
            problems.append(f"{case}: non-finite {bad[:3]} behind OK")
        if stage is None:
            continue
        if stage == "step" and status in (DISCARD, ERROR):
            if not log:
                problems.append(f"{case}: step refused ({status}) without a message")
            continue
        if status != ERROR:
            problems.append(f"{case}: {stage} gave status {status}")
        elif not any(name in m for m in log):
            problems.append(f"{case}: refused at {stage} without naming it: {log[-2:]}")
    assert not problems, "\n".join(problems)
