"""Beyond the paper: what the factored Q's gain over the ordinary NN is made of — the graph, weight sharing and how
the action explores, one at a time.

    rllib benchmark dqn-bitflip-ablation --sizes 8 --preset local --save benchmarks/results     # and -shared,
    rllib benchmark dqn-multi-cartpole-ablation --sizes 4 --preset local --save benchmarks/results  # and -shared
    python benchmarks/studies/dqn_ablation.py report [--seeds 0 1 2]

``report`` prints, per env, each variant's final return (each seed's last report: the mean of RLlib's last 100
episodes; mean ± std over seeds), its median and each seed's, and its interquartile mean with the 95%
stratified-bootstrap interval (``rllib_factored.results.seed_stats``), the seeds that fall back (end below half their
own peak, with the largest Q value each of them reached: on BitFlip, whose returns are at most 8, a diverged Q is in
the hundreds), then what each factor buys, as differences of the final means and of the medians (one diverging seed moves a
mean by a fifth of its fall):

- the graph: factored masked against branching (a Q head per component over the whole state), both on the env's
  MultiDiscrete action and exploring alike (per component; then both jointly);
- sharing: factored shared (one network for every component) against factored masked;
- exploration: per component against joint (a uniformly random joint action with the joint epsilon), for the
  factored Q and for branching;
- the action: the paper's factored Q (joint Discrete action, RLlib's epsilon-greedy) against the factored Q on the
  MultiDiscrete action with joint exploration, which differ only in the joint action's path.

Every variant's curves are in benchmarks/results (tuned_examples/dqn_ablation.yaml for the ablation's, bitflip_dqn.yaml
and multi_cartpole_dqn.yaml for the paper's factored and ordinary runs); all rows are read at the seeds given
(``--seeds``, default the ablation's).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pandas as pd

RESULTS = Path(__file__).resolve().parents[1] / "results"
#: env -> (its env_config as the results files write it, the ablation's two files, the paper's DQN file)
ENVS = {
    "BitFlip-8": ("n_bits=8", ["dqn-bitflip-ablation-8-local", "dqn-bitflip-ablation-shared-8-local"],
                  "dqn-bitflip-local"),
    "BitFlip-16": ("n_bits=16", ["dqn-bitflip-ablation-16-local", "dqn-bitflip-ablation-shared-16-local"],
                   "dqn-bitflip-local"),  # the paper's runs stop at 8 bits: no joint-action rows, no share
    "Multi-CartPole-4": ("max_episode_steps=200, num_cartpoles=4",
                         ["dqn-multi-cartpole-ablation-4-local", "dqn-multi-cartpole-ablation-shared-4-local"],
                         "dqn-multi-cartpole-local"),
    "Multi-CartPole-8": ("max_episode_steps=200, num_cartpoles=8",
                         ["dqn-multi-cartpole-ablation-8-local", "dqn-multi-cartpole-ablation-shared-8-local"],
                         "dqn-multi-cartpole-local"),
}
#: (row label, action, graph, sharing, exploration) in the table's order
ROWS = [("factored masked", "MultiDiscrete", "the env's", "none", "per component"),
        ("factored shared", "MultiDiscrete", "the env's", "shared", "per component"),
        ("branching", "MultiDiscrete", "dense", "none", "per component"),
        ("factored masked, joint exploration", "MultiDiscrete", "the env's", "none", "joint"),
        ("branching, joint exploration", "MultiDiscrete", "dense", "none", "joint"),
        ("factored (the paper's)", "joint Discrete", "the env's", "none", "joint (RLlib's)"),
        ("factored (the paper's), rerun here", "joint Discrete", "the env's", "none", "joint (RLlib's)"),
        ("ordinary", "joint Discrete", "dense", "—", "joint (RLlib's)")]
#: factor -> (what it compares, the row with it, the row without it)
FACTORS = [("the graph, exploring per component", "factored masked", "branching"),
           ("the graph, exploring jointly", "factored masked, joint exploration", "branching, joint exploration"),
           ("sharing", "factored shared", "factored masked"),
           ("per-component exploration, factored", "factored masked", "factored masked, joint exploration"),
           ("per-component exploration, branching", "branching", "branching, joint exploration"),
           ("the joint action's path (factored, joint exploration)", "factored (the paper's)",
            "factored masked, joint exploration"),
           ("the joint action's path, rerun here", "factored (the paper's), rerun here",
            "factored masked, joint exploration")]
#: the paper's factored runs made again on this session's machine, where a suite's file was made on another
#: (benchmarks/RESULTS.md, "Repeatable from the same seeds")
RERUN_HERE = {"BitFlip-8": "dqn-bitflip-8-factored-here"}


def row_label(variant: str, mode: str, setting: str, joint_action: bool) -> str:
    """The table's row for a trial of the ablation's files (``joint_action`` False) or the paper's (True)."""
    if joint_action:
        return "factored (the paper's)" if variant == "factored" else "ordinary"
    joint = "exploration='joint'" in str(setting)
    if variant == "factored" and mode == "shared":
        return "factored shared"
    name = "factored masked" if variant == "factored" else "branching"
    return f"{name}, joint exploration" if joint else name


