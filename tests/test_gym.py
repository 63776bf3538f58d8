"""The learning environment rip.gym: gymnasium's checker, the episode replayed from a seed, the
vector environment against single ones, the steps against fmpy driving the same FMU, the
observation, reward and termination as documented (docs/learning.md), the DLQR gain solving
the balance task, the randomization, the refusals, and the ARS example learning to balance."""

import math
import re
import subprocess
import sys
import warnings

import fmpy
import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from fmi_raw import extracted
from rip import gym as rip_gym
from rip import master, rigs

PLANT = master.PLANT_FMU


def random_actions(n, seed=0, shape=(1,)):
    return np.random.default_rng(seed).uniform(-8.0, 8.0, (n, *shape))


def episode(env, actions, seed):
    """Observations, rewards and flags of env from reset(seed) under the actions."""
    obs, info = env.reset(seed=seed)
    rows = [np.concatenate([obs, [0.0, 0.0, 0.0]])]
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(a)
        rows.append(np.concatenate([obs, [reward, terminated, truncated]]))
        if terminated or truncated:
            break
    return np.array(rows)


@pytest.mark.parametrize("task", [dict(), dict(task="swing_up", rig="qube-servo-2"),
                                  dict(rig="srv02-rotpen", velocities="true", randomize={"m2": 0.1})])
def test_gymnasiums_checker_passes(task):
    env = rip_gym.PendulumEnv(render_mode="rgb_array", **task)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # its advice on unbounded and unnormalized boxes
        check_env(env, skip_render_check=False)


def test_registered_with_gymnasium():
    env = gymnasium.make("rip/Pendulum-v0", task="balance", max_episode_steps=7)
    env.reset(seed=0)
    for _ in range(7):
        *_, truncated, _ = env.step(np.zeros(1))
    assert truncated
    envs = gymnasium.make_vec("rip/Pendulum-v0", num_envs=3, vectorization_mode="vector_entry_point")
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (3, 4)


def test_an_episode_replays_bit_for_bit_from_its_seed():
    task = dict(rig="qube-servo-2", randomize={"m2": 0.2, "Rm": (7.0, 9.0)}, plant={"noise_std_2": 2e-3})
    actions = random_actions(300)
    first = episode(rip_gym.PendulumEnv(**task), actions, seed=42)
    env = rip_gym.PendulumEnv(**task)
    np.testing.assert_array_equal(episode(env, actions, seed=42), first)
    episode(env, actions[::-1], seed=7)  # other episodes on the same (reset) instance in between
    episode(env, actions, seed=None)
    np.testing.assert_array_equal(episode(env, actions, seed=42), first)
    assert not np.array_equal(episode(env, actions, seed=43)[:, :4], first[:, :4])


@pytest.mark.parametrize("kind", [dict(), dict(velocities="true"), dict(task="swing_up", arm_limit=0.3, episode_time=0.5)],
                         ids=["balance", "true-velocities", "swing-up"])
def test_a_vector_environment_is_its_single_environments_bit_for_bit(kind):
    """Sub-environment i seeded with seed + i is PendulumEnv seeded with seed + i, on worker
    threads, through autoresets (which ignore that step's action and return reward 0): the
    vector step's native arithmetic is the single step's in Python floats."""
    n, task = 5, dict(randomize={"m2": 0.2}, plant={"noise_std_1": 1e-3}, control_period=0.005, **kind)
    envs = rip_gym.PendulumVectorEnv(n, threads=2, **task)
    singles = [rip_gym.PendulumEnv(**task) for _ in range(n)]
    obs, _ = envs.reset(seed=100)
    for i, env in enumerate(singles):
        np.testing.assert_array_equal(env.reset(seed=100 + i)[0], obs[i])
    actions = random_actions(400, shape=(n, 1))
    done, resets = np.zeros(n, dtype=bool), 0
    for a in actions:
        obs, reward, terminated, truncated, _ = envs.step(a)
        for i, env in enumerate(singles):
            if done[i]:
                expected = (env.reset()[0], 0.0, False, False)
                resets += 1
            else:
                expected = env.step(a[i])[:4]
            np.testing.assert_array_equal(obs[i], expected[0])
            assert (reward[i], terminated[i], truncated[i]) == expected[1:]
        done = terminated | truncated
    assert resets >= n  # every sub-environment went through episodes


