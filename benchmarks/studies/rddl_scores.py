"""Beyond the paper: the IPPC domains' scores as the competition normalises them, from the rddl suite's curves.

    python benchmarks/studies/rddl_scores.py baselines [--episodes 50] [--seeds 0 1 2 3 4]
                                             [--out benchmarks/results/rddl-baselines.csv]
    python benchmarks/studies/rddl_scores.py report [--results benchmarks/results/rddl-dqn-local.csv.gz
                                                     benchmarks/results/rddl-dqn-ordinary-local.csv.gz]

``baselines`` plays the random policy (uniform over each action component, repaired by the env to its
max-nondef-actions as any invalid action is) and the noop policy (every component at its default) on each instance
of the rddl and rddl-planning suites (tuned_examples/rddl_dqn.yaml, rddl_ppo.yaml and rddl_mcts.yaml), ``--episodes`` episodes per seed, and adds one row
per (instance, policy, seed) for each instance the file does not have yet. ``report`` prints, per instance and variant, the final training return (mean ± std over seeds) and
the IPPC score max(0, (R - max(R_random, R_noop)) / (R_best - max(R_random, R_noop))), where R_best is the best
return of every method run on the instance: the run's variants, and the planning suite's learned and true-model
searches and JaxPlan where they ran (benchmarks/studies/rddl_planning.py); 0 for the better of the two trivial
policies or worse (as the competitions clip it), 0 for every variant where no method beats that policy. Where
JaxPlan, the one outside reference, did not run, the score says "no outside reference": its 1 is this project's own
best.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).resolve().parents[1] / "results"
DEFAULT_CSV = RESULTS / "rddl-baselines.csv"
SUITE = [RESULTS / "rddl-dqn-local.csv.gz", RESULTS / "rddl-dqn-ordinary-local.csv.gz"]


def instances() -> list[dict]:
    """The env_configs of the rddl and rddl-planning suites' experiments, without the ordinary NN's
    ``joint_action`` (the baselines play the env's own action)."""
    from rllib_factored.run.benchmark import env_configs

    found = []
    for c in env_configs("rddl", "rddl-planning"):
        c = {k: v for k, v in c.items() if k != "joint_action"}
        found += [c] if c not in found else []
    return found


def play(env_config: dict, policy: str, seed: int, episodes: int) -> float:
    """The mean return of ``episodes`` episodes of the random or the noop policy."""
    import gymnasium as gym

    import rllib_factored  # noqa: F401  (registers the envs)

    env = gym.make("rllib_factored/RDDL-v0", **env_config)
    env.action_space.seed(seed)
    noop = env.unwrapped.noop_action
    returns = []
    env.reset(seed=seed)
    for _ in range(episodes):
        total, done = 0.0, False
        while not done:
            action = env.action_space.sample() if policy == "random" else noop
            _, reward, terminated, truncated, _ = env.step(action)
            total += reward
            done = terminated or truncated
        returns.append(total)
        env.reset()
    return float(np.mean(returns))


def main_baselines(args) -> None:
    from rllib_factored.results.analysis import describe_env_config as label

    args.out.parent.mkdir(parents=True, exist_ok=True)
    done = {row["env_config"] for row in csv.DictReader(args.out.open())} if args.out.is_file() else set()
    with args.out.open("a", newline="") as f:  # resumable: the instances already there are kept, not replayed
        writer = csv.DictWriter(f, ["env_config", "policy", "seed", "episodes", "mean_return"])
        if not done:
            writer.writeheader()
        for env_config in [c for c in instances() if label(c) not in done]:
            for policy in ("random", "noop"):
                for seed in args.seeds:
                    value = play(env_config, policy, seed, args.episodes)
                    writer.writerow({"env_config": label(env_config), "policy": policy, "seed": seed,
                                     "episodes": args.episodes, "mean_return": round(value, 3)})
                    print(f"{label(env_config):50s} {policy:6s} seed {seed}: {value:9.2f}", flush=True)


def main_report(args) -> None:
    import pandas as pd
    from rddl_planning import planning_finals

    from rllib_factored.results.analysis import final_returns, load_results

    finals = final_returns(load_results(args.results))
    baselines = pd.read_csv(args.baselines).groupby(["env_config", "policy"]).mean_return.mean().unstack()
    others = planning_finals()
    print("| instance | variant | final return (mean ± std, seeds) | IPPC score |")
    print("|---|---|---|---|")
    missing = sorted(set(finals.env_config) - set(baselines.index))
    if missing:
        raise SystemExit(f"rddl_scores.py report: {args.baselines} has no random / noop rows for {missing}: run "
                         f"rddl_scores.py baselines first")
    for env_config, rows in finals.groupby("env_config", sort=False):
        floor = float(baselines.loc[env_config].max())
        here = others[others.env_config == env_config]
        candidates = [(float(r["mean"]), r.variant) for _, r in rows.iterrows()] + \
                     [(float(r["mean"]), r.method) for _, r in here.iterrows()]
        best, best_method = max(candidates)
        note = "" if here.outside.any() else " (no outside reference)"
        for _, r in rows.sort_values("variant").iterrows():
            score = max(0.0, (r["mean"] - floor) / (best - floor)) if best > floor else 0.0
            spread = f" ± {r['std']:.1f}" if r["count"] > 1 else ""  # one seed has none
            print(f"| {env_config} | {r.variant} | {r['mean']:.1f}{spread} ({int(r['count'])}) | {score:.2f}"
                  f"{note if best > floor else ' (no method beats the better trivial policy)'} |")
        print(f"| {env_config} | random / noop | {baselines.loc[env_config, 'random']:.1f} / "
              f"{baselines.loc[env_config, 'noop']:.1f} | 0 (the better) |")
        print(f"| {env_config} | the best of every method run here | {best:.1f} ({best_method}) | 1 |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)
    base = commands.add_parser("baselines")
    base.add_argument("--episodes", type=int, default=50)
    base.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2, 3, 4])
    base.add_argument("--out", type=Path, default=DEFAULT_CSV)
    rep = commands.add_parser("report")
    rep.add_argument("--results", nargs="+", type=Path, default=SUITE)
    rep.add_argument("--baselines", type=Path, default=DEFAULT_CSV)
    args = parser.parse_args()
    main_baselines(args) if args.command == "baselines" else main_report(args)


if __name__ == "__main__":
    main()