def finals(env: str, seeds: list[int] | None) -> dict[str, pd.DataFrame]:
    """Row label -> its trials in seed order: each one's final return (its last report), its peak return and the
    largest Q value it reached, at ``seeds`` (None: the ablation's)."""
    from rllib_factored.results.analysis import last_reports, load_results

    env_config, ablation, paper = ENVS[env]
    parts = []
    files = [*((a, False, "") for a in ablation), (paper, True, "")]
    if env in RERUN_HERE:
        files.append((RERUN_HERE[env], True, ", rerun here"))
    for name, joint_action, suffix in files:
        path = RESULTS / f"{name}.csv.gz"
        if not path.is_file():
            continue
        df = load_results([path])
        df = df[df["env_config"] == env_config]
        last = last_reports(df).set_index("trial")
        by_trial = df.groupby("trial")
        last = last.assign(peak=by_trial["episode_return"].max(), q_max=by_trial["q_max"].max(),
                           row=[row_label(v, m, s, joint_action) + suffix
                                for v, m, s in zip(last["variant"], last["mode"], last["setting"])]).reset_index()
        parts.append(last)
    if not parts:
        return {}
    table = pd.concat(parts, ignore_index=True)
    if seeds is None:  # the ablation's seeds
        ablation_rows = table[~table["row"].str.startswith(("factored (the paper's)", "ordinary"))]
        seeds = sorted(ablation_rows["seed"].unique()) if len(ablation_rows) else None
    if seeds is not None:
        table = table[table["seed"].isin(seeds)]
    table = table.sort_values("seed")
    return {row: table.loc[table["row"] == row, ["seed", "episode_return", "peak", "q_max"]].reset_index(drop=True)
            for row, *_ in ROWS if (table["row"] == row).any()}


def fallen_back(trials: pd.DataFrame) -> str:
    """How many seeds end below half their own peak (a peak above zero: one that never rose cannot fall back), and
    the largest Q value each of those reached."""
    fell = trials[(trials["peak"] > 0) & (trials["episode_return"] < trials["peak"] / 2)]
    q = f" (largest Q {', '.join(f'{v:,.0f}' if v >= 100 else f'{v:.3g}' for v in fell['q_max'])})" if len(fell) else ""
    return f"{len(fell)} of {len(trials)}{q}"


def report(seeds: list[int] | None) -> None:
    from rllib_factored.results.seed_stats import iqm_interval

    for env in ENVS:
        trials = finals(env, seeds)
        scores = {row: t["episode_return"].to_numpy(float) for row, t in trials.items()}
        if not scores:
            print(f"## {env}: no results yet\n")
            continue
        print(f"## {env} (20,000 steps)\n")
        print("| variant | action | graph | sharing | exploration | final return | median | each seed (0, 1, ...) | "
              "IQM [95% interval] | fall back below half their peak |")
        print("|---|---|---|---|---|---|---|---|---|---|")
        for label, action, graph, sharing, exploration in ROWS:
            if label not in scores:
                print(f"| {label} | {action} | {graph} | {sharing} | {exploration} | not run | | | | |")
                continue
            x = scores[label]
            point, low, high = iqm_interval([x])
            spread = f" ± {x.std(ddof=1):.2f}" if len(x) > 1 else ""
            print(f"| {label} | {action} | {graph} | {sharing} | {exploration} | {x.mean():.2f}{spread} | "
                  f"{np.median(x):.2f} | {', '.join(f'{v:.2f}' for v in x)} | {point:.2f} [{low:.2f}, {high:.2f}] | "
                  f"{fallen_back(trials[label])} |")
        print()
        both = {"factored (the paper's)", "ordinary"} <= scores.keys()
        gain = scores["factored (the paper's)"].mean() - scores["ordinary"].mean() if both else None
        median_gain = np.median(scores["factored (the paper's)"]) - np.median(scores["ordinary"]) if both else None
        print("| factor | with | without | difference of means | of medians |" + (
            " share of the paper's factored gain over ordinary (means; medians) |" if both else ""))
        print("|---|---|---|---|---|" + ("---|" if both else ""))
        for factor, with_, without in FACTORS:
            if with_ in scores and without in scores:
                d = scores[with_].mean() - scores[without].mean()
                m = np.median(scores[with_]) - np.median(scores[without])
                share = f" {d / gain:.0%}; {m / median_gain:.0%} |" if both else ""
                print(f"| {factor} | {with_} | {without} | {d:+.2f} | {m:+.2f} |{share}")
        print()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("report", help="the ablation's table and what each factor buys")
    p.add_argument("--seeds", type=int, nargs="+", help="the seeds every row is read at (default: the ablation's)")
    args = parser.parse_args()
    report(args.seeds)


if __name__ == "__main__":
    main()