def plant_by_fmpy(parameters, actions, steps, step):
    """The plant FMU driven by fmpy: the parameters, then each action held for `steps` steps."""
    unzipped, md = extracted(PLANT)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    types = {v.name: v.type for v in md.modelVariables}
    fmu = fmpy.fmi2.FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier)
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    for name, value in parameters.items():
        if types[name] == "Integer":
            fmu.setInteger([vr[name]], [int(value)])
        else:
            fmu.setReal([vr[name]], [float(value)])
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    names = ["theta1_meas", "theta2_meas", "theta1", "theta2", "omega1", "omega2"]
    rows, t = [fmu.getReal([vr[n] for n in names])], 0.0
    for u in actions:
        fmu.setReal([vr["u"]], [u])
        for _ in range(steps):
            fmu.doStep(t, step)
            t += step
        rows.append(fmu.getReal([vr[n] for n in names]))
    fmu.terminate()
    fmu.freeInstance()
    return np.array(rows)


def test_the_steps_are_the_fmus_driven_by_fmpy():
    """An independent master: the same FMU, the actions held (zero-order hold) over the control
    period in 1 ms steps, the encoder and its noise, give the environment's values exactly."""
    env = rip_gym.PendulumEnv(rig="qube-servo-2", control_period=0.01, plant={"noise_std_2": 1e-3})
    obs0, info = env.reset(seed=5)
    actions = [float(a) for a in random_actions(80, seed=1)[:, 0]]
    rows, states = [obs0], [None]
    for a in actions:
        obs, _, terminated, _, step_info = env.step([a])
        rows.append(obs)
        states.append(step_info["state"])
        if terminated:
            break
    reference = plant_by_fmpy(info["parameters"], np.clip(actions[:len(rows) - 1], -10, 10), 10, 1e-3)
    obs = np.array(rows)
    np.testing.assert_array_equal(obs[:, 0], reference[:, 0])
    np.testing.assert_array_equal(obs[:, 1], rip_gym.wrap(reference[:, 1]))
    # the velocity estimates: backward differences of the encoder angles over the period
    np.testing.assert_array_equal(obs[1:, 2], (reference[1:, 0] - reference[:-1, 0]) / 0.01)
    np.testing.assert_array_equal(obs[1:, 3], (reference[1:, 1] - reference[:-1, 1]) / 0.01)
    assert np.all(obs[0, 2:] == 0.0)
    true_state = np.array(states[1:])
    np.testing.assert_array_equal(true_state[:, [0, 2, 3]], reference[1:, [2, 4, 5]])
    np.testing.assert_array_equal(true_state[:, 1], rip_gym.wrap(reference[1:, 3]))
    # the QUBE's 2048-count encoders: every angle a whole number of counts
    counts = obs[:, :2] / (2 * np.pi / 2048)
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-6)


def test_reward_termination_and_action_limit_as_documented():
    task = rip_gym.Task(rig="qube-servo-2", velocities="true", fall_angle=0.3)
    env = rip_gym.PendulumEnv(**task.__dict__)
    assert env.action_space.high[0] == 10.0  # the QUBE's amplifier limit
    env.reset(seed=3)
    q, total = np.array(task.q), 0.0
    for a in random_actions(500, seed=2):
        obs, reward, terminated, truncated, info = env.step(a * 3)  # beyond the limit
        u = float(np.clip(a[0] * 3, -10, 10))
        assert info["u_applied"] == u
        x = info["state"]
        expected = task.control_period * (task.alive_bonus - (q @ x**2 + task.r * u**2))
        assert reward == pytest.approx(expected, rel=1e-12, abs=1e-15)
        total += reward
        if terminated:
            assert abs(x[1]) > 0.3 or abs(x[0]) > math.pi
            break
        assert abs(x[1]) <= 0.3 and abs(x[0]) <= math.pi
    assert terminated
    # truncation after episode_time
    env = rip_gym.PendulumEnv(episode_time=0.05)
    env.reset(seed=0)
    flags = [env.step(np.zeros(1))[3] for _ in range(5)]
    assert flags == [False] * 4 + [True]


