"""Time that does not degrade with absolute time.

The FMUs keep their time as the experiment's start plus the exactly accumulated steps and
integrate (and sample, and draw noise) in the time since the start, so the same run at
start times 0, 1e6 and 1e9 s gives the same numbers bit for bit at the same relative times
(before: theta2 after 0.1 s was off by 3e-9 at 1e6 s, 2.9e-6 at 1e9 s, 1.5e-3 at 1e12 s).
A communication point is checked against the instance's time with a slack tied to the step
(a millionth of it plus a few ulps of t), no longer to |t|: a step from 1e6 + 0.9e-3 while
the instance is at 1e6 is refused, a master adding t += h at 1e9 (whose time drifts by
0.47 ms in 10 s) is accepted, and a step past the stopTime is refused. Exact equality is
between values the FMUs compute themselves (the same run at two start times).
"""

import numpy as np
import pytest
from fmi_raw import ERROR, OK, Plant, status_of
from rip import simulate

STARTS = (0.0, 1e6, 1e9)
H = 1e-3
# The rig's imperfections that depend on time or on the solver's steps: the noise grid,
# the encoders and the Coulomb friction (stiff near omega = 0).
REALISM = dict(noise_std_1=1e-3, noise_std_2=2e-3, noise_seed=7, noise_period=2.5e-3,
               encoder_counts=4096, tau_c1=2e-3, tau_c2=1e-4)
PLANT_CONFIGS = {"default": {}, "realism": REALISM}


def plant_run(start, master, params, steps):
    """Every Real value of the plant after each of `steps` steps of H from `start`;
    master 'product' passes t = start + n H, 'sum' accumulates t += H."""
    plant = Plant()
    plant.initialize(start_time=start, u=0.5, **params)
    names = plant.real_names()
    rows = []
    t = start
    for n in range(steps):
        if master == "product":
            t = start + n * H
        plant.fmu.doStep(t, H)
        t += H
        rows.append(plant.get(*names))
    return names, rows


@pytest.mark.parametrize("config", list(PLANT_CONFIGS))
@pytest.mark.parametrize("master", ["product", "sum"])
def test_the_plant_run_is_the_same_at_every_start_time(child, measured, config, master):
    names, at_zero = child(plant_run, 0.0, master, PLANT_CONFIGS[config], 1000)
    for start in STARTS[1:] + (1e12,):
        _, later = child(plant_run, start, master, PLANT_CONFIGS[config], 1000)
        theta2 = names.index("theta2")
        # the measured figure: theta2 after 0.1 s
        drift = abs(later[99][theta2] - at_zero[99][theta2])
        measured[f"absolute time: |theta2(0.1 s) at start {start:g} - at 0| ({config}, {master})"] = drift
        for n, (a, b) in enumerate(zip(at_zero, later)):
            differ = [name for name, x, y in zip(names, a, b) if x != y]
            assert not differ, f"start {start:g}, {master}, after {n + 1} steps: {differ} differ"


@pytest.mark.parametrize("config", list(PLANT_CONFIGS))
def test_the_plant_run_does_not_depend_on_how_the_master_computes_t(child, config):
    # t = start + n h and t += h differ by ulps at 1e9 (and drift apart): the FMU steps on
    # its own exact time, so both masters see the same run.
    names, product = child(plant_run, 1e9, "product", PLANT_CONFIGS[config], 1000)
    _, summed = child(plant_run, 1e9, "sum", PLANT_CONFIGS[config], 1000)
    assert product == summed


def closed_loop(ordering, start, **kw):
    """The closed loop through the project's master, 1 s at 1 ms from `start`."""
    run = simulate(ordering=ordering, start_time=start, stop_time=start + 1.0, step=H, **kw)
    return run


LOOPS = {
    "dlqr": dict(design="dlqr", q=(100, 20, 10, 1), r=1.0),
    "pole placement": dict(design="pole_placement", poles=(-2 + 1j, -2 - 1j, -5 + 3j, -5 - 3j)),
    # Ts = 5 ms over 1 ms steps: the sample grid counts in the time since the start
    "dlqr, Ts = 5 ms": dict(design="dlqr", controller_parameters={"sample_period": 5e-3}),
    "noisy plant": dict(design="dlqr", plant_parameters=REALISM),
}


@pytest.mark.parametrize("loop", list(LOOPS))
@pytest.mark.parametrize("ordering", ["gauss-seidel", "jacobi"])
def test_the_closed_loop_is_the_same_at_every_start_time(ordering, loop):
    at_zero = closed_loop(ordering, 0.0, **LOOPS[loop])
    for start in STARTS[1:]:
        later = closed_loop(ordering, start, **LOOPS[loop])
        for fmu in ("plant", "controller"):
            a, b = at_zero.outputs[fmu], later.outputs[fmu]
            # switch_time is an absolute time (the start before any switch)
            differ = [n for n in a.dtype.names if n != "switch_time" and not np.array_equal(a[n], b[n])]
            assert not differ, f"{ordering}, {loop}, start {start:g}: {fmu} outputs {differ} differ"
        assert not [line for line in later.log if "steps over the sample instant" in line], later.log


