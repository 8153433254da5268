"""UCT search on Multi-CartPole with the true dynamics as its model: episode return by search horizon.

    python benchmarks/investigations/mcts_true_model.py [--cartpoles 2] [--rollouts 50] [--horizons 2 5 8] [--episodes 3]

Shows what the search can achieve with a perfect model, and which horizon it needs to see a pole fall (the
appendix's Table 1 uses horizon 2, gamma 0.9, UCB constant 6.4). A random policy is the reference.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import rllib_factored  # noqa: F401
from rllib_factored.algorithms.uct import search, simulator
from rllib_factored.envs.joint_action import JointActionCodec


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cartpoles", type=int, default=2)
    parser.add_argument("--rollouts", type=int, default=50)
    parser.add_argument("--horizons", type=int, nargs="+", default=[2, 5, 8])
    parser.add_argument("--episodes", type=int, default=3)
    args = parser.parse_args()
    env = gym.make("rllib_factored/MultiCartPole-v0", num_cartpoles=args.cartpoles)
    d = args.cartpoles
    joint = JointActionCodec(env.action_space.nvec).table().astype(np.float32)
    rng = np.random.default_rng(0)

    def run(policy, episodes):
        returns = []
        for seed in range(episodes):
            obs, _ = env.reset(seed=seed)
            total, done = 0.0, False
            while not done:
                obs, reward, terminated, truncated, _ = env.step(policy(obs))
                total, done = total + reward, terminated or truncated
            returns.append(total)
        return returns

    env.action_space.seed(0)
    random = run(lambda obs: env.action_space.sample(), 20)
    print(f"Multi-CartPole-{d}, max 200 steps; random policy: mean {np.mean(random):.1f} over 20 episodes")
    model = simulator(env.unwrapped.simulate, joint)
    for horizon in args.horizons:
        start = time.perf_counter()
        returns = run(lambda obs: joint[search(obs, model, len(joint), args.rollouts, horizon, 0.9, 6.4,
                                               rng)[0]].astype(np.int64), args.episodes)
        print(f"  horizon {horizon:2d}, {args.rollouts} rollouts: returns {[round(float(r), 1) for r in returns]} "
              f"(mean {np.mean(returns):.1f}) in {time.perf_counter() - start:.0f} s")


if __name__ == "__main__":
    main()
