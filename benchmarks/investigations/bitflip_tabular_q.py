"""Tabular Q-learning on BitFlip: an additive Q (one table per bit, summed) vs a joint table, by discount and step size.

    python benchmarks/investigations/bitflip_tabular_q.py [--bits 2] [--gammas 0.99 0.9] [--alphas 0.05 0.5 0.9] [--seeds 0 1 2 3 4]
                                           [--steps 20000]

The factored DQN's Q-function without a network: Q(s, a) = sum_k Q_k(bit_k, target_k, a_k), every table moved
by the whole TD error of the joint transition (the gradient of a sum), against one value per (state, joint
action), the ordinary NN's form. Epsilon-greedy as Table 3 (0.3 to 0.05 over 10,000 steps). Prints each run's
final return (mean of the last 100 episodes) and largest |Q|; BitFlip-n's values are at most n. It separates
what the additive form itself does from what the deep factored DQN does (benchmarks/investigations/dqn_bitflip_gamma.py).
"""

from __future__ import annotations

import argparse
import itertools

import gymnasium as gym
import numpy as np

import rllib_factored  # noqa: F401  (registers the envs)


def run(n_bits: int, gamma: float, alpha: float, seed: int, steps: int, additive: bool) -> tuple[float, float]:
    env = gym.make("rllib_factored/BitFlip-v0", n_bits=n_bits)
    rng = np.random.default_rng(seed)
    actions = np.array(list(itertools.product([0, 1], repeat=n_bits)))
    bit = np.arange(n_bits)
    tables = np.zeros((n_bits, 2, 2, 2)) if additive else {}

    def rows(obs):  # each bit's table row: (bit index, its value, its target)
        return bit, obs[:n_bits].astype(int), obs[n_bits:].astype(int)

    def q_values(obs):
        if additive:
            return tables[rows(obs)][bit[:, None], actions.T].sum(0)
        return tables.setdefault(obs.tobytes(), np.zeros(len(actions)))

    obs, _ = env.reset(seed=seed)
    returns, episode_return = [], 0.0
    for step in range(steps):
        epsilon = max(0.05, 0.3 - 0.25 * step / 10000)
        q = q_values(obs)
        a = int(rng.integers(len(actions))) if rng.random() < epsilon else int(np.argmax(q))
        next_obs, reward, terminated, truncated, _ = env.step(actions[a])
        target = reward + (0.0 if terminated else gamma * q_values(next_obs).max())
        delta = target - q[a]
        if additive:
            tables[(*rows(obs), actions[a])] += alpha * delta
        else:
            q[a] += alpha * delta
        episode_return += reward
        obs = next_obs
        if terminated or truncated:
            returns.append(episode_return)
            episode_return = 0.0
            obs, _ = env.reset()
    largest = np.abs(tables).max() if additive else max(np.abs(v).max() for v in tables.values())
    return float(np.mean(returns[-100:])), float(largest)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bits", type=int, default=2)
    parser.add_argument("--gammas", type=float, nargs="+", default=[0.99, 0.9])
    parser.add_argument("--alphas", type=float, nargs="+", default=[0.05, 0.5, 0.9])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    parser.add_argument("--steps", type=int, default=20000)
    args = parser.parse_args()
    print(f"BitFlip-{args.bits}, {args.steps} steps; optimal return {args.bits / 2 / (1 - 2 ** -args.bits):.2f} "
          f"on average. Per seed: final return (largest |Q|)")
    with np.errstate(over="ignore", invalid="ignore"):
        for additive, gamma, alpha in itertools.product([True, False], args.gammas, args.alphas):
            runs = [run(args.bits, gamma, alpha, seed, args.steps, additive) for seed in args.seeds]
            cells = "  ".join(f"{r:5.2f} ({q:.2g})" for r, q in runs)
            print(f"{'additive' if additive else 'joint':>8}  gamma {gamma:<5} alpha {alpha:<5} {cells}", flush=True)


if __name__ == "__main__":
    main()
