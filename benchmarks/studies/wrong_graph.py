"""Beyond the paper: learning with a discovered graph, and the cost of a wrong graph.

    python benchmarks/studies/wrong_graph.py dqn-bitflip   [--variants ...] [--seeds 0 1 2 3 4] [--resume]
    python benchmarks/studies/wrong_graph.py mcts-cartpole [--variants ...] [--seeds 0 1 2 3 4] [--resume]
    python benchmarks/studies/wrong_graph.py report [--csv ...] [--plot docs/plots/wrong-graph.png]

Each experiment is a RESULTS.md row run again with another graph, at that row's budget and the tuned example's
values: factored DQN on BitFlip-8 (``tuned_examples/bitflip_dqn.yaml``, 20,000 steps; its graph is the Q-function's
over the 8 flips) and Factored MCTS on Multi-CartPole-4 (``tuned_examples/mcts_cartpole.yaml`` at the suite's
``local`` 5,000 steps; its graph is the transition graph). The variants:

  hand        the env's own graph                 dense       the ordinary NN (the graph made dense)
  discovered  discovered from 5,000 random-policy transitions of the same seed (DQN: the policy graph derived
              from it by rllib_factored.graphs.graph.policy_graph): graph_discovery.py's discovery of that (env, N, seed),
              read from results/discoveries/ where that has run
  drop-P      the env's graph with a fraction P of its edges dropped (never an output's last), one corruption per
              seed (numpy's generator seeded with the seed)
  add-P       the same number of false edges added instead

Every run is a real training in this process (Ray started with 1 CPU); one row per run goes to the CSV: the
final return (the last iteration's mean episode return), the mean of the last three, the number of edges
dropped/added, and whether ``check_graph`` on the same 5,000 transitions flags each dropped edge (the discovered
variant's fit checks the graph: ``Discovery.check``; DQN's Q graph is a policy graph, checked against the one the
discovered transition graph gives). A run that ends fills in the flags of rows that lack them.
``--resume`` skips the (variant, seed) rows the CSV has. A discovered graph that is the hand-written one (so its
run would be the ``hand`` run of that seed again) gets that run's row, marked ``same_as: hand``.
"""

from __future__ import annotations

import argparse
import csv
import os
import time
from pathlib import Path

import numpy as np
from graph_discovery import discovered

RESULTS = Path(__file__).resolve().parents[1] / "results"
EXAMPLES = Path(__file__).resolve().parents[2] / "tuned_examples"
FRACTIONS = (0.1, 0.25, 0.5)
VARIANTS = ["hand", "discovered", "dense", *[f"{k}-{p}" for k in ("drop", "add") for p in FRACTIONS]]
EXPERIMENTS = {
    "dqn-bitflip": dict(file="bitflip_dqn.yaml", env="rllib_factored/BitFlip-v0", env_config={"n_bits": 8},
                        kind="policy", steps=20_000, discovered_as="bitflip-8"),
    "mcts-cartpole": dict(file="mcts_cartpole.yaml", env="rllib_factored/MultiCartPole-v0",
                          env_config={"num_cartpoles": 4}, kind="transition", steps=5_000,
                          discovered_as="multi-cartpole-4"),
}
FIELDS = ["experiment", "variant", "seed", "final_return", "last3_return", "edges_changed", "flagged", "seconds",
          "same_as"]


def corrupt(graph, fraction: float, add: bool, rng: np.random.Generator):
    """``graph`` with round(fraction x its edges) edges dropped (never an output's last) or false ones added."""
    import dataclasses

    edges = [(o, p) for o, parents in graph.parents.items() for p in parents]
    k = max(1, round(fraction * len(edges)))
    parents = {o: list(p) for o, p in graph.parents.items()}
    if add:
        absent = [(o, i) for o in graph.outputs for i in graph.inputs if i not in parents[o]]
        chosen = [absent[j] for j in rng.choice(len(absent), size=k, replace=False)]
        for o, i in chosen:
            parents[o].append(i)
    else:
        chosen = []
        for j in rng.permutation(len(edges)):
            o, p = edges[j]
            if len(chosen) < k and len(parents[o]) > 1:
                parents[o].remove(p)
                chosen.append((o, p))
    order = list(graph.inputs)
    parents = {o: sorted(p, key=order.index) for o, p in parents.items()}
    return dataclasses.replace(graph, parents=parents, sharing=None), chosen


