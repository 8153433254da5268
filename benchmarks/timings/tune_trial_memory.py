"""The driver's memory per trial before it runs: a Tune ``Trial`` holding a PPO config (what
``rllib_factored.run.experiment.TRIAL_BYTES`` bounds ``num_samples`` by).

    python benchmarks/timings/tune_trial_memory.py [--trials 500]
"""

from __future__ import annotations

import argparse
import copy
import tracemalloc


def main() -> None:
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.tune.experiment.trial import Trial

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, default=500)
    n = parser.parse_args().trials
    config = PPOConfig().environment("CartPole-v1").to_dict()
    tracemalloc.start()
    trials = [Trial("PPO", config=copy.deepcopy(config), stub=True) for _ in range(n)]
    held, _ = tracemalloc.get_traced_memory()
    print(f"{len(trials)} trials: {held / len(trials) / 1024:.1f} KB each")


if __name__ == "__main__":
    main()
