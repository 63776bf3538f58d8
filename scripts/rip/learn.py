"""A policy learned on the environment: augmented random search (ARS, Mania et al. 2018) over
linear policies u = -K obs, numpy only, on rip.gym's vector environment.

    python -m rip.learn                         # balance the paper's rig, 100 Hz control
    python -m rip.learn --rig qube-servo-2 --iterations 300 --seed 3

Each iteration perturbs the gain in `directions` random directions, runs every perturbation
+delta and -delta as one sub-environment of a PendulumVectorEnv (one native call steps them
all; a pair shares its initial state and noise), and moves the gain along the directions whose
returns differ most (ARS V1-t: the best `top` directions, the step scaled by the returns'
standard deviation). It
stops when the policy balances from theta2 = 0.1 rad for a whole episode and its return is
within `tolerance` of the DLQR gain's, or after `iterations`. The learned gain is printed beside
the DLQR gain of the reward's weights (rip.gym.dlqr_gain), which is the optimum it approaches.
"""

import argparse
import time

import numpy as np

from . import gym as rip_gym


def rollouts(envs, gains, seeds):
    """Returns of one episode of each sub-environment under its gain (a row of `gains`,
    u = -K obs), sub-environment i seeded with seeds[i]."""
    obs, _ = envs.reset(seed=list(seeds))
    total = np.zeros(envs.num_envs)
    alive = np.ones(envs.num_envs, dtype=bool)
    while alive.any():
        obs, reward, terminated, truncated, _ = envs.step(-np.einsum("ij,ij->i", gains, obs)[:, None])
        total += np.where(alive, reward, 0.0)
        alive &= ~(terminated | truncated)
    return total


def ars(task, directions=8, top=4, step_size=2.0, noise=3.0, iterations=300, tolerance=0.005, seed=0, log=print):
    """ARS V1-t from K = 0; step_size and noise in V/rad (the gain's units)."""
    rng = np.random.default_rng(seed)
    envs = rip_gym.PendulumVectorEnv(2 * directions, **task)
    judge = rip_gym.PendulumEnv(**task)
    dlqr = rip_gym.dlqr_gain(**task)
    x0 = (0.0, 0.1, 0.0, 0.0)
    target, _ = rip_gym.episode_return(judge, dlqr, x0=x0)
    gain = np.zeros(4)
    history = []
    start = time.perf_counter()
    for iteration in range(1, iterations + 1):
        deltas = rng.standard_normal((directions, 4))
        gains = np.concatenate([gain + noise * deltas, gain - noise * deltas])
        pair_seeds = rng.integers(0, 2**31 - 1, directions)
        returns = rollouts(envs, gains, np.concatenate([pair_seeds, pair_seeds]))
        plus, minus = returns[:directions], returns[directions:]
        best = np.argsort(-np.maximum(plus, minus))[:top]
        sigma = np.concatenate([plus[best], minus[best]]).std() or 1.0
        gain = gain + step_size / (top * sigma) * ((plus[best] - minus[best]) @ deltas[best])
        value, fell = rip_gym.episode_return(judge, gain, x0=x0)
        history.append((iteration, value, fell))
        if iteration % 10 == 0 or iteration == 1:
            log(f"iteration {iteration:4d}: return from theta2 = 0.1 rad {value:8.3f} "
                f"({'falls' if fell else 'balances'}), DLQR {target:.3f}")
        if not fell and value >= target - tolerance * abs(target):
            break
    return {
        "gain": gain,
        "dlqr": dlqr,
        "return": value,
        "dlqr return": target,
        "balances": not fell,
        "iterations": iteration,
        "episodes": iteration * 2 * directions + iteration,
        "seconds": time.perf_counter() - start,
        "history": history,
    }


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m rip.learn", description=__doc__.split("\n\n")[0])
    p.add_argument("--rig", default="paper", help="rig preset or .ssv parameter set (default: paper)")
    p.add_argument("--control-period", type=float, default=0.01, help="s (default 0.01)")
    p.add_argument("--iterations", type=int, default=300, help="at most this many ARS iterations (default 300)")
    p.add_argument("--directions", type=int, default=8, help="random directions per iteration (default 8)")
    p.add_argument("--seed", type=int, default=0, help="seed of the search (default 0)")
    args = p.parse_args(argv)
    if args.iterations < 1 or args.directions < 1:
        p.error("--iterations and --directions must be at least 1")
    task = {"task": "balance", "rig": args.rig, "control_period": args.control_period}
    try:
        rip_gym.Task(**task).checked()
        rip_gym.rigs.parameters(args.rig)
    except ValueError as e:
        p.error(str(e))
    print(f"ARS on rip.gym balance, rig {args.rig}, control period {args.control_period} s, "
          f"{2 * args.directions} sub-environments per iteration")
    out = ars(task, directions=args.directions, top=max(1, args.directions // 2), iterations=args.iterations,
              seed=args.seed)
    np.set_printoptions(precision=3, suppress=True)
    print(f"\n{'balances' if out['balances'] else 'does NOT balance'} from theta2 = 0.1 rad after "
          f"{out['iterations']} iterations ({out['episodes']} episodes, {out['seconds']:.1f} s wall)")
    print(f"learned gain K = {out['gain']}")
    print(f"DLQR gain    K = {out['dlqr']}  (Q = diag{tuple(rip_gym.Task().q)}, R = {rip_gym.Task().r}, "
          f"Ts = {args.control_period} s)")
    print(f"return from theta2 = 0.1 rad: learned {out['return']:.3f}, DLQR {out['dlqr return']:.3f}")
    return 0 if out["balances"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