@pytest.mark.parametrize("rig", ["paper", "qube-servo-2", "srv02-rotpen"])
def test_the_dlqr_gain_of_the_reward_solves_the_balance_task(rig):
    """The DLQR gain of the reward's weights, as the policy u = -K obs, balances every episode
    from the task's initial angles; a wrong sign, the observation in another order, or the angles
    in degrees instead of radians do not."""
    gain = rip_gym.dlqr_gain(rig=rig)
    env = rip_gym.PendulumEnv(rig=rig)
    best = env.spec_task.alive_bonus * 5.0
    for seed in range(3):
        value, terminated = rip_gym.episode_return(env, gain, seed=seed)
        assert not terminated and 0.95 * best < value <= best
    edge = (0.0, env.spec_task.initial_angle, 0.0, 0.0)
    assert not rip_gym.episode_return(env, gain, x0=edge)[1]
    for wrong in (-gain, gain[[1, 0, 3, 2]], gain * np.array([1, math.pi / 180, 1, math.pi / 180])):
        assert rip_gym.episode_return(env, wrong, x0=edge)[1], wrong


def test_domain_randomization_draws_each_episode_within_its_range():
    env = rip_gym.PendulumEnv(rig="qube-servo-2", randomize={"m2": 0.25, "b1": (0.0, 0.003)})
    nominal = rigs.RIGS["qube-servo-2"].physical["m2"]
    drawn = [env.reset(seed=None if k else 9)[1]["parameters"] for k in range(40)]
    m2 = np.array([p["m2"] for p in drawn])
    b1 = np.array([p["b1"] for p in drawn])
    assert np.all((0.75 * nominal <= m2) & (m2 <= 1.25 * nominal)) and m2.std() > 0.05 * nominal
    assert np.all((0.0 <= b1) & (b1 <= 0.003)) and len(set(b1)) == 40
    assert len({p["noise_seed"] for p in drawn}) == 40
    assert all(p["Rm"] == 8.4 for p in drawn)  # what is not randomized stays the rig's


def test_a_swing_up_episode_starts_hanging():
    env = rip_gym.PendulumEnv(task="swing_up", initial_angle=0.05, velocities="true")
    obs, info = env.reset(seed=1)
    assert abs(abs(obs[1]) - math.pi) <= 0.05
    for _ in range(200):  # hanging is no fall
        _, _, terminated, _, _ = env.step(np.zeros(1))
        assert not terminated
    for _ in range(500):  # the arm driven round ends the episode at arm_limit
        _, _, terminated, _, info = env.step(np.array([6.0]))
        if terminated:
            break
    assert terminated and abs(info["state"][0]) > math.pi


def test_infinite_limits_end_an_episode_only_by_truncation():
    """fall_angle = arm_limit = inf: the pendulum falls past the default fall_angle, and only
    episode_time ends the episode."""
    env = rip_gym.PendulumEnv(fall_angle=math.inf, arm_limit=math.inf, episode_time=0.5)
    env.reset(seed=1)
    for step in range(1, 51):
        _, reward, terminated, truncated, info = env.step(np.array([6.0]))
        assert not terminated and np.isfinite(reward)
        if truncated:
            break
    assert truncated and step == 50  # 0.5 s of 10 ms control periods
    assert abs(info["state"][1]) > 0.5  # beyond the default fall_angle


