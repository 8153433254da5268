"""An outside planner for the planning table: JaxPlan (pyRDDLGym-jax) replanning on the rddl-planning suite's instances.

    pip install 'rllib-factored[planning]'      # pyRDDLGym-jax and jax[cpu]: kept out of the core install
    python benchmarks/studies/rddl_jaxplan.py [--episodes 3] [--seconds 1.0] [--lookahead 10] [--domains ...]

JaxPlan is given the true model (the RDDL file, compiled to JAX with its relaxations) and replans every step: a
straight-line plan over ``--lookahead`` steps, optimised by gradient for ``--seconds`` of wall time a step (rmsprop,
learning rate 0.1, a batch of 32 sampled rollouts), then its first action taken. The return is the undiscounted
40-step episode of pyRDDLGym's own env, ``--episodes`` episodes a seed, one XLA thread. Each (instance, seed) is a
row of benchmarks/results/rddl-jaxplan.csv; an instance already there is skipped (resumable).
benchmarks/studies/rddl_planning.py report reads it as the outside reference of the IPPC score.
"""

from __future__ import annotations

import argparse
import csv
import os
from pathlib import Path

os.environ.setdefault("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1")

OUT = Path(__file__).resolve().parents[1] / "results" / "rddl-jaxplan.csv"
CONFIG = """
[Compiler]
method='DefaultJaxRDDLCompilerWithGrad'
[Planner]
method='JaxStraightLinePlan'
method_kwargs={{}}
optimizer='rmsprop'
optimizer_kwargs={{'learning_rate': 0.1}}
batch_size_train=32
batch_size_test=32
rollout_horizon={lookahead}
[Optimize]
key={seed}
train_seconds={seconds}
print_summary=False
"""


def instances() -> list[dict]:
    """The rddl-planning suite's instances (tuned_examples/rddl_mcts.yaml, through rllib_factored.run.benchmark)."""
    from rllib_factored.run.benchmark import env_configs

    return env_configs("rddl-mcts", "rddl-mcts-large", "rddl-mcts-gol10")


def replan(domain: str, instance: str, seed: int, episodes: int, seconds: float, lookahead: int) -> float:
    """The mean undiscounted return of ``episodes`` episodes of JaxPlan replanning every step."""
    import pyRDDLGym
    from pyRDDLGym_jax.core.planner import JaxBackpropPlanner, JaxOnlineController, load_config_from_string

    from rllib_factored.envs.rddl import _files

    env = pyRDDLGym.make(*_files(domain, instance), vectorized=True)
    planner_args, _, train_args = load_config_from_string(CONFIG.format(lookahead=lookahead, seed=seed,
                                                                        seconds=seconds))
    controller = JaxOnlineController(JaxBackpropPlanner(rddl=env.model, **planner_args), **train_args)
    return float(controller.evaluate(env, episodes=episodes, seed=seed)["mean"])


def main() -> None:
    from rllib_factored.results.analysis import describe_env_config as label

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--seconds", type=float, default=1.0)
    parser.add_argument("--lookahead", type=int, default=10)
    parser.add_argument("--seeds", nargs="+", type=int, default=[0])
    parser.add_argument("--domains", nargs="+", help="only these domains (default: the suite's)")
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args()
    done = {(r["env_config"], int(r["seed"])) for r in csv.DictReader(args.out.open())} if args.out.is_file() else set()
    fields = ["env_config", "seed", "episodes", "seconds_a_step", "lookahead", "mean_return"]
    with args.out.open("a", newline="") as f:
        writer = csv.DictWriter(f, fields)
        if not done:
            writer.writeheader()
        for config in instances():
            if args.domains and config["domain"] not in args.domains:
                continue
            for seed in args.seeds:
                if (label(config), seed) in done:
                    continue
                value = replan(config["domain"], config["instance"], seed, args.episodes, args.seconds,
                               args.lookahead)
                writer.writerow({"env_config": label(config), "seed": seed, "episodes": args.episodes,
                                 "seconds_a_step": args.seconds, "lookahead": args.lookahead,
                                 "mean_return": round(value, 3)})
                f.flush()
                print(f"{label(config):50s} seed {seed}: {value:9.2f}", flush=True)


if __name__ == "__main__":
    main()
