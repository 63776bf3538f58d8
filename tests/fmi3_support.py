"""The FMI 3.0 FMUs (dist/fmi3/) driven with fmpy's FMI 3.0 classes: an instance
addressed by variable names, and the closed loop in the master's default ordering,
call for call as rip.fmpy_master._gauss_seidel does it with the FMI 2.0 FMUs."""

from pathlib import Path

import numpy as np
from fmpy.fmi3 import FMU3Model, FMU3Slave

import rip
from fmi_raw import extracted
from rip import master

ROOT = Path(__file__).resolve().parents[1]
PLANT_FMU3 = ROOT / "dist" / "fmi3" / "RotaryInvertedPendulum.fmu"
CONTROLLER_FMU3 = ROOT / "dist" / "fmi3" / "StateFeedbackController.fmu"


class Fmi3:
    """One FMI 3.0 instance (Co-Simulation or Model Exchange) with its log."""

    def __init__(self, path, name="instance", interface="CoSimulation", log=None, **instantiate):
        unzipdir, md = extracted(path)
        self.md = md
        self.variables = {v.name: v for v in md.modelVariables}
        self.log = [] if log is None else log  # (status, category, message)

        def log_message(_env, status, category, message):
            self.log.append((status, category.decode(), message.decode(errors="replace")))

        kind = FMU3Slave if interface == "CoSimulation" else FMU3Model
        # the binary is the same for both interfaces (a controller without Model
        # Exchange is asked anyway, to show that it refuses)
        block = md.coSimulation if interface == "CoSimulation" else (md.modelExchange or md.coSimulation)
        self.fmu = kind(guid=md.instantiationToken, unzipDirectory=unzipdir,
                        modelIdentifier=block.modelIdentifier, instanceName=name)
        self.fmu.instantiate(logMessage=log_message, **instantiate)

    def vr(self, names):
        return [self.variables[n].valueReference for n in names]

    def set(self, name, value):
        """A parameter or input by name, in its FMI 3.0 type (an enumeration by item name too)."""
        var = self.variables[name]
        if var.type == "Float64":
            self.fmu.setFloat64(self.vr([name]), [float(value)])
        elif var.type == "Enumeration":
            if isinstance(value, str):
                value = {i.name: int(i.value) for i in var.declaredType.items}[value]
            self.fmu.setInt64(self.vr([name]), [int(value)])
        elif var.type == "Int32":
            self.fmu.setInt32(self.vr([name]), [int(value)])
        elif var.type == "Boolean":
            self.fmu.setBoolean(self.vr([name]), [bool(value)])
        else:
            raise TypeError(f"{name}: type {var.type}")

    def initialize(self, values=None, start_time=0.0):
        for name, value in (values or {}).items():
            self.set(name, value)
        self.fmu.enterInitializationMode(startTime=start_time)
        self.fmu.exitInitializationMode()

    def outputs(self):
        return [v.name for v in self.md.modelVariables if v.causality == "output"]

    def read(self, names):
        """The values of `names`, each by the getter of its type, as floats (as rip's master)."""
        out = [0.0] * len(names)
        getters = {"Float64": self.fmu.getFloat64, "Int32": self.fmu.getInt32,
                   "Enumeration": self.fmu.getInt64, "Boolean": self.fmu.getBoolean}
        for type_, get in getters.items():
            index = [i for i, n in enumerate(names) if self.variables[n].type == type_]
            if index:
                for i, x in zip(index, get(self.vr([names[i] for i in index]))):
                    out[i] = float(x)
        return out

    def free(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


def closed_loop(stop_time, step, plant_values=None, controller_values=None):
    """The FMI 3.0 closed loop in rip.simulate's default ordering (gauss-seidel):
    (time, plant outputs, controller outputs) at every communication point."""
    plant, controller = Fmi3(PLANT_FMU3, "plant"), Fmi3(CONTROLLER_FMU3, "controller")
    try:
        plant.initialize(plant_values)
        controller.initialize(controller_values)
        to_c = [(src, dst) for a, src, _, dst in master.CONNECTIONS if a == "plant"]
        to_p = [(src, dst) for a, src, _, dst in master.CONNECTIONS if a == "controller"]
        p_out, c_out = plant.outputs(), controller.outputs()
        p_src, c_dst = plant.vr([s for s, _ in to_c]), controller.vr([d for _, d in to_c])
        c_src, p_dst = [c_out.index(s) for s, _ in to_p], plant.vr([d for _, d in to_p])
        n = int(round(stop_time / step))
        time, prows, crows = [], [], []
        for k in range(n + 1):
            t = k * step
            controller.fmu.setFloat64(c_dst, plant.fmu.getFloat64(p_src))
            c_values = controller.read(c_out)
            plant.fmu.setFloat64(p_dst, [c_values[i] for i in c_src])
            time.append(t)
            prows.append(plant.read(p_out))
            crows.append(c_values)
            if k == n:
                break
            plant.fmu.doStep(t, step)
            controller.fmu.doStep(t, step)
        return (np.array(time), dict(zip(p_out, np.array(prows).T)), dict(zip(c_out, np.array(crows).T)))
    finally:
        plant.free()
        controller.free()


def closed_loop_fmi2(stop_time, step, plant_values=None, controller_values=None):
    """The same loop with the FMI 2.0 FMUs, through rip.simulate."""
    run = rip.simulate(stop_time=stop_time, step=step, plant_parameters=plant_values,
                       controller_parameters=controller_values)
    return (run.time, {n: run.plant[n] for n in run.plant.dtype.names},
            {n: run.controller[n] for n in run.controller.dtype.names})
