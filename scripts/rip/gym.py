"""Gymnasium environments of the rotary inverted pendulum: the plant FMU on the native engine.

    import rip.gym
    env = rip.gym.PendulumEnv(task="balance", rig="qube-servo-2")
    obs, info = env.reset(seed=1)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

    envs = rip.gym.PendulumVectorEnv(256, task="swing_up", randomize={"m2": 0.1, "Rm": 0.2})

Both are registered with gymnasium as "rip/Pendulum-v0" (gymnasium.make and make_vec). Each
sub-environment is an instance of RotaryInvertedPendulum.fmu; a vector environment steps all
of them in one native call, on worker threads (rip_cosim.Plants). docs/learning.md gives the
observation, the action, the reward, the termination and the randomization in full.
"""

import math
import struct
from dataclasses import dataclass

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import rigs
from .engine import whole
from .master import PLANT_FMU, STATE

TASKS = ("balance", "swing_up")
VELOCITIES = ("estimated", "true")
INITIAL = ("theta1_0", "theta2_0", "omega1_0", "omega2_0")
MEASURED = ("theta1_meas", "theta2_meas")
DEFAULT_U_MAX = 6.0  # V, on a rig without an amplifier limit (the paper's)
EPISODE_TIME = {"balance": 5.0, "swing_up": 10.0}


def wrap(angle):
    """An angle in [-pi, pi)."""
    wrapped = np.asarray(angle) + np.pi
    np.remainder(wrapped, 2 * np.pi, out=wrapped)
    wrapped -= np.pi
    return wrapped


@dataclass(frozen=True)
class Task:
    """Everything an episode is made of; PendulumEnv's and PendulumVectorEnv's arguments."""

    task: str = "balance"
    rig: object = "paper"  # a preset name of rip.rigs, a Rig, or a .ssv parameter set
    control_period: float = 0.01  # s; the action is held (zero-order hold) over it
    physics_step: float = 1e-3  # s; the FMU's communication step (its solver is adaptive within)
    episode_time: float = None  # s; None: 5 s to balance, 10 s to swing up
    u_max: float = None  # V; None: the rig's amplifier limit, or 6 V where it has none
    velocities: str = "estimated"  # or "true": the FMU's omega1, omega2
    # The reward's weights of theta1, theta2, omega1, omega2 and u: the controller FMU's LQR
    # defaults (100, 20, 10, 1; 1) over 100, so their DLQR gain is the controller's default one.
    q: tuple = (1.0, 0.2, 0.1, 0.01)
    r: float = 0.01
    alive_bonus: float = 10.0  # reward per second before termination
    initial_angle: float = 0.1  # rad; balance: theta2_0 uniform in +-initial_angle; swing-up: pi +- it
    fall_angle: float = 0.5  # rad; balance terminates beyond |theta2| > fall_angle
    arm_limit: float = math.pi  # rad; both tasks terminate beyond |theta1| > arm_limit
    randomize: dict = None  # {plant parameter: relative half-width w or (low, high)}
    plant: dict = None  # plant parameters over the rig's (noise_std_1, tau_c1, ...)

    def checked(self):
        if self.task not in TASKS:
            raise ValueError(f"task {self.task!r}: must be one of {', '.join(TASKS)}")
        if self.velocities not in VELOCITIES:
            raise ValueError(f"velocities {self.velocities!r}: must be one of {', '.join(VELOCITIES)}")
        for name in ("control_period", "physics_step", "alive_bonus", "r"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and value > 0 and math.isfinite(value)):
                raise ValueError(f"{name} = {value!r}: must be a positive finite number")
        for name in ("fall_angle", "arm_limit"):  # inf: no such termination
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and value > 0):
                raise ValueError(f"{name} = {value!r}: must be a positive number of rad (inf: no limit)")
        steps = self.control_period / self.physics_step
        if abs(steps - round(steps)) > 1e-9 * steps or round(steps) < 1:
            raise ValueError(f"control_period = {self.control_period} s: must be a whole multiple of "
                             f"physics_step = {self.physics_step} s")
        if self.episode_time is not None and not (math.isfinite(self.episode_time)
                                                  and self.episode_time >= self.control_period):
            raise ValueError(f"episode_time = {self.episode_time!r}: must be a finite time of at least one "
                             "control period")
        if self.u_max is not None and not (self.u_max > 0 and math.isfinite(self.u_max)):
            raise ValueError(f"u_max = {self.u_max!r}: must be a positive finite voltage")
        if len(self.q) != 4 or not all(w >= 0 and math.isfinite(w) for w in self.q):
            raise ValueError(f"q = {self.q!r}: must be four weights >= 0")
        if not 0 <= self.initial_angle < math.pi:
            raise ValueError(f"initial_angle = {self.initial_angle!r}: must be in [0, pi)")
        return self


