"""Independent co-simulation engines running an SSP of the closed loop: Ecos (ecospy)
and OSP libcosim (libcosimpy). Both step Jacobi with initial value propagation,
the ordering rip.simulate(ordering="jacobi-ivp") reproduces.

Each run returns {"time": ..., "plant.theta1": ..., ...} at the communication
points t_1 .. t_n (libcosim shows no values before its first step; Ecos's t_0 is
dropped too, so both engines give the same rows). The engines record inputs at
different moments of a step (Ecos after the exchange, libcosim before it), so only
the plant's state is compared: it fixes the ordering, since a u one step earlier or
later moves the trajectory by far more than the tolerance.
"""

import numpy as np

SIGNALS = ("plant.theta1", "plant.theta2", "plant.omega1", "plant.omega2")


def _steps(stop_time, step):
    n = int(round(stop_time / step))
    if n < 1 or abs(n * step - stop_time) > 1e-9 * max(1.0, stop_time):
        raise ValueError(f"stop_time = {stop_time} is not a multiple of step = {step}")
    return n


def _ecos_rows(sim, stop_time, step):
    """Steps an initialized Ecos simulation to `stop_time`; the time and SIGNALS after each step."""
    names = [s.replace(".", "::") for s in SIGNALS]
    rows = []
    for _ in range(_steps(stop_time, step)):
        sim.step()
        rows.append([sim.get_time()] + [sim.get_real(n) for n in names])
    sim.terminate()
    return rows


def run_ecos(ssp, stop_time, step, parameter_set):
    """Ecos: loads the SSP, applies the components' parameter sets named parameter_set."""
    from ecospy import EcosSimulation

    sim = EcosSimulation(ssp_path=str(ssp), step_size=step)
    try:
        if not sim.init(parameter_set=parameter_set):
            raise RuntimeError(f"Ecos could not initialize {ssp}")
        rows = _ecos_rows(sim, stop_time, step)
    finally:
        sim.free()
    return _columns(rows)


def run_ecos_fmus(plant_fmu, controller_fmu, stop_time, step):
    """Ecos on two FMUs wired by rip.master.CONNECTIONS (no SSP: the FMI 3.0 FMUs),
    every parameter at its start value."""
    from ecospy import EcosSimulation, EcosSimulationStructure

    from rip import master

    structure = EcosSimulationStructure()
    structure.add_model("plant", str(plant_fmu))
    structure.add_model("controller", str(controller_fmu))
    for start, output, end, input_ in master.CONNECTIONS:
        structure.make_real_connection(f"{start}::{output}", f"{end}::{input_}")
    sim = EcosSimulation(structure=structure, step_size=step)
    try:
        if not sim.init():
            raise RuntimeError(f"Ecos could not initialize {plant_fmu} and {controller_fmu}")
        rows = _ecos_rows(sim, stop_time, step)
    finally:
        sim.free()
        structure.free()
    return _columns(rows)


def run_libcosim(ssp, stop_time, step):
    """libcosim: loads the SSP with a fixed step (in nanoseconds); the first parameter set
    bound to each component is applied by default."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    step_ns = int(round(step * 1e9))
    execution = CosimExecution.from_ssp_file(str(ssp), step_size=step_ns)
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    refs = {}
    for component in ("plant", "controller"):
        index = execution.slave_index_from_instance_name(component)
        refs[component] = index, {v.name.decode(): v.reference for v in execution.slave_variables(index)}
    wanted = [(refs[c][0], refs[c][1][v]) for c, v in (s.split(".") for s in SIGNALS)]
    rows = []
    for _ in range(_steps(stop_time, step)):
        if not execution.step(1):
            raise RuntimeError(f"libcosim failed to step {ssp}")
        t = execution.status().current_time * 1e-9
        rows.append([t] + [observer.last_real_values(i, [vr])[0] for i, vr in wanted])
    return _columns(rows)


def _columns(rows):
    data = np.asarray(rows, dtype=np.float64)
    return {name: data[:, j] for j, name in enumerate(("time",) + SIGNALS)}


def master_columns(run):
    """The same rows from a rip.simulate(ordering="jacobi-ivp") Result: t_1 .. t_n."""
    cols = {"time": run.time[1:]}
    for s in SIGNALS:
        cols[s] = run.plant[s.split(".")[1]][1:]
    return cols
