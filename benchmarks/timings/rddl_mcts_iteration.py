"""What a FactoredMCTS iteration costs on an RDDL instance, before a suite is given it: the seconds of each of the
first iterations, with the learned factored model and the ordinary one, at the rddl-mcts suite's settings.

    python benchmarks/timings/rddl_mcts_iteration.py --domain GameOfLife_MDP_ippc2011 --instance 10 [--iterations 2]

The settings are tuned_examples/rddl_mcts.yaml's ``rddl-mcts`` (its first grid point's, the env replaced), so the
first iteration is the random warmup and one search iteration short; the second is 200 searched real steps and
100 model updates, what every later iteration costs. A 5,000-step trial is about 25 of them. It runs on one torch
thread, as a 1-CPU Tune trial does (Ray sets its ``OMP_NUM_THREADS``); on two threads beside other work a one-row
call of the factored model took 15 ms here instead of 0.4.

Measured on GameOfLife-10 (docs/guide.md, "Planning with a learned model on RDDL domains"): 221.0 s (factored) and
4.6 s (ordinary) a 200-step iteration with every leaf of a node valued together, 26.1 s and 22.3 s child by child.
The ordinary NN costs per call, not per row, so its search expands every node it reaches
(``uct.SearchModel.per_call``); the third row times it asked child by child, as the factored model is.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import torch

import rllib_factored  # noqa: F401  (registers the envs)
from rllib_factored.algorithms.factored_mcts import FactoredMCTS
from rllib_factored.run.benchmark import experiments


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--domain", required=True)
    parser.add_argument("--instance", required=True)
    parser.add_argument("--iterations", type=int, default=2)
    args = parser.parse_args()
    torch.set_num_threads(1)
    (experiment,) = experiments("rddl-mcts", "local")
    config = {k: v for k, v in experiment.config.items() if k not in ("env_config", "dense", "seed")}
    for name, dense, per_call in (("factored", False, False), ("ordinary", True, True),
                                  ("ordinary, asked child by child", True, False)):
        trainer = FactoredMCTS(config={**config, "env_config": {"domain": args.domain, "instance": args.instance},
                                       "dense": dense, "seed": 0})
        trainer.search_model = dataclasses.replace(trainer.search_model, per_call=per_call)
        for i in range(args.iterations):
            start = time.perf_counter()
            result = trainer.train()
            print(f"{args.domain} {args.instance} {name}: iteration {i + 1} "
                  f"{time.perf_counter() - start:.1f} s, {int(result['num_env_steps_sampled_lifetime']):,} env steps",
                  flush=True)
        trainer.stop()


if __name__ == "__main__":
    main()