def _voltages(actions, n):
    """The actions as n motor voltages; a ValueError naming the shape if they are not."""
    try:
        return np.asarray(actions, dtype=float).reshape(n)
    except (TypeError, ValueError):
        raise ValueError(f"action {actions!r}: must be {n} motor voltage{'s' if n > 1 else ''} in V, "
                         f"an array of shape ({n},)") from None


class _Plants:
    """The episodes of n plants: the native instances, the rig's parameters, each sub-environment's
    random generator, and the observation, reward and termination of a step (vectorized)."""

    def __init__(self, n, task, plant_fmu, threads):
        import rip_cosim

        self.task = task.checked()
        plant_values, _ = rigs.parameters(task.rig)
        self.parameters = {**plant_values, **(task.plant or {})}
        for name in INITIAL + ("noise_seed",):
            if name in self.parameters:
                raise ValueError(f"plant parameter {name}: set by the environment at each reset (use "
                                 "reset(options={'x0': ...}) for the initial state)")
        rig_limit = self.parameters.get("u_sat", math.inf)
        self.u_max = task.u_max if task.u_max is not None else (rig_limit if math.isfinite(rig_limit)
                                                                else DEFAULT_U_MAX)
        self.randomize = {}
        defaults = _real_parameters(plant_fmu) if task.randomize else {}
        for name, spread in (task.randomize or {}).items():
            nominal = self.parameters.get(name, defaults.get(name))
            if name in INITIAL or nominal is None:
                raise ValueError(f"randomize {name}: not a physical Real parameter of the plant (those are "
                                 f"{', '.join(n for n in defaults if n not in INITIAL)})")
            if isinstance(spread, (tuple, list)):
                low, high = (float(v) for v in spread)
            else:
                if not 0 <= spread < 1:
                    raise ValueError(f"randomize {name} = {spread!r}: a relative half-width must be in [0, 1)")
                low, high = nominal * (1 - spread), nominal * (1 + spread)
            if not (math.isfinite(low) and math.isfinite(high) and low <= high):
                raise ValueError(f"randomize {name} = {spread!r}: needs low <= high, both finite")
            self.randomize[name] = (min(low, high), max(low, high))
        self.names = list(dict.fromkeys([*self.parameters, *self.randomize, *INITIAL, "noise_seed"]))
        column = {name: k for k, name in enumerate(self.names)}
        self.base_row = np.array([float(self.parameters.get(name, 0.0)) for name in self.names])
        self.random_columns = [column[name] for name in self.randomize]
        self.lows = np.array([low for low, _ in self.randomize.values()])
        self.highs = np.array([high for _, high in self.randomize.values()])
        self.initial_columns = [column[name] for name in INITIAL]
        self.seed_column = column["noise_seed"]
        self.n = n
        self.steps = int(round(task.control_period / task.physics_step))
        self.max_steps = int(round((task.episode_time or EPISODE_TIME[task.task]) / task.control_period))
        try:
            self.native = rip_cosim.Plants(str(plant_fmu), n, ["u"], list(MEASURED + STATE + ("u_applied",)),
                                           self.names, task.physics_step, self.steps, threads)
        except rip_cosim.CosimError as e:  # a plant parameter the FMU does not have: named in the message
            raise ValueError(f"plant: {e}") from None
        self.rngs = [np.random.default_rng() for _ in range(n)]
        self.rows = np.tile(self.base_row, (n, 1))  # each plant's parameters in its episode
        self.previous = np.zeros((n, 2))  # measured angles at the last step (velocity estimates)
        self.elapsed = np.zeros(n, dtype=np.int64)
        # |theta1| and |theta2| beyond these end an episode (swing-up: the arm's limit only)
        self.limits = (task.arm_limit, task.fall_angle if task.task == "balance" else math.inf)
        self.kernel = rip_cosim.pendulum_step
        self.task_arguments = (tuple(float(w) for w in task.q), float(task.r), float(task.control_period),
                               float(task.alive_bonus), self.limits, task.velocities == "true")

    def seed(self, i, seed):
        self.rngs[i] = np.random.default_rng(seed)

    def episode_parameters(self, i):
        """{name: value} of plant i's episode (whole numbers as int)."""
        return {name: int(v) if name in ("noise_seed", "encoder_counts") else float(v)
                for name, v in zip(self.names, self.rows[i])}

    def reset(self, indices, x0=None):
        """Start the episodes of the plants `indices`, each drawing from its own generator: the
        randomized parameters, the initial angle (unless x0 is given) and the noise seed."""
        if x0 is not None and not (len(x0) == 4 and all(math.isfinite(float(v)) for v in x0)):
            raise ValueError(f"x0 = {x0!r}: must be four finite numbers (theta1, theta2, omega1, omega2)")
        rows = self.episode_rows(indices, x0)
        raw, _ = self.native.reset(list(indices), rows.tobytes())
        raw = np.frombuffer(raw).reshape(len(indices), -1)
        return self.started(indices, rows, raw)

    def episode_rows(self, indices, x0=None):
        """The parameter rows of new episodes of the plants `indices`, drawn from their generators."""
        rows = np.tile(self.base_row, (len(indices), 1))
        up = 0.0 if self.task.task == "balance" else math.pi
        spread = self.task.initial_angle
        theta2_column = self.initial_columns[1]
        for k, i in enumerate(indices):
            rng = self.rngs[i]
            if self.random_columns:
                rows[k, self.random_columns] = rng.uniform(self.lows, self.highs)
            if x0 is None:  # the other initial values are the base row's zeros
                rows[k, theta2_column] = up + rng.uniform(-spread, spread)
            else:
                rows[k, self.initial_columns] = [float(v) for v in x0]
            rows[k, self.seed_column] = rng.integers(0, 2**31 - 1)
        return rows

    def started(self, indices, rows, raw):
        """The first observations of the episodes `indices` begun with `rows`, read as `raw`."""
        self.rows[indices] = rows
        self.previous[indices] = raw[:, :2]
        self.elapsed[indices] = 0
        return self.observe(raw, self.previous[indices], first=True)

    def observe(self, raw, previous, first=False):
        obs = np.empty((len(raw), 4))
        obs[:, 0] = raw[:, 0]
        obs[:, 1] = wrap(raw[:, 1])
        if self.task.velocities == "true":
            obs[:, 2:] = raw[:, 4:6]
        elif first:
            obs[:, 2:] = 0.0
        else:
            velocities = obs[:, 2:]
            np.subtract(raw[:, :2], previous, out=velocities)
            velocities /= self.task.control_period
        return obs

    # The step of n plants (the observation, reward and termination of every plant in one
    # native call: in numpy they take some forty calls of a microsecond each) and of one
    # (Python floats, at a fraction of numpy's overhead on one value): the same operations in
    # the same order, so that both give the same bits.
    #
    # The plants `restart` begin new episodes in the same native call instead of stepping (their
    # actions are ignored): their observation is the reset's, their reward 0, not terminated.
    def step(self, actions, restart=()):
        u = np.minimum(np.maximum(_voltages(actions, self.n), -self.u_max), self.u_max)
        u_bytes = u.tobytes()
        rows = self.episode_rows(restart) if len(restart) else None
        raw, log = self.native.step(u_bytes, [int(i) for i in restart], None if rows is None else rows.tobytes())
        obs, reward, terminated, state = self.kernel(raw, self.previous.tobytes(), u_bytes, *self.task_arguments)
        raw = np.frombuffer(raw).reshape(self.n, -1)
        obs, reward = np.frombuffer(obs).reshape(self.n, 4), np.frombuffer(reward)
        terminated = np.frombuffer(terminated, dtype=bool)
        self.previous = raw[:, :2].copy()
        self.elapsed += 1
        if len(restart):  # (the kernel's bytes are read-only)
            obs, reward, terminated = obs.copy(), reward.copy(), terminated.copy()
            obs[restart] = self.started(restart, rows, raw[restart])
            reward[restart], terminated[restart] = 0.0, False
        truncated = self.elapsed >= self.max_steps
        truncated &= ~terminated
        return obs, reward, terminated, truncated, np.frombuffer(state).reshape(self.n, 4), raw[:, 6].copy(), log

    def step_one(self, action):
        task, q = self.task, self.task.q
        u = min(max(float(_voltages(action, 1)[0]), -self.u_max), self.u_max)
        raw, log = self.native.step(_ONE.pack(u))
        meas1, meas2, theta1, theta2, omega1, omega2, applied = _OBSERVED.unpack(raw)
        if task.velocities == "true":
            v1, v2 = omega1, omega2
        else:
            v1 = (meas1 - self.previous[0, 0]) / task.control_period
            v2 = (meas2 - self.previous[0, 1]) / task.control_period
        self.previous[0] = meas1, meas2
        self.elapsed[0] += 1
        theta2 = (theta2 + math.pi) % (2 * math.pi) - math.pi
        obs = np.array([meas1, (meas2 + math.pi) % (2 * math.pi) - math.pi, v1, v2])
        cost = q[0] * (theta1 * theta1) + q[1] * (theta2 * theta2) + q[2] * (omega1 * omega1) \
            + q[3] * (omega2 * omega2) + task.r * (u * u)
        reward = task.control_period * (task.alive_bonus - cost)
        terminated = abs(theta1) > self.limits[0] or abs(theta2) > self.limits[1]
        truncated = bool(self.elapsed[0] >= self.max_steps) and not terminated
        return obs, reward, terminated, truncated, np.array([theta1, theta2, omega1, omega2]), applied, log