def refused_step(start, offset):
    """doStep(start + offset, H) right after initialization at `start`, then from `start`."""
    plant = Plant()
    plant.initialize(start_time=start)
    before = plant.fmu.serializeFMUstate(plant.fmu.getFMUstate())
    status = status_of(plant.fmu.doStep, start + offset, H)
    after = plant.fmu.serializeFMUstate(plant.fmu.getFMUstate())
    messages = [m[2] for m in plant.log.messages]
    retry = status_of(plant.fmu.doStep, start, H)
    return status, messages, before == after, retry


@pytest.mark.parametrize("start, offset", [(1e6, 0.9e-3), (1e6, -0.9e-3), (1e6, 1e-6), (1e9, 0.5e-3),
                                           (0.0, 0.9e-3)])
def test_a_communication_point_off_by_a_fraction_of_the_step_is_refused(child, start, offset):
    status, messages, unchanged, retry = child(refused_step, start, offset)
    assert status == ERROR, f"doStep({start:g} + {offset:g}, {H:g}) returned {status}"
    assert any("currentCommunicationPoint" in m and "not the current time" in m for m in messages), messages
    assert unchanged, "a refused step changed the instance"
    assert retry == OK, "the instance goes on from its own time"


def summing_master(start, seconds, stop_offset):
    """A master adding t += h from `start` over `seconds` at 1 ms, with stopTime = start +
    seconds + stop_offset: the statuses, its final t and one more step's status."""
    plant = Plant()
    plant.initialize(start_time=start, stop_time=start + seconds + stop_offset)
    t = start
    statuses = set()
    for _ in range(round(seconds / H)):
        statuses.add(status_of(plant.fmu.doStep, t, H))
        t += H
    past_stop = status_of(plant.fmu.doStep, t, H)
    messages = [m[2] for m in plant.log.messages]
    return statuses, t, past_stop, messages


@pytest.mark.parametrize("stop_offset", [0.0, 0.5e-3])
def test_a_master_adding_its_steps_at_1e9_is_accepted_and_the_stop_time_holds(child, stop_offset):
    statuses, t, past_stop, messages = child(summing_master, 1e9, 10.0, stop_offset)
    assert statuses == {OK}, messages
    # the case is real: the master's own time drifted by almost half a step from the exact
    # 1e9 + 10, beyond any slack that would refuse a wrong point
    assert abs(t - (1e9 + 10.0)) > 0.4e-3, t
    assert past_stop == ERROR, "a step that ends past the stopTime must be refused"
    assert any("stopTime" in m for m in messages), messages


def replay_after_restore(start):
    """500 steps, serialize, 500 more; deserialize and repeat the 500: both, and the status
    of a step from the end time after the restore."""
    plant = Plant()
    plant.initialize(start_time=start, **REALISM)
    names = plant.real_names()
    t = start
    for _ in range(500):
        plant.fmu.doStep(t, H)
        t += H
    saved, t_saved = plant.fmu.serializeFMUstate(plant.fmu.getFMUstate()), t
    first = []
    for _ in range(500):
        plant.fmu.doStep(t, H)
        t += H
        first.append(plant.get(*names))
    state = plant.fmu.deSerializeFMUstate(saved)
    plant.fmu.setFMUstate(state)
    stale = status_of(plant.fmu.doStep, t, H)
    t = t_saved
    second = []
    for _ in range(500):
        plant.fmu.doStep(t, H)
        t += H
        second.append(plant.get(*names))
    return first, second, stale


def test_a_restored_state_at_1e9_replays_the_run_bit_for_bit(child):
    first, second, stale = child(replay_after_restore, 1e9)
    assert stale == ERROR, "after the restore the instance is at the saved time, not the end"
    assert first == second
    _, at_zero, _ = child(replay_after_restore, 0.0)
    assert first == at_zero


def fmi3_plant_run(start, steps):
    """The FMI 3.0 plant from `start`, t += h: its Float64 outputs after each step."""
    import fmi3_support

    plant = fmi3_support.Fmi3(fmi3_support.PLANT_FMU3, "plant")
    try:
        plant.initialize({"u": 0.5}, start_time=start)
        names = plant.outputs()
        rows, t = [], start
        for _ in range(steps):
            plant.fmu.doStep(t, H)
            t += H
            rows.append(plant.read(names))
        return rows
    finally:
        plant.free()


def test_the_fmi3_plant_run_is_the_same_at_every_start_time():
    at_zero = fmi3_plant_run(0.0, 500)
    for start in STARTS[1:]:
        assert fmi3_plant_run(start, 500) == at_zero, f"start {start:g}"
