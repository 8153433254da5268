"""Beyond the paper: `graph: discover` against the hand-written graph and the dense one, at equal env steps.

    rllib benchmark discover --preset local --save benchmarks/results      # the discovered trials (4 experiments)
    python benchmarks/studies/discover_vs_hand.py                          # the table, from the kept curves

Each discover experiment is a figure's experiment at one env size with ``graph: discover`` (rllib_factored/
benchmark.py, ``DISCOVER_STEPS``: the random transitions it collects, counted in its budget). Its hand-written and
dense rows are that figure's own runs, at the same budget, seeds and values, read from the curves kept in
benchmarks/results (a longer run's curve read at the budget: ``analysis.stopped_at``); MCTS's hand-written row is
the discover suite's own twin (``HAND_WRITTEN``), run beside the discovered trials at the same code. The final return is the last
report's mean episode return; the target is discovered >= 0.9 x hand-written, and above dense.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from rllib_factored.results.analysis import final_returns, load_results, stopped_at

RESULTS = Path(__file__).resolve().parents[1] / "results"
#: the variants as this table names them (the CSVs' ``factored`` is the hand-written graph here)
LABELS = {"factored": "hand-written", "ordinary": "dense (ordinary)", "branching": "dense (branching)"}
#: each discovered trial's discovery (its folder's discovery.json.gz), as ``<experiment>-seed<k>.json.gz``
DISCOVERIES = RESULTS / "discoveries" / "in-run"

# setting -> (discovered curves, [(curves of the hand-written and dense rows, the variants they give)], env
# config, budget); and the env each setting's discoveries are scored against
ENVS = {"DQN BitFlip-8": ("rllib_factored/BitFlip-v0", {"n_bits": 8}),
        "PPO Multi-CartPole-4": ("rllib_factored/MultiCartPole-v0", {"num_cartpoles": 4}),
        "MCTS Multi-CartPole-4": ("rllib_factored/MultiCartPole-v0", {"num_cartpoles": 4}),
        "DQN Multi-CartPole-8": ("rllib_factored/MultiCartPole-v0", {"num_cartpoles": 8})}
SETTINGS = {
    "DQN BitFlip-8": ("discover-dqn-bitflip-8-local", [("dqn-bitflip-local", ("factored", "ordinary")),
                                                       ("dqn-bitflip-branching-8-local", ("branching",))],
                      "n_bits=8", 20_000),
    "PPO Multi-CartPole-4": ("discover-ppo-multi-cartpole-4-local",
                             [("ppo-multi-cartpole-4-long", ("factored", "ordinary"))],
                             "max_episode_steps=1000, num_cartpoles=4", 200_000),
    "MCTS Multi-CartPole-4": ("discover-mcts-cartpole-4-local", [("hand-mcts-cartpole-4-local", ("factored",)),
                                                                 ("mcts-cartpole-long", ("ordinary",))],
                              "num_cartpoles=4", 5_000),
    "DQN Multi-CartPole-8": ("discover-dqn-multi-cartpole-8-local",
                             [("dqn-multi-cartpole-local", ("factored", "ordinary")),
                              ("dqn-multi-cartpole-branching-4-8-local", ("branching",))],
                             "max_episode_steps=200, num_cartpoles=8", 20_000),
}


def curves(name: str, env_config: str, budget: int) -> pd.DataFrame:
    df = load_results([RESULTS / f"{name}.csv.gz"])
    df = df[df.env_config == env_config]
    if df.empty:
        raise ValueError(f"{name}: no trials with env_config {env_config!r}")
    return stopped_at(df, budget) if df.env_steps.max() > budget * 1.05 else df


def table() -> pd.DataFrame:
    rows = []
    for setting, (found, others, env_config, budget) in SETTINGS.items():
        path = RESULTS / f"{found}.csv.gz"
        if not path.is_file():
            print(f"{setting}: {path.name} not run yet (rllib benchmark {found.removesuffix('-local')} --preset local)")
            continue
        frames = [curves(found, env_config, budget)]
        for name, variants in others:
            df = curves(name, env_config, budget)
            frames.append(df[df.variant.isin(variants)])
        finals = final_returns(pd.concat(frames, ignore_index=True)).set_index("variant")
        hand = finals.loc["factored", "mean"]
        for variant, r in finals.iterrows():
            rows.append({"setting": setting, "budget": budget, "variant": variant, "mean": r["mean"],
                         "std": r["std"], "seeds": int(r["count"]), "of_hand": r["mean"] / hand})
    return pd.DataFrame(rows)


def graphs_found(setting: str, found: str) -> str | None:
    """The setting's discoveries against the env's own transition graph: the mean precision and recall of the
    next-state and reward edges, and of the policy graph's edges (what a DQN or PPO trial trains with)."""
    from rllib_factored.discovery.discovery import Discovery, edges_of, recovery
    from rllib_factored.envs.access import env_graph
    from rllib_factored.graphs.graph import policy_graph

    files = sorted(DISCOVERIES.glob(f"{found}-seed*.json.gz"))
    if not files:
        return None
    env, env_config = ENVS[setting]
    truth, policy = env_graph(env, env_config, "transition"), env_graph(env, env_config, "policy")
    scores = [recovery(Discovery.load(f), truth, without=["done"]) for f in files]
    derived = [edges_of(policy_graph(Discovery.load(f).graph, unreached="all")) for f in files]
    exact = sum(d == edges_of(policy) for d in derived)
    return (f"  graphs found ({len(files)} seeds): next-state and reward edges precision "
            f"{sum(s['precision'] for s in scores) / len(scores):.2f}, recall {sum(s['recall'] for s in scores) / len(scores):.2f}; "
            f"the policy graph derived from it is the env's in {exact} of {len(files)}")


def main() -> None:
    df = table()
    for setting, group in df.groupby("setting", sort=False):
        print(f"## {setting} ({group.budget.iloc[0]:,} env steps)")
        for r in group.itertuples():
            print(f"  {LABELS.get(r.variant, r.variant):<24} {r.mean:9.2f} ± {r.std:7.2f}  ({r.seeds} seeds)  {r.of_hand:5.2f} of hand-written")
        line = graphs_found(setting, SETTINGS[setting][0])
        if line:
            print(line)
        found = group.set_index("variant")
        if "discovered" in found.index:
            dense = found.drop(["discovered", "factored"], errors="ignore")["mean"].max()
            ratio = found.loc["discovered", "of_hand"]
            print(f"  target: discovered >= 0.9 of hand-written: {'met' if ratio >= 0.9 else 'not met'} ({ratio:.2f}); "
                  f"above dense ({dense:.2f}): {'yes' if found.loc['discovered', 'mean'] > dense else 'no'}")


if __name__ == "__main__":
    main()
