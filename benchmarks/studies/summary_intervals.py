"""Seed statistics for the Summary's beyond-the-paper rows (issue 53 §2): each task's interquartile mean with its 95%
stratified-bootstrap interval, for the factored variant and the row's baseline, and the probability that a factored
run beats a baseline run, per task and across the row's tasks.

    python benchmarks/studies/summary_intervals.py report

Every score is a trial's last report (its final return) in the curves kept in benchmarks/results, read at the row's
budget where the file ran longer (``analysis.stopped_at``); the statistics are ``rllib_factored.results.seed_stats``
(scipy's estimators). IQMs are per task: the tasks of a row have their own scales (BitFlip's bits, a domain's
reward), so they are not pooled; the probability of improvement is scale-free and is averaged over a row's tasks.
Rows of the Summary that are not returns over seeds (speed, graph recovery, instances run) have none.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from rllib_factored.results import seed_stats
from rllib_factored.results.analysis import last_reports, load_results, stopped_at

RESULTS = Path(__file__).resolve().parents[1] / "results"
MC = "max_episode_steps=200, num_cartpoles={}"
RDDL = "domain={}, instance={}"

# a run's scores: (curves file, env_config, variant, setting or None, budget or None: the file's own end)
# row -> (the baseline's name, [(task, factored scores, baseline scores or None)])
ROWS = {
    "DQN BitFlip-16/32/64 and Multi-CartPole-16 on MultiDiscrete": ("branching", [
        ("BitFlip-16", ("dqn-bitflip-large-16-32-local", "n_bits=16", "factored", None, None),
         ("dqn-bitflip-large-branching-16-32-local", "n_bits=16", "branching", None, None)),
        ("BitFlip-32", ("dqn-bitflip-large-16-32-local", "n_bits=32", "factored", None, None),
         ("dqn-bitflip-large-branching-16-32-local", "n_bits=32", "branching", None, None)),
        ("BitFlip-64", ("dqn-bitflip-large-64-local", "n_bits=64", "factored", None, None), None),
        ("Multi-CartPole-16", ("dqn-multi-cartpole-16-local", MC.format(16), "factored", None, None),
         ("dqn-multi-cartpole-16-branching-local", MC.format(16), "branching", None, None)),
    ]),
    "DQN with action branching": ("branching", [
        ("BitFlip-8", ("dqn-bitflip-local", "n_bits=8", "factored", None, None),
         ("dqn-bitflip-branching-8-local", "n_bits=8", "branching", None, None)),
        ("Multi-CartPole-4", ("dqn-multi-cartpole-local", MC.format(4), "factored", None, None),
         ("dqn-multi-cartpole-branching-4-8-local", MC.format(4), "branching", None, None)),
        ("Multi-CartPole-8", ("dqn-multi-cartpole-local", MC.format(8), "factored", None, None),
         ("dqn-multi-cartpole-branching-4-8-local", MC.format(8), "branching", None, None)),
    ]),
    "the DQN ablation: masked against branching, per-component exploration": ("branching", [
        (f"{env}-{n}", (f"dqn-{name}-ablation-{n}-local", config, "factored", "model_config.exploration='per_component'",
                        None),
         (f"dqn-{name}-ablation-{n}-local", config, "branching", "model_config.exploration='per_component'", None))
        for env, name, n, config in (("BitFlip", "bitflip", 8, "n_bits=8"), ("BitFlip", "bitflip", 16, "n_bits=16"),
                                     ("Multi-CartPole", "multi-cartpole", 4, MC.format(4)),
                                     ("Multi-CartPole", "multi-cartpole", 8, MC.format(8)))]),
    "DQN on IPPC domains (RDDL)": ("branching", [
        (f"{domain.split('_')[0]}-{instance}", ("rddl-dqn-local", RDDL.format(domain, instance), "factored", None, None),
         ("rddl-dqn-local", RDDL.format(domain, instance), "branching", None, None))
        for domain, instance in (("Traffic_MDP_ippc2014", "1"), ("SysAdmin_MDP_ippc2011", "1"),
                                 ("SysAdmin_MDP_ippc2011", "1-half"), ("AcademicAdvising_MDP_ippc2014", "1"),
                                 ("AcademicAdvising_MDP_ippc2014", "1-half"))]),
    "DQN on Wildfire-1": ("branching", [
        ("Wildfire-1", ("rddl-dqn-wildfire-local", RDDL.format("Wildfire_MDP_ippc2014", 1), "factored", None, None),
         ("rddl-dqn-wildfire-local", RDDL.format("Wildfire_MDP_ippc2014", 1), "branching", None, None))]),
    "Factored MCTS on six IPPC domains": ("ordinary", [
        (f"{domain.split('_')[0]}-1", ("rddl-mcts-local", RDDL.format(domain, 1), "factored", None, None),
         ("rddl-mcts-local", RDDL.format(domain, 1), "ordinary", None, None))
        for domain in ("SysAdmin_MDP_ippc2011", "GameOfLife_MDP_ippc2011", "Traffic_MDP_ippc2014",
                       "AcademicAdvising_MDP_ippc2014", "Elevators_MDP_ippc2011", "Wildfire_MDP_ippc2014")]),
    "Factored MCTS at 20,000 steps": ("ordinary", [
        (f"{domain.split('_')[0]}-1", ("rddl-mcts-20k-local", RDDL.format(domain, 1), "factored", None, None),
         ("rddl-mcts-20k-local", RDDL.format(domain, 1), "ordinary", None, None))
        for domain in ("SysAdmin_MDP_ippc2011", "GameOfLife_MDP_ippc2011")]),
    "Factored MCTS on SysAdmin-10": ("ordinary", [
        ("SysAdmin-10", ("rddl-mcts-large-local", RDDL.format("SysAdmin_MDP_ippc2011", 10), "factored", None, None),
         ("rddl-mcts-large-local", RDDL.format("SysAdmin_MDP_ippc2011", 10), "ordinary", None, None))]),
    "Factored MCTS on GameOfLife-10": ("ordinary", [
        ("GameOfLife-10", ("rddl-mcts-gol10-local", RDDL.format("GameOfLife_MDP_ippc2011", 10), "factored", None, None),
         ("rddl-mcts-gol10-local", RDDL.format("GameOfLife_MDP_ippc2011", 10), "ordinary", None, None))]),
    "graph: discover inside the run, against the hand-written graph": ("hand-written", [
        ("DQN BitFlip-8", ("discover-dqn-bitflip-8-local", "n_bits=8", "discovered", None, None),
         ("dqn-bitflip-local", "n_bits=8", "factored", None, None)),
        ("DQN Multi-CartPole-8", ("discover-dqn-multi-cartpole-8-local", MC.format(8), "discovered", None, None),
         ("dqn-multi-cartpole-local", MC.format(8), "factored", None, None)),
        ("PPO Multi-CartPole-4", ("discover-ppo-multi-cartpole-4-local",
                                  "max_episode_steps=1000, num_cartpoles=4", "discovered", None, None),
         ("ppo-multi-cartpole-4-long", "max_episode_steps=1000, num_cartpoles=4", "factored", None, 200_000)),
        ("MCTS Multi-CartPole-4", ("discover-mcts-cartpole-4-local", "num_cartpoles=4", "discovered", None, None),
         ("hand-mcts-cartpole-4-local", "num_cartpoles=4", "factored", None, None)),
    ]),
}


def scores(source) -> np.ndarray:
    """The final returns of a source's trials, one per seed."""
    name, env_config, variant, setting, budget = source
    df = load_results([RESULTS / f"{name}.csv.gz"])
    df = df[(df.env_config == env_config) & (df.variant == variant)]
    if setting is not None:
        df = df[df.setting == setting]
    if df.empty:
        raise ValueError(f"{name}: no {variant!r} trials with env_config {env_config!r}"
                         + (f" and setting {setting!r}" if setting else ""))
    if budget is not None:
        df = stopped_at(df, budget)
    return last_reports(df)["episode_return"].to_numpy(float)


def interval(x: np.ndarray) -> str:
    point, low, high = seed_stats.iqm_interval([x])
    return f"{point:.2f} [{low:.2f}, {high:.2f}] ({len(x)})"


def main_report(args) -> None:
    print("| Summary row | task | factored: IQM [95% CI] (seeds) | baseline | baseline: IQM [95% CI] (seeds) | "
          "P(factored > baseline) |")
    print("|---|---|---|---|---|---|")
    for row, (baseline, tasks) in ROWS.items():
        improvements = []
        for task, mine, theirs in tasks:
            x = scores(mine)
            y = scores(theirs) if theirs is not None else None
            p = seed_stats.probability_of_improvement([x], [y]) if y is not None else None
            if p is not None:
                improvements.append(p)
            print(f"| {row} | {task} | {interval(x)} | {baseline if y is not None else '-'} | "
                  f"{interval(y) if y is not None else '-'} | {'-' if p is None else f'{p:.2f}'} |")
        if len(improvements) > 1:
            print(f"| {row} | across its {len(improvements)} tasks | | {baseline} | | "
                  f"{sum(improvements) / len(improvements):.2f} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)
    commands.add_parser("report")
    main_report(parser.parse_args())


if __name__ == "__main__":
    main()
