"""Co-simulation of the closed loop, plant FMU + state-feedback controller FMU, on either engine.

    from rip import simulate
    run = simulate(design="dlqr", controller_parameters={"q1": 15, "q2": 1, "q3": 1, "q4": 1})
    run.time, run.plant["theta2"], run.controller["u"], run.gains

Three orderings of one communication step from t to t + h:

- "gauss-seidel" (default): read the plant outputs at t, set them as controller
  inputs, read u (the controller has direct feedthrough: u = -K (x(t) - x_ref)),
  set it as plant input, step both. This is the sampled-data loop without any
  extra delay: u(t_k) = -K x(t_k), held over [t_k, t_k + h).
- "jacobi": the scheme of fmpy.ssp.simulation.simulate_ssp, call for call: the
  connector values start at 0, every FMU gets its inputs from the connector
  values, steps, and its outputs are read; only then are outputs copied to
  inputs. The controller therefore sees the plant one step late, and the first
  two plant steps run with u = 0. Time is accumulated (t += h) as simulate_ssp
  does, so both masters pass bitwise the same communication points.
- "jacobi-ivp": Jacobi with initial value propagation, the scheme of Ecos and
  OSP libcosim: after initialization the connectors are set from the
  initialized outputs (the controller gets x(t0), the plant gets
  u(t0) = -K x(t0)), then every step is Jacobi as above. The plant steps
  [t_k, t_k+1) with u = -K x(t_k-1) for k >= 1 and with u(t0) for k = 0: one
  step late like "jacobi", but without the two open-loop steps at the start.

simulate() runs the scenario on the fmpy engine (rip.fmpy_master, the reference) or on the
native one (rip.native); both stand on rip.engine (the scenario, the Result, the step-grid and
set-point rules, the errors), whose names this module also offers.

With a third FMU (the arm reference, or any list of components and
connections given to `cosimulate`) the same schemes apply to every connection.

Every output of both FMUs is recorded at every communication point. In the
"gauss-seidel" ordering the plant outputs that depend on u (tau1, current) are
read after u(t_k) is set, so a row holds the values just after t_k. In "jacobi"
they are read right after the step, as fmpy does (before the new u arrives).
"""

# rip.engine's names and the fmpy engine's building blocks, offered here too (scripts and the
# tests reach them as rip.master.X)
from . import fmpy_master
from .engine import (CONNECTIONS, CONTROLLER_FMU, DESIGNS, DIST, ENGINES, HARDWARE_OUTPUTS, HARDWARE_PARAMETERS,
                     MPC_OUTPUTS, ORDERINGS, PLANT_FMU, REFERENCE_CONNECTIONS, REFERENCE_FMU, ROOT, STATE,
                     STATUS_NAMES, SWING_UP_OUTPUTS, Result, SimulationError, StepRefused, UnknownVariable,
                     checked_set_point, scenario, unknown_variable)
from .fmpy_master import CoSimulation, FmuFile, Instance, cosimulate, load


def simulate(
    design=None,
    stop_time=10.0,
    step=1e-3,
    x0=None,
    plant_parameters=None,
    controller_parameters=None,
    poles=None,
    q=None,
    r=None,
    gains=None,
    ordering="gauss-seidel",
    start_time=0.0,
    set_point=None,
    plant_fmu=PLANT_FMU,
    controller_fmu=CONTROLLER_FMU,
    reference_parameters=None,
    reference_fmu=REFERENCE_FMU,
    engine="fmpy",
    rig=None,
):
    """Run the closed loop and return a Result.

    design: 'pole_placement' | 'lqr' | 'dlqr' | 'manual' | 'mpc' (None: the controller's default, dlqr).
    x0: initial [theta1, theta2, omega1, omega2] (None: the plant's default, [0, 0.1, 0, 0]).
    rig: a preset of rip.rigs ('paper', 'qube-servo-2', 'qube-servo-3', 'srv02-rotpen') or a
      .ssv parameter set: the plant and the controller's design model of that rig, its voltage
      limit and encoders; plant_parameters and controller_parameters override it.
    plant_parameters, controller_parameters: {name: value} for any parameter (or input
      start value) of either FMU, set before initialization.
    poles (4 complex), q (4 diagonal weights), r, gains (4, for 'manual'): shorthands for
      the controller's p*_re/p*_im, q1..q4, r, manual_K1..4 parameters.
    set_point: (value, at): the arm set-point theta1_ref steps from its start value (0,
      or controller_parameters["theta1_ref"]) to value at the first communication point
      t >= at; recorded in Result.set_point.
    reference_parameters: {name: value} of the ArmReference FMU (e.g. {"profile": "square",
      "amplitude": 0.5236, "period": 8}); given, a third FMU drives the controller's theta1_ref
      (REFERENCE_CONNECTIONS), its output is in result.outputs["reference"] and result.set_point.
    The run has round((stop_time - start_time) / step) communication steps of length step.
    A step that an FMU refuses raises StepRefused, whose .result holds the run so far.
    engine: 'fmpy' (the reference: the master of rip.fmpy_master on fmpy) or 'native' (the Rust
      master of cosim/ through the rip_cosim extension, see rip.native): the same FMI calls
      in the same order, hence the same Result bit for bit, many times faster (set_point
      and reference_parameters included). For many runs, load once with rip.native.Loop
      and call its run() or run_batch().
    """
    if engine not in ENGINES:
        raise ValueError(f"engine {engine!r}: must be one of {ENGINES}")
    if set_point is not None and reference_parameters is not None:
        raise ValueError("set_point and reference_parameters both set theta1_ref: give one")
    set_point = checked_set_point(set_point)
    plant_values, controller_values = scenario(design, x0, plant_parameters, controller_parameters, poles, q, r, gains,
                                               rig)
    if engine == "native":
        from . import native

        loop = native.Loop.cached(plant_fmu, controller_fmu, None if reference_parameters is None else reference_fmu)
        try:
            result = loop.run_values(plant_values, controller_values, stop_time, step, ordering, start_time,
                                     set_point, reference_parameters)
        except StepRefused as e:
            if rig is not None:
                e.result.settings["rig"] = str(rig)
            raise
        if rig is not None:
            result.settings["rig"] = str(rig)
        return result
    return fmpy_master.run(plant_values, controller_values, stop_time, step, ordering, start_time, set_point,
                           reference_parameters, plant_fmu, controller_fmu, reference_fmu, rig)
