"""Factored DQN on BitFlip by discount: final return and how far the learned Q is from the optimal one.

    python benchmarks/investigations/dqn_bitflip_gamma.py [--bits 2] [--gammas 0.99 0.9] [--seeds 0 1 2 3 4] [--steps 20000]
                                           [--ordinary | --mode masked|independent|shared] [--lr LR]

Table 3's values (tuned_examples/bitflip_dqn.yaml) except the discount (and ``--lr`` where given). BitFlip's
optimal value is the number of mismatched bits (flip them all at once, +1 each), so the table shows, per run,
the final return and the largest overestimate max_s (max_a Q(s, a) - V*(s)) over all unsolved states. Written
to find why the factored Q fails BitFlip-2 at gamma 0.99 in 4 of 5 seeds (benchmarks/RESULTS.md).
"""

from __future__ import annotations

import argparse
import itertools
from pathlib import Path

import numpy as np
import ray
import torch
from ray.rllib.algorithms.dqn.default_dqn_rl_module import QF_PREDS
from ray.rllib.core.columns import Columns

from rllib_factored.models.nn import MODES
from rllib_factored.results.analysis import STEPS
from rllib_factored.run.experiment import load_file

EXAMPLE = Path(__file__).resolve().parents[2] / "tuned_examples" / "bitflip_dqn.yaml"


def states(n_bits: int) -> tuple[np.ndarray, np.ndarray]:
    """Every unsolved observation (bits ‖ target) and its optimal value, the number of mismatched bits."""
    obs = np.array([b + t for b in itertools.product([0, 1], repeat=n_bits)
                    for t in itertools.product([0, 1], repeat=n_bits) if b != t], np.float32)
    return obs, (obs[:, :n_bits] != obs[:, n_bits:]).sum(1).astype(np.float32)


def run(n_bits: int, gamma: float, seed: int, steps: int, overrides: dict) -> tuple[float, float]:
    (experiment,) = load_file(EXAMPLE, overrides={"env_config": {"n_bits": n_bits}, "gamma": gamma, "seed": seed,
                                                  **overrides})
    (config,) = experiment.trial_configs()
    algo = config.build_algo()
    try:
        result = algo.train()
        while result[STEPS] < steps:
            result = algo.train()
        obs, optimal = states(n_bits)
        with torch.no_grad():
            q = algo.get_module().compute_q_values({Columns.OBS: torch.from_numpy(obs)})[QF_PREDS].numpy()
        return result["env_runners"]["episode_return_mean"], float((q.max(1) - optimal).max())
    finally:
        algo.stop()


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bits", type=int, default=2)
    parser.add_argument("--gammas", type=float, nargs="+", default=[0.99, 0.9])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    parser.add_argument("--steps", type=int, default=20000)
    parser.add_argument("--ordinary", action="store_true", help="the ordinary NN (dense graph) instead")
    parser.add_argument("--mode", choices=MODES, default="masked", help="the Factored NN's form (rllib_factored.models.nn)")
    parser.add_argument("--lr", type=float, help="the learning rate (default: Table 3's)")
    args = parser.parse_args()
    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    variant = "ordinary" if args.ordinary else f"factored ({args.mode})"
    overrides = {"model_config": {"dense": args.ordinary, "mode": args.mode}, **({"lr": args.lr} if args.lr else {})}
    print(f"{variant} DQN, BitFlip-{args.bits}, {args.steps} env steps, lr {args.lr or 'of Table 3'}; optimal return "
          f"{args.bits / 2 / (1 - 2 ** -args.bits):.2f} on average")
    print(f"{'gamma':>6} {'seed':>4} {'final return':>12} {'max overestimate of Q':>22}")
    try:
        for gamma in args.gammas:
            finals = []
            for seed in args.seeds:
                final, over = run(args.bits, gamma, seed, args.steps, overrides)
                finals.append(final)
                print(f"{gamma:>6} {seed:>4} {final:>12.2f} {over:>22.2f}", flush=True)
            spread = np.std(finals, ddof=1) if len(finals) > 1 else 0.0  # the sample std, as everywhere
            print(f"{gamma:>6} mean {np.mean(finals):>7.2f} ± {spread:.2f}", flush=True)
    finally:
        ray.shutdown()


if __name__ == "__main__":
    main()
