"""Steps per second of the learning environment (rip.gym), single and vector, side by side with
a plain Python model of the same plant integrated by forward Euler, in one run:

    python -m rip.gym_bench [--envs 256] [--seconds 2]

Physics at 1 kHz (the FMU's communication step; its solver is adaptive within a step; the
Euler models take one Euler step per millisecond) at two control periods: 1 ms (one physics
step per environment step) and 10 ms (ten). Actions are uniform random voltages within the
rig's limit, drawn before the clock starts; finished episodes reset (the vector environment's
next-step autoreset) and count. Wall-clock time; the vector environment runs on every core.
Prints the figures and the targets (>= 1,000,000 vector steps per second, >= 50,000 for a
single environment, at 1 ms); nothing is asserted.
"""

import argparse
import math
import os
import time

import numpy as np

from . import gym as rip_gym
from . import rigs
from .bench import plant_rhs


class EulerPendulum:
    """What the peers' simulators are: the nonlinear plant (rip.bench.plant_rhs) by forward
    Euler, the same observation, reward and termination as rip.gym's balance task, on numpy
    rows (n plants) or on floats (one plant)."""

    def __init__(self, n, control_period, physics_step=1e-3, task=None):
        self.task = task or rip_gym.Task()
        self.p = dict(rigs.RIGS["paper"].physical)
        self.f = plant_rhs(self.p)
        self.f_scalar = plant_rhs(self.p, sin=math.sin, cos=math.cos)
        self.n, self.h = n, physics_step
        self.steps = int(round(control_period / physics_step))
        self.rng = np.random.default_rng(0)
        self.x = np.zeros((n, 4))
        self.reset(np.arange(n))

    def reset(self, indices):
        self.x[indices] = 0.0
        self.x[indices, 1] = self.rng.uniform(-0.1, 0.1, len(indices))

    def step(self, u):
        q, t = self.task.q, self.task
        x = self.x.T.copy()
        for _ in range(self.steps):
            x = x + self.h * np.array(self.f(0.0, x, u))
        self.x = x.T
        theta2 = rip_gym.wrap(x[1])
        cost = q[0] * x[0] * x[0] + q[1] * theta2 * theta2 + q[2] * x[2] * x[2] + q[3] * x[3] * x[3] + t.r * u * u
        reward = t.control_period * (t.alive_bonus - cost)
        done = (np.abs(theta2) > t.fall_angle) | (np.abs(x[0]) > t.arm_limit)
        if done.any():
            self.reset(np.flatnonzero(done))
        return np.column_stack([x[0], theta2, x[2], x[3]]), reward, done

    def step_one(self, u):
        """The same on floats (math's sin and cos): one plant without numpy's overhead."""
        q, t, f, h = self.task.q, self.task, self.f_scalar, self.h
        theta1, theta2, omega1, omega2 = (float(v) for v in self.x[0])
        for _ in range(self.steps):
            _, _, a1, a2 = f(0.0, (theta1, theta2, omega1, omega2), u)
            theta1, theta2, omega1, omega2 = theta1 + h * omega1, theta2 + h * omega2, omega1 + h * a1, omega2 + h * a2
        wrapped = (theta2 + math.pi) % (2 * math.pi) - math.pi
        cost = q[0] * theta1 * theta1 + q[1] * wrapped * wrapped + q[2] * omega1 * omega1 + q[3] * omega2 * omega2 \
            + t.r * u * u
        reward = t.control_period * (t.alive_bonus - cost)
        done = abs(wrapped) > t.fall_angle or abs(theta1) > t.arm_limit
        self.x[0] = theta1, theta2, omega1, omega2
        if done:
            self.reset([0])
        return np.array([theta1, wrapped, omega1, omega2]), reward, done


def rate(step, actions, seconds):
    """Steps per second of `step` over the actions (repeated until `seconds` have passed)."""
    count, start = 0, time.perf_counter()
    while True:
        for a in actions:
            step(a)
        count += len(actions)
        elapsed = time.perf_counter() - start
        if elapsed >= seconds:
            return count / elapsed


