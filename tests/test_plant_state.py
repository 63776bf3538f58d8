"""fmi2Reset, FMU state rollback, serialization and independent instances.

Reproducibility is asserted bit for bit: the FMU is deterministic, so a restored
state must continue exactly as the original did (the solver's step-size memory
is part of the state; without it the first step after a restore would differ in
the last bits).
"""

import numpy as np
import pytest

from fmi_raw import ERROR, LAST_SUCCESSFUL_TIME

# A run with communication steps of different sizes, so the carried solver step matters.
STEPS = [1e-2, 3e-3, 2.5e-2, 7e-3, 1e-2] * 20
CAPTURE = 40  # the state is captured after this many steps

CONFIGS = {
    "default": {},
    "parameters": {"m2": 0.03, "b1": 1e-3, "b2": 2e-4, "theta2_0": 2.0, "u": 0.5},
    "tolerance": {"tolerance": 1e-7},
    "linear": {"linear": True, "theta2_0": 0.01},
}


def changed_everything(plant):
    """A value different from its start for every settable Real and Boolean."""
    values = {}
    for name, v in plant.variables.items():
        if v.causality not in ("parameter", "input"):
            continue
        if v.type == "Boolean":
            values[name] = True
        elif v.type == "Integer":
            values[name] = int(v.start) + 1
        elif name == "tolerance":
            values[name] = 1e-9
        else:
            values[name] = float(v.start) * 1.25 + 0.01
    return values


def start_values(plant):
    out = {}
    for name, v in plant.variables.items():
        if v.start is not None:
            if v.type == "Boolean":
                out[name] = v.start in ("true", True)
            elif v.type == "Integer":
                out[name] = int(v.start)
            else:
                out[name] = float(v.start)
    return out


def current_values(plant, names):
    return {n: plant.get1(n) for n in names}


def test_reset_restores_every_start_value_and_the_fresh_behaviour(new_plant):
    plant, fresh = new_plant(), new_plant()
    plant.initialize(**changed_everything(plant))
    plant.run([1e-2] * 50)
    plant.fmu.terminate()
    plant.fmu.reset()

    for p in (plant, fresh):
        p.fmu.setupExperiment(startTime=0.0)
        p.fmu.enterInitializationMode()
    starts = start_values(plant)
    assert current_values(plant, starts) == starts
    # calculated parameters and outputs follow the restored values exactly
    assert plant.snapshot() == fresh.snapshot()

    for p in (plant, fresh):
        p.fmu.exitInitializationMode()
        p.time = 0.0
    assert plant.run(STEPS)[1].tolist() == fresh.run(STEPS)[1].tolist()


@pytest.mark.parametrize("config", list(CONFIGS))
def test_fmu_state_rollback_reproduces_the_run_bit_for_bit(new_plant, config):
    plant = new_plant().initialize(**CONFIGS[config])
    plant.run(STEPS[:CAPTURE])
    t_capture = plant.time
    state = plant.fmu.getFMUstate()
    _, first = plant.run(STEPS[CAPTURE:])
    t_end = plant.time

    plant.fmu.setFMUstate(state)
    # the snapshot holds the time: the master continues from t_capture, not t_end
    assert plant.fmu.getRealStatus(LAST_SUCCESSFUL_TIME) == t_capture
    plant.time = t_end
    assert plant.status("doStep", t_end, 1e-3) == ERROR
    plant.time = t_capture
    _, second = plant.run(STEPS[CAPTURE:])
    assert second.tolist() == first.tolist()
    plant.fmu.freeFMUstate(state)


def serialized_run(new_plant, config, plant=None):
    """Runs `config` (on `plant` if given), serializes after CAPTURE steps; returns the bytes,
    the time of the capture and the rest of the run."""
    if plant is None:
        plant = new_plant().initialize(**CONFIGS[config])
    plant.run(STEPS[:CAPTURE])
    t_capture = plant.time
    state = plant.fmu.getFMUstate()
    data = plant.fmu.serializeFMUstate(state)
    plant.fmu.freeFMUstate(state)
    _, rest = plant.run(STEPS[CAPTURE:])
    return data, t_capture, rest


def continue_from(plant, data, t_capture):
    state = plant.fmu.deSerializeFMUstate(data)
    plant.fmu.setFMUstate(state)
    plant.fmu.freeFMUstate(state)
    plant.time = t_capture
    return plant.run(STEPS[CAPTURE:])[1]


def test_serialized_state_round_trip_bit_for_bit(new_plant):
    data, t_capture, rest = serialized_run(new_plant, "default")
    # into a fresh instance that was never initialized
    fresh = new_plant()
    assert continue_from(fresh, data, t_capture).tolist() == rest.tolist()
    # the byte stream itself round-trips
    again = fresh.fmu.deSerializeFMUstate(data)
    assert fresh.fmu.serializeFMUstate(again) == data
    fresh.fmu.freeFMUstate(again)


@pytest.mark.parametrize("config", ["parameters", "tolerance", "linear"])
def test_serialized_state_keeps_parameters_tolerance_and_model(new_plant, config):
    data, t_capture, rest = serialized_run(new_plant, config)
    fresh = new_plant()
    assert continue_from(fresh, data, t_capture).tolist() == rest.tolist()


def test_serialized_state_restores_into_the_same_instance(new_plant):
    plant = new_plant().initialize()
    data, t_capture, rest = serialized_run(new_plant, "default", plant)
    assert continue_from(plant, data, t_capture).tolist() == rest.tolist()


def test_two_instances_in_one_process_are_independent(new_plant):
    configs = {
        "a": ({}, [1e-3] * 400, [0.0] * 400),
        "b": ({"m2": 0.03, "theta2_0": 2.0, "Kb": 0.0}, [2.5e-3] * 400, list(np.linspace(-1, 1, 400))),
    }
    solo = {}
    for key, (params, steps, inputs) in configs.items():
        p = new_plant(name=f"solo_{key}").initialize(**params)
        solo[key] = p.run(steps, inputs=inputs)[1]
        p.free()

    a = new_plant(name="a").initialize(**configs["a"][0])
    b = new_plant(name="b").initialize(**configs["b"][0])
    rows = {"a": [a.outputs()], "b": [b.outputs()]}
    for k in range(400):  # interleaved: every call alternates between the instances
        for key, p in (("a", a), ("b", b)):
            p.set(u=configs[key][2][k])
        for key, p in (("a", a), ("b", b)):
            p.step(configs[key][1][k])
        for key, p in (("a", a), ("b", b)):
            rows[key].append(p.outputs())
    assert np.array(rows["a"]).tolist() == solo["a"].tolist()
    assert np.array(rows["b"]).tolist() == solo["b"].tolist()

    # each instance reports to its own logger
    a.log.clear()
    b.log.clear()
    assert b.status("getInteger", [b.vr["theta1"]]) == ERROR
    assert b.log.messages and not a.log.messages
