"""Does a longer look-ahead fix the true-model search on Elevators-1 (issue 52, section 6)? The rddl-mcts-true
settings with the search depth, the random leaf steps and gamma replaced; 200 real steps (5 episodes) a run.

    python benchmarks/investigations/elevators_lookahead.py DEPTH LEAF_STEPS GAMMA SEED

The suite's own setting is ``2 5 0.9``. Torch uses one thread, as a 1-CPU Tune trial does.

Measured at seed 0 (benchmarks/RESULTS.md, "Planning with a learned model on RDDL domains"): ``2 5 0.9`` -53.75,
``3 5 0.95`` -56.30; ``2 15 0.97``, ``3 0 0.95``, ``4 0 0.95``, ``3 5 0.9`` and ``4 2 0.95`` -60.60, the noop's
return on the same episodes; ``4 10 0.95`` stopped past 20 minutes.
"""

import sys
import time

import torch

import rllib_factored  # noqa: F401  (registers the envs)
from rllib_factored.algorithms.factored_mcts import FactoredMCTS
from rllib_factored.run.benchmark import experiments


def main() -> None:
    depth, leaf, gamma, seed = int(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3]), int(sys.argv[4])
    torch.set_num_threads(1)
    (experiment,) = experiments("rddl-mcts-true", "local")
    config = {k: v for k, v in experiment.config.items() if k not in ("env_config", "seed")}
    trainer = FactoredMCTS(config={**config, "env_config": {"domain": "Elevators_MDP_ippc2011", "instance": "1"},
                                   "search_depth": depth, "leaf_steps": leaf, "gamma": gamma, "seed": seed})
    start = time.perf_counter()
    while (result := trainer.train())["num_env_steps_sampled_lifetime"] < experiment.stop["num_env_steps_sampled_lifetime"]:
        pass
    print(f"depth {depth}, leaf steps {leaf}, gamma {gamma}, seed {seed}: mean return "
          f"{result['env_runners']['episode_return_mean']:.2f} over {result['num_env_steps_sampled_lifetime']} steps, "
          f"{time.perf_counter() - start:.0f} s", flush=True)
    trainer.stop()


if __name__ == "__main__":
    main()
