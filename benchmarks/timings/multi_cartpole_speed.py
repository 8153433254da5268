"""Multi-CartPole-8 env steps per second against 8 gymnasium CartPole-v1 stepped in a Python loop, in one run.

    python benchmarks/timings/multi_cartpole_speed.py [--steps 20000] [--cartpoles 8] [--repeats 5]

Both sides go through ``gym.make`` (with its wrappers) and take random actions; a loop CartPole that falls
is reset, a Multi-CartPole episode resets when all have fallen. One "step" advances all d cartpoles. The two
sides alternate ``--repeats`` times and the medians are compared, since timings here are noisy.
Target (issue 2): >= 3x.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import rllib_factored  # noqa: F401  (registers the env)


def multi(d: int, steps: int, rng) -> float:
    env = gym.make("rllib_factored/MultiCartPole-v0", num_cartpoles=d)
    env.reset(seed=0)
    actions = rng.integers(0, 2, (steps, d))
    start = time.perf_counter()
    for a in actions:
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def loop(d: int, steps: int, rng) -> float:
    envs = [gym.make("CartPole-v1") for _ in range(d)]
    for k, env in enumerate(envs):
        env.reset(seed=k)
    actions = rng.integers(0, 2, (steps, d))
    start = time.perf_counter()
    for a in actions:
        for env, a_k in zip(envs, a):
            _, _, terminated, truncated, _ = env.step(int(a_k))
            if terminated or truncated:
                env.reset()
    return steps / (time.perf_counter() - start)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20000)
    parser.add_argument("--cartpoles", type=int, default=8)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    runs = [(multi(args.cartpoles, args.steps, rng), loop(args.cartpoles, args.steps, rng)) for _ in range(args.repeats)]
    ours, theirs = np.median(runs, axis=0)
    print(f"Multi-CartPole-{args.cartpoles}: {ours:,.0f} steps/s")
    print(f"{args.cartpoles} x CartPole-v1 in a Python loop: {theirs:,.0f} steps/s (of all {args.cartpoles})")
    print(f"speed-up: {ours / theirs:.2f}x (target >= 3x)")


if __name__ == "__main__":
    main()