def graph_for(name: str, variant: str, seed: int):
    """(the graph of this variant as the experiment's graph key wants it, the edges changed)."""
    from rllib_factored.envs.access import env_graph
    from rllib_factored.graphs.graph_source import graph_of_kind

    spec = EXPERIMENTS[name]
    own = env_graph(spec["env"], spec["env_config"], spec["kind"])
    if variant in ("hand", "dense"):
        return own, []
    if variant == "discovered":
        return graph_of_kind(discovered(spec["discovered_as"], 5000, seed)[1].graph, spec["kind"]), []
    kind, fraction = variant.split("-")
    return corrupt(own, float(fraction), kind == "add", np.random.default_rng(seed))


def same_network(a, b) -> bool:
    """Whether two graphs build the same network in these experiments: the same edges (sharing classes aside: the
    tuned examples run the default ``masked`` mode, which has none), so the same seed's run is the same run."""
    import dataclasses

    return dataclasses.replace(a, sharing=None) == dataclasses.replace(b, sharing=None)


def run(name: str, variant: str, seed: int) -> dict:
    import ray

    import rllib_factored  # noqa: F401
    from rllib_factored.run.experiment import load_file

    spec = EXPERIMENTS[name]
    start = time.perf_counter()
    graph, changed = graph_for(name, variant, seed)
    if name == "dqn-bitflip":
        overrides = {"env_config": {"n_bits": 8, "joint_action": True}, "seed": seed,
                     "model_config": {"dense": variant == "dense", "graph": graph.to_dict()}}
    else:
        overrides = {"env_config": spec["env_config"], "seed": seed, "dense": variant == "dense",
                     "graph": graph.to_dict()}
    experiment = load_file(EXAMPLES / spec["file"], overrides=overrides)[0]
    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    try:
        if isinstance(experiment.config, dict):  # FactoredMCTS: a Tune Trainable of a plain config
            algo = experiment.trainable(config=experiment.config)
        else:
            (config,) = experiment.trial_configs()
            algo = config.build_algo()
        returns = []
        while True:
            result = algo.train()
            ret = result.get("env_runners", {}).get("episode_return_mean",
                                                    result.get("env_runners/episode_return_mean"))
            returns.append(np.nan if ret is None else float(ret))
            steps = result.get("num_env_steps_sampled_lifetime", 0)
            if steps >= spec["steps"]:
                break
        algo.stop()
    finally:
        ray.shutdown()
    return {"experiment": name, "variant": variant, "seed": seed, "final_return": round(returns[-1], 4),
            "last3_return": round(float(np.nanmean(returns[-3:])), 4),
            "edges_changed": " ".join(f"{o}<-{i}" for o, i in changed), "flagged": flags(name, variant, seed),
            "seconds": round(time.perf_counter() - start, 1), "same_as": ""}


def flags(name: str, variant: str, seed: int) -> str:
    """For a drop variant, how many of its dropped edges ``check_graph`` flags as missing ("k/n"), from the
    discovery on the same 5,000 transitions as the discovered variant's (a policy graph is checked against the
    one the discovered transition graph gives); "" for the other variants."""
    if not variant.startswith("drop"):
        return ""
    graph, changed = graph_for(name, variant, seed)
    check = discovered(EXPERIMENTS[name]["discovered_as"], 5000, seed)[1].check(graph)
    missing = set(zip(check.missing.output, check.missing.input))
    return f"{sum(e in missing for e in changed)}/{len(changed)}"


def main_run(args) -> None:
    out = args.out or RESULTS / f"wrong-graph-{args.command}.csv"
    rows = {}
    if args.resume and out.is_file():
        with out.open() as f:
            reader = csv.DictReader(f)
            rows = {(r["variant"], int(r["seed"])): r for r in reader}
        if reader.fieldnames != FIELDS:  # a CSV from before a column was added: rewritten with it empty
            with out.open("w", newline="") as f:
                writer = csv.DictWriter(f, FIELDS, restval="")
                writer.writeheader()
                writer.writerows(rows.values())
    new = not (args.resume and out.is_file())
    out.parent.mkdir(parents=True, exist_ok=True)
    with out.open("w" if new else "a", newline="") as f:
        writer = csv.DictWriter(f, FIELDS)
        if new:
            writer.writeheader()
        for seed in args.seeds:
            for variant in args.variants:
                if (variant, seed) in rows:
                    continue
                hand = rows.get(("hand", seed))
                if variant == "discovered" and hand and same_network(graph_for(args.command, variant, seed)[0],
                                                                     graph_for(args.command, "hand", seed)[0]):
                    row = {**hand, "variant": variant, "final_return": float(hand["final_return"]),
                           "last3_return": float(hand["last3_return"]), "edges_changed": "", "flagged": "",
                           "seconds": 0.0, "same_as": "hand"}
                else:
                    row = run(args.command, variant, seed)
                rows[(variant, seed)] = row
                writer.writerow(row)
                f.flush()
                print(f"{args.command} {variant:10s} seed {seed}: final {row['final_return']:.3f} "
                      f"(last 3: {row['last3_return']:.3f}), {row['seconds']:.0f} s {row['flagged']}", flush=True)
    unflagged = [r for r in rows.values() if r["variant"].startswith("drop") and not r["flagged"]]
    for r in unflagged:  # rows run before the check covered this experiment's graphs
        r["flagged"] = flags(args.command, r["variant"], int(r["seed"]))
        print(f"{args.command} {r['variant']:10s} seed {r['seed']}: check_graph flags {r['flagged']}", flush=True)
    if unflagged:
        with out.open("w", newline="") as f:
            writer = csv.DictWriter(f, FIELDS, restval="")
            writer.writeheader()
            writer.writerows(rows.values())