@pytest.mark.parametrize("task, message", [
    (dict(task="walk"), "task 'walk'"),
    (dict(velocities="filtered"), "velocities 'filtered'"),
    (dict(control_period=0.0025), "whole multiple of physics_step"),
    (dict(control_period=-1.0), "control_period = -1.0"),
    (dict(control_period=float("inf")), "control_period = inf: must be a positive finite number"),
    (dict(alive_bonus=float("nan")), "alive_bonus = nan: must be a positive finite number"),
    (dict(fall_angle=0.0), "fall_angle = 0.0: must be a positive number of rad"),
    (dict(episode_time=float("inf")), "episode_time = inf: must be a finite time"),
    (dict(u_max=float("inf")), "u_max = inf"),
    (dict(q=(1, 2, 3)), "four weights"),
    (dict(randomize={"mass": 0.1}), "randomize mass: not a physical Real parameter"),
    (dict(randomize={"theta2_0": 0.1}), "randomize theta2_0"),
    (dict(randomize={"m2": 1.5}), "relative half-width"),
    (dict(randomize={"m2": (0.03, 0.01)}), "low <= high"),
    (dict(plant={"theta2_0": 0.2}), "set by the environment"),
    (dict(rig="qube"), "not a preset"),
    (dict(plant={"mass2": 0.03}), "parameter mass2: .* has no such variable"),
])
def test_bad_arguments_are_refused_naming_the_argument(task, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(")):
        rip_gym.PendulumEnv(**task)


@pytest.mark.parametrize("kw, message", [
    (dict(num_envs=0), "num_envs = 0: must be a whole number >= 1"),
    (dict(num_envs=2.5), "num_envs = 2.5: must be a whole number >= 1"),
    (dict(num_envs=True), "num_envs = True: must be a whole number >= 1"),
    (dict(num_envs=2, threads=0), "threads = 0: must be a whole number >= 1 (None: one per core)"),
    (dict(num_envs=2, threads=1.5), "threads = 1.5: must be a whole number >= 1"),
])
def test_a_vector_environment_refuses_a_bad_size_or_thread_count(kw, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        rip_gym.PendulumVectorEnv(**kw)


def test_a_numpy_whole_number_sizes_a_vector_environment():
    envs = rip_gym.PendulumVectorEnv(np.int64(3), threads=np.int64(2))
    observations, _ = envs.reset(seed=0)
    assert envs.num_envs == 3 and observations.shape == (3, 4)


@pytest.mark.parametrize("x0", [(0.0, 0.1), (0.0, float("nan"), 0.0, 0.0)])
def test_a_bad_initial_state_is_refused(x0):
    with pytest.raises(ValueError, match="x0 = .*: must be four finite numbers"):
        rip_gym.PendulumEnv().reset(options={"x0": x0})


def test_an_action_that_is_not_a_number_is_refused():
    import rip_cosim

    env = rip_gym.PendulumEnv()
    env.reset(seed=0)
    with pytest.raises(rip_cosim.CosimError, match="input u of instance 0 is NaN"):
        env.step(np.array([np.nan]))


@pytest.mark.parametrize("action", [[1.0, 2.0], "one volt", [[1.0, 2.0]]])
def test_an_action_of_the_wrong_shape_is_refused_naming_the_shape(action):
    env = rip_gym.PendulumEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action .*: must be 1 motor voltage in V, an array of shape \(1,\)"):
        env.step(action)
    vector = rip_gym.PendulumVectorEnv(num_envs=3)
    vector.reset(seed=0)
    with pytest.raises(ValueError, match=r"must be 3 motor voltages in V, an array of shape \(3,\)"):
        vector.step(np.zeros(2))


def test_render_draws_the_pendulum():
    env = rip_gym.PendulumEnv(render_mode="rgb_array")
    env.reset(seed=0, options={"x0": (0.0, 0.0, 0.0, 0.0)})
    upright = env.render()
    env.reset(options={"x0": (0.0, 1.5, 0.0, 0.0)})
    tilted = env.render()
    assert upright.shape == tilted.shape and upright.shape[2] == 3 and upright.dtype == np.uint8
    assert (upright != tilted).any(axis=2).mean() > 0.002


def test_the_ars_example_learns_to_balance():
    out = subprocess.run([sys.executable, "-m", "rip.learn", "--iterations", "200"], capture_output=True,
                         text=True, timeout=600, cwd=master.ROOT / "scripts")
    assert out.returncode == 0, out.stdout + out.stderr
    assert "balances from theta2 = 0.1 rad" in out.stdout
    assert "learned gain K = [" in out.stdout and "DLQR gain    K = [" in out.stdout


@pytest.mark.parametrize("argv, message", [(["--control-period", "0.0025"], "whole multiple of physics_step"),
                                           (["--control-period", "inf"], "control_period = inf: must be a positive "
                                                                         "finite number"),
                                           (["--rig", "qube"], "not a preset"),
                                           (["--iterations", "0"], "at least 1")])
def test_the_ars_example_refuses_bad_options(argv, message, capsys):
    from rip import learn

    with pytest.raises(SystemExit) as e:
        learn.main(argv)
    assert e.value.code == 2 and message in capsys.readouterr().err