_ONE = struct.Struct("d")
_OBSERVED = struct.Struct(f"{len(MEASURED) + len(STATE) + 1}d")


def _real_parameters(plant_fmu):
    """The Real parameters of the plant FMU with their start values."""
    import fmpy

    md = fmpy.read_model_description(str(plant_fmu))
    return {v.name: float(v.start) for v in md.modelVariables
            if v.causality == "parameter" and v.type == "Real" and v.start is not None}


def _spaces(u_max):
    high = np.array([np.inf, np.pi, np.inf, np.inf])
    observation = spaces.Box(-high, high, dtype=np.float64)
    action = spaces.Box(-u_max, u_max, shape=(1,), dtype=np.float64)
    return observation, action


class PendulumEnv(gymnasium.Env):
    """One rotary inverted pendulum. Observation [theta1, theta2, omega1, omega2] (rad, rad/s:
    the encoders' angles, theta2 wrapped to [-pi, pi) with 0 upright, and the velocities estimated
    from them or the true ones), action [u] (V, clipped to +-u_max); the arguments are Task's."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 25}

    def __init__(self, render_mode=None, plant_fmu=PLANT_FMU, **task):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode {render_mode!r}: the environment renders 'rgb_array' only")
        self.spec_task = Task(**task)
        self.plants = _Plants(1, self.spec_task, plant_fmu, threads=1)
        self.observation_space, self.action_space = _spaces(self.plants.u_max)
        self.render_mode = render_mode
        self.metadata = dict(self.metadata, render_fps=1.0 / self.spec_task.control_period)
        self._scene = None
        self._shown = None

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        if seed is not None:
            self.plants.seed(0, seed)
        obs = self.plants.reset([0], x0=(options or {}).get("x0"))
        self._shown = (0.0, obs[0])
        return obs[0], {"parameters": self.plants.episode_parameters(0)}

    def step(self, action):
        obs, reward, terminated, truncated, state, applied, log = self.plants.step_one(action)
        time = self.plants.elapsed[0] * self.spec_task.control_period
        self._shown = (time, obs)
        info = {"time": time, "state": state, "u_applied": applied}
        if log:
            info["fmu_log"] = log
        return obs, reward, terminated, truncated, info

    def render(self):
        if self.render_mode is None:
            gymnasium.logger.warn("render() without render_mode: make the environment with render_mode='rgb_array'")
            return None
        from .scene import Scene

        if self._scene is None:
            p = self.plants.episode_parameters(0)
            self._scene = Scene(l1=p.get("l1", 0.16), l2=2 * p.get("c2", 0.08),
                                frame_period=self.spec_task.control_period)
        time, obs = self._shown if self._shown is not None else (0.0, np.zeros(4))
        self._scene.draw(obs[0], obs[1], f"t = {time:.2f} s   {self.spec_task.task}")
        return self._scene.rgb()


class PendulumVectorEnv(VectorEnv):
    """n rotary inverted pendulums stepped in one native call on `threads` worker threads (all
    cores by default); sub-environment i seeded with seed + i replays PendulumEnv seeded with
    seed + i bit for bit. A finished sub-environment resets at the next step (gymnasium's
    next-step autoreset: that step ignores its action and returns the reset observation, reward
    0, not terminated)."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs, plant_fmu=PLANT_FMU, threads=None, **task):
        import os

        num_envs, threads = whole("num_envs", num_envs), whole("threads", threads, none="one per core")
        if threads is None:
            threads = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
        self.num_envs = num_envs
        self.spec_task = Task(**task)
        self.plants = _Plants(num_envs, self.spec_task, plant_fmu, threads)
        self.single_observation_space, self.single_action_space = _spaces(self.plants.u_max)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._obs = np.zeros((num_envs, 4))
        self._done = np.zeros(num_envs, dtype=bool)

    def reset(self, *, seed=None, options=None):
        if seed is not None:
            seeds = [seed + i for i in range(self.num_envs)] if isinstance(seed, (int, np.integer)) \
                else [int(s) for s in seed]
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed: {len(seeds)} seeds for {self.num_envs} sub-environments")
            self._np_random, _ = gymnasium.utils.seeding.np_random(seeds[0])
            for i, s in enumerate(seeds):
                self.plants.seed(i, s)
        self._obs = self.plants.reset(list(range(self.num_envs)), x0=(options or {}).get("x0"))
        self._done[:] = False
        return self._obs.copy(), {}

    def step(self, actions):
        obs, reward, terminated, truncated, state, applied, log = self.plants.step(
            actions, restart=np.flatnonzero(self._done))
        self._done = terminated | truncated
        self._obs = obs
        infos = {"state": state, "_state": np.ones(self.num_envs, dtype=bool)}
        if log:
            infos["fmu_log"] = log
        return obs, reward, terminated, truncated, infos


gymnasium.register(id="rip/Pendulum-v0", entry_point=PendulumEnv,
                   vector_entry_point=PendulumVectorEnv)


def dlqr_gain(**task):
    """The DLQR gain of the task's reward weights (Q = diag(q), R = r) at its control period,
    designed by the controller FMU on the rig's nominal model: u = -K x is the policy the reward
    is the cost of (without the alive bonus)."""
    from .master import simulate

    t = Task(**task).checked()
    period = t.control_period
    run = simulate(design="dlqr", q=t.q, r=t.r, rig=t.rig, controller_parameters={"sample_period": period},
                   stop_time=period, step=period, engine="native")
    return np.asarray(run.gains, dtype=float)


def episode_return(env, gain, seed=None, x0=None, offset=0.0):
    """(return, terminated) of one episode of env under the linear policy u = offset - gain . obs."""
    obs, _ = env.reset(seed=seed, options=None if x0 is None else {"x0": x0})
    total, done = 0.0, False
    while not done:
        obs, reward, terminated, truncated, _ = env.step((offset - np.dot(gain, obs),))
        total += reward
        done = terminated or truncated
    return total, terminated