def main_report(args) -> None:
    import pandas as pd

    if args.plot is not None:
        plot(args.csv, args.plot)
    for path in args.csv:
        rows = pd.read_csv(path).sort_values("seed", kind="stable")  # per seed in seed order, however they ran
        checked = rows.flagged.map(lambda v: isinstance(v, str)).any()  # MCTS runs check the dropped edges
        print(f"{path}:")
        print("| variant | seeds | final return | per seed |" + (" check_graph flags the dropped edges |" if checked else ""))
        print("|---|---|---|---|" + ("---|" if checked else ""))
        same = rows.get("same_as", pd.Series("", index=rows.index)).astype(object).fillna("")
        for variant, r in rows.groupby("variant", sort=False):
            flags = ", ".join(str(v) for v in r.flagged if isinstance(v, str)) or "—"
            reused = same[r.index]
            if (reused != "").any():  # rows that are another variant's run: its graph was the same
                variant += f" ({(reused != '').sum()} of {len(r)}: the {reused[reused != ''].iloc[0]} graph, its run)"
            print(f"| {variant} | {len(r)} | {r.final_return.mean():.2f} ± {r.final_return.std():.2f} | "
                  f"{', '.join(f'{v:.2f}' for v in r.final_return)} |" + (f" {flags} |" if checked else ""))


def plot(paths, out: Path) -> None:
    """Final return against the fraction of edges dropped or added, one panel per experiment, mean ± std over
    seeds, the env's own graph (and the dense one, where run) as lines across."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pandas as pd

    fig, axes = plt.subplots(1, len(paths), figsize=(5.5 * len(paths), 3.8), squeeze=False)
    for ax, path in zip(axes[0], paths):
        rows = pd.read_csv(path)
        for kind, color in (("drop", "tab:red"), ("add", "tab:blue")):
            part = rows[rows.variant.str.startswith(kind)].copy()
            part["p"] = part.variant.str.split("-").str[1].astype(float)
            stats = part.groupby("p").final_return.agg(["mean", "std", "count"])
            ax.errorbar(stats.index, stats["mean"], yerr=stats["std"].fillna(0), marker="o", capsize=3,
                        color=color, label=f"{kind} a fraction p of the edges")
        for variant, style in (("hand", "-"), ("discovered", ":"), ("dense", "--")):
            part = rows[rows.variant == variant].final_return
            if len(part):
                ax.axhline(part.mean(), color="0.3", ls=style, lw=1,
                           label=f"{variant} ({part.mean():.2f}, {len(part)} seeds)")
        ax.set_xlabel("p"), ax.set_ylabel("final return"), ax.set_title(Path(path).stem, fontsize=10)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    print(f"wrote {out}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)
    for name in EXPERIMENTS:
        sub = commands.add_parser(name)
        sub.add_argument("--variants", nargs="+", choices=VARIANTS, default=VARIANTS)
        sub.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2, 3, 4])
        sub.add_argument("--out", type=Path)
        sub.add_argument("--resume", action="store_true", help="skip the runs the CSV already has")
    rep = commands.add_parser("report")
    rep.add_argument("--csv", nargs="+", type=Path,
                     default=sorted(RESULTS.glob("wrong-graph-*.csv")))
    rep.add_argument("--plot", type=Path, help="draw final return against p here (PNG)")
    args = parser.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    main_report(args) if args.command == "report" else main_run(args)


if __name__ == "__main__":
    main()
