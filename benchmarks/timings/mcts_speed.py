"""Factored MCTS search speed in the 8-cartpole setting of appendix Table 1: simulations per second and the share
of search time spent in the network, in one run.

    python benchmarks/timings/mcts_speed.py [--steps 30] [--rollouts 200] [--depth 2]

A FactoredMCTS trainer on Multi-CartPole-8 fits its model on warm-up data, then searches ``--steps`` real steps
(256 joint actions; every expansion evaluates all 256 children in one forward). One simulation is one
root-to-depth descent. Torch uses one thread.
"""

from __future__ import annotations

import argparse
import time

import torch

import rllib_factored  # noqa: F401
from rllib_factored.factored_mcts import FactoredMCTS
from rllib_factored.uct import search


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=30)
    parser.add_argument("--rollouts", type=int, default=200)
    parser.add_argument("--depth", type=int, default=2)
    args = parser.parse_args()
    torch.set_num_threads(1)
    for dense in (False, True):
        for mode in (("masked", "shared") if not dense else ("masked",)):
            trainer = FactoredMCTS(config={"env_config": {"num_cartpoles": 8}, "rollouts": args.rollouts,
                                           "search_depth": args.depth, "dense": dense, "mode": mode,
                                           "warmup_steps": 400, "env_steps_per_iteration": 400})
            trainer.train()  # warm-up data and a model fit
            in_model, calls = 0.0, 0

            def model(obs, actions):
                nonlocal in_model, calls
                start = time.perf_counter()
                out = trainer._model_step(obs, actions)
                in_model, calls = in_model + time.perf_counter() - start, calls + 1
                return out

            start = time.perf_counter()
            for _ in range(args.steps):
                search(trainer.obs, model, trainer.joint_actions, args.rollouts, args.depth, 0.9, 6.4, trainer.rng)
            total = time.perf_counter() - start
            name = "ordinary" if dense else f"factored/{mode}"
            print(f"{name:>16}: {args.steps * args.rollouts / total:8.0f} simulations/s, "
                  f"{total / args.steps * 1e3:6.1f} ms per real step, {calls / args.steps:5.1f} model calls "
                  f"(of 256 children) per step, {100 * in_model / total:4.1f}% of the time in the network")
            trainer.stop()


if __name__ == "__main__":
    main()