def single_env(control_period, actions, seconds):
    env = rip_gym.PendulumEnv(control_period=control_period)
    env.reset(seed=0)

    def step(a):
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()

    return rate(step, actions, seconds)


def euler_gap(control_period, seconds):
    """Largest |theta2| difference between the two models under one policy from one state."""
    gain = rip_gym.dlqr_gain(control_period=control_period)
    env = rip_gym.PendulumEnv(control_period=control_period, velocities="true")
    obs, _ = env.reset(options={"x0": (0.0, 0.1, 0.0, 0.0)})
    euler = EulerPendulum(1, control_period)
    euler.x[0] = 0.0, 0.1, 0.0, 0.0
    euler_obs, gap = obs.copy(), 0.0
    for _ in range(int(round(seconds / control_period))):
        obs, *_ = env.step([-gain @ obs])
        euler_obs, _, _ = euler.step_one(float(-gain @ euler_obs))
        gap = max(gap, abs(obs[1] - euler_obs[1]))
    return gap


def vector_env(num_envs, control_period):
    envs = rip_gym.PendulumVectorEnv(num_envs, control_period=control_period)
    envs.reset(seed=0)
    return envs


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m rip.gym_bench", description=__doc__.split("\n\n")[0])
    parser.add_argument("--envs", type=int, default=256, help="sub-environments of the vector figures (default 256)")
    parser.add_argument("--seconds", type=float, default=2.0, help="wall seconds per figure (default 2)")
    args = parser.parse_args(argv)
    if args.envs < 1:
        parser.error(f"--envs {args.envs}: a vector environment has at least 1 sub-environment")
    if not (math.isfinite(args.seconds) and args.seconds > 0):
        parser.error(f"--seconds {args.seconds}: must be a finite number of seconds > 0 (each figure runs that long)")
    rng = np.random.default_rng(1)
    u_max = rip_gym.DEFAULT_U_MAX
    single_actions = rng.uniform(-u_max, u_max, (1000, 1))
    vector_actions = rng.uniform(-u_max, u_max, (100, args.envs, 1))
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    print(f"rip.gym balance, paper rig, physics 1 kHz; wall clock, {args.seconds} s per figure; {cores} cores; "
          f"vector: {args.envs} sub-environments")
    print(f"{'':46s} {'control 1 ms':>14s} {'control 10 ms':>14s}   (environment steps per second)")
    results = {}
    for label, measure in (
        ("PendulumEnv (the plant FMU, native)", lambda cp: single_env(cp, single_actions, args.seconds)),
        ("Python Euler model, one plant (floats)", lambda cp: rate(
            EulerPendulum(1, cp).step_one, [float(a) for a in single_actions[:, 0]], args.seconds)),
        (f"PendulumVectorEnv x {args.envs} (native, threads)", lambda cp: args.envs * rate(
            vector_env(args.envs, cp).step, vector_actions,
            args.seconds)),
        (f"Python Euler model x {args.envs} (numpy)", lambda cp: args.envs * rate(
            EulerPendulum(args.envs, cp).step, vector_actions[:, :, 0], args.seconds)),
    ):
        results[label] = [measure(cp) for cp in (1e-3, 1e-2)]
        print(f"{label:46s} {results[label][0]:14,.0f} {results[label][1]:14,.0f}")
    single, vector = (v[0] for k, v in results.items() if "native" in k)
    print(f"accuracy: the Euler model against the FMU, the same DLQR policy from theta2 = 0.1 rad for 2 s at "
          f"10 ms control: max |theta2 difference| {euler_gap(0.01, 2.0):.2e} rad")
    print("targets at 1 ms control:")
    print(f"  vector >= 1,000,000 steps/s: {vector:12,.0f}  {'met' if vector >= 1e6 else 'MISSED'}")
    print(f"  single >= 50,000 steps/s:    {single:12,.0f}  {'met' if single >= 5e4 else 'MISSED'}")


if __name__ == "__main__":
    main()
