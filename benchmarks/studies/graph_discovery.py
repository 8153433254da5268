"""Beyond the paper: how well discovery recovers each env's hand-written transition graph from random-policy data.

    python benchmarks/studies/graph_discovery.py recover [--envs ...] [--sizes 1000 5000 20000] [--seeds 0 1 2 3 4]
                                                 [--out benchmarks/results/graph-recovery.csv] [--resume]
    python benchmarks/studies/graph_discovery.py report [--csv benchmarks/results/graph-recovery.csv]
    python benchmarks/studies/graph_discovery.py redecide [--csv benchmarks/results/graph-recovery.csv]

``recover`` collects N transitions of a random policy per (env, N, seed), runs
:func:`rllib_factored.discovery.discovery.discover` with its defaults over the env's own groups, and appends one row to the
CSV: edge precision and recall against the env's hand-written graph (identity edges left out), the same with the
``done`` edges left out too, the edges found and missed, and the wall time of the discovery (the first rows' include
the collection's second or so). Each discovery is saved under ``results/discoveries/`` and read back from there.
``--resume`` skips the (env, N, seed) rows the CSV has. ``report`` prints the table of RESULTS.md from the CSV.
``redecide`` rewrites every row of the CSV from its saved discovery by the current rule (``Discovery.decide``; a
fit where none is saved), after a change of the rule.
"""

from __future__ import annotations

import argparse
import csv
import os
from pathlib import Path

ENVS = {
    "multi-cartpole-4": ("rllib_factored/MultiCartPole-v0", {"num_cartpoles": 4}),
    "bitflip-8": ("rllib_factored/BitFlip-v0", {"n_bits": 8}),
    "simple-taxi": ("rllib_factored/SimpleTaxi-v0", {}),
    "multi-cartpole-8": ("rllib_factored/MultiCartPole-v0", {"num_cartpoles": 8}),
    # IPPC domains: the truth is the graph read from the RDDL file (rllib_factored/envs/rddl.py)
    "rddl-sysadmin-1": ("rllib_factored/RDDL-v0", {"domain": "SysAdmin_MDP_ippc2011", "instance": "1"}),
    "rddl-academic-advising-1": ("rllib_factored/RDDL-v0", {"domain": "AcademicAdvising_MDP_ippc2014",
                                                             "instance": "1"}),
    "rddl-traffic-1": ("rllib_factored/RDDL-v0", {"domain": "Traffic_MDP_ippc2014", "instance": "1"}),
    "rddl-game-of-life-1": ("rllib_factored/RDDL-v0", {"domain": "GameOfLife_MDP_ippc2011", "instance": "1"}),
    "rddl-power-gen-1": ("rllib_factored/RDDL-v0", {"domain": "PowerGen_ippc2023", "instance": "1"}),  # a real action
}
FIELDS = ["env", "n", "seed", "precision", "recall", "precision_no_done", "recall_no_done", "edges_found",
          "edges_true", "extra", "missing", "seconds"]
DEFAULT_CSV = Path(__file__).resolve().parents[1] / "results" / "graph-recovery.csv"
#: Each (env, N, seed)'s Discovery (graph and scores), so a reader can re-check a row and other benchmarks reuse it.
DISCOVERIES = Path(__file__).resolve().parents[1] / "results" / "discoveries"


def discovered(env_name: str, n: int, seed: int):
    """(the transitions, the Discovery) of the env's N random-policy transitions of this seed, over its own groups
    with discover's defaults; the Discovery is read from DISCOVERIES where an earlier run saved it (this
    benchmark's, or wrong_graph.py's, which learns with the same seeds' graphs and checks graphs against them) and
    decided again by the current rule, with no refit (saved back where that changed it)."""
    import rllib_factored  # noqa: F401  (registers the envs)
    from rllib_factored.discovery.discovery import Discovery, discover
    from rllib_factored.envs.access import env_graph
    from rllib_factored.models.transitions import Transitions

    env, config = ENVS[env_name]
    data = Transitions.collect(env, n, config, seed=seed)
    path = DISCOVERIES / f"{env_name}-{n}-seed{seed}.json.gz"
    if path.is_file():
        saved = Discovery.load(path)
        found = saved.decide(transitions=data)  # the current rule on the saved scores: no refit
        if found.edges.equals(saved.edges):
            return data, found
    else:
        found = discover(data, env_graph(env, config, "transition"), seed=seed)
    path.parent.mkdir(parents=True, exist_ok=True)
    part = path.with_name(f"{path.name}.{os.getpid()}.gz")  # whole or absent, with two benchmarks running
    found.save(part)
    part.replace(path)
    return data, found


def recover(env_name: str, n: int, seed: int) -> dict:
    from rllib_factored.discovery.discovery import edges_of, recovery
    from rllib_factored.envs.access import env_graph

    env, config = ENVS[env_name]
    _, found = discovered(env_name, n, seed)
    truth = env_graph(env, config, "transition")
    seconds = found.seconds
    every, no_done = recovery(found, truth), recovery(found, truth, without=["done"])
    done_missed = sum(o == "done" for o, _ in every["missing"])
    return {"env": env_name, "n": n, "seed": seed, "precision": round(every["precision"], 4),
            "recall": round(every["recall"], 4), "precision_no_done": round(no_done["precision"], 4),
            "recall_no_done": round(no_done["recall"], 4),
            "edges_found": len(every["extra"]) + len(edges_of(truth)) - len(every["missing"]),
            "edges_true": len(edges_of(truth)), "extra": " ".join(f"{o}<-{i}" for o, i in every["extra"]),
            "missing": " ".join(f"{o}<-{i}" for o, i in no_done["missing"]) + (f" +{done_missed} done" if done_missed
                                                                               else ""),
            "seconds": round(seconds, 1)}


def each_new_row(out: Path, resume: bool, fields: list[str], envs, sizes, seeds):
    """The (env, N, seed) runs the CSV ``out`` lacks (every one without ``resume``, which starts it afresh), each
    with a function that appends its row to the CSV at once: a run cut short keeps every row it finished."""
    done = set()
    if resume and out.is_file():
        with out.open() as f:
            done = {(r["env"], int(r["n"]), int(r["seed"])) for r in csv.DictReader(f)}
    out.parent.mkdir(parents=True, exist_ok=True)
    new = not out.is_file() or not resume
    with out.open("w" if new else "a", newline="") as f:
        writer = csv.DictWriter(f, fields)
        if new:
            writer.writeheader()

        def write(row: dict) -> None:
            writer.writerow(row)
            f.flush()

        for env in envs:
            for n in sizes:
                for seed in seeds:
                    if (env, n, seed) not in done:
                        yield env, n, seed, write


def main_recover(args) -> None:
    for env, n, seed, write in each_new_row(args.out, args.resume, FIELDS, args.envs, args.sizes, args.seeds):
        row = recover(env, n, seed)
        write(row)
        print(f"{env:17s} N={n:>6,} seed {seed}: precision {row['precision']:.2f} recall "
              f"{row['recall']:.2f} (without done: {row['precision_no_done']:.2f} / "
              f"{row['recall_no_done']:.2f}), {row['seconds']:.0f} s; extra: {row['extra'] or '-'}", flush=True)


def main_redecide(args) -> None:
    with args.csv.open(newline="") as f:
        rows = list(csv.DictReader(f))
    saved = lambda r: (DISCOVERIES / f"{r['env']}-{r['n']}-seed{r['seed']}.json.gz").is_file()
    for i in sorted(range(len(rows)), key=lambda i: not saved(rows[i])):  # the refits last
        old, rows[i] = rows[i], recover(rows[i]["env"], int(rows[i]["n"]), int(rows[i]["seed"]))
        print(f"{old['env']:17s} N={int(old['n']):>6,} seed {old['seed']}: recall without done "
              f"{float(old['recall_no_done']):.2f} -> {rows[i]['recall_no_done']:.2f}, precision "
              f"{float(old['precision']):.2f} -> {rows[i]['precision']:.2f}", flush=True)
    part = args.csv.with_name(f"{args.csv.name}.{os.getpid()}")
    with part.open("w", newline="") as f:
        writer = csv.DictWriter(f, FIELDS)
        writer.writeheader()
        writer.writerows(rows)
    part.replace(args.csv)


def main_report(args) -> None:
    import pandas as pd

    rows = pd.read_csv(args.csv)
    rows["order"] = rows.env.map(list(ENVS).index)
    table = rows.sort_values(["order", "n"]).groupby(["env", "n"], sort=False).agg(
        seeds=("seed", "count"), precision=("precision", "mean"), recall=("recall", "mean"),
        precision_no_done=("precision_no_done", "mean"), recall_no_done=("recall_no_done", "mean"),
        min_recall_no_done=("recall_no_done", "min"), seconds=("seconds", "mean"))
    print("| env | N | seeds | precision | recall | precision, no done | recall, no done (worst seed) | s per run |")
    print("|---|---|---|---|---|---|---|---|")
    for (env, n), r in table.iterrows():
        print(f"| {env} | {n:,} | {int(r.seeds)} | {r.precision:.2f} | {r.recall:.2f} | {r.precision_no_done:.2f} | "
              f"{r.recall_no_done:.2f} ({r.min_recall_no_done:.2f}) | {r.seconds:.0f} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)
    rec = commands.add_parser("recover")
    rec.add_argument("--envs", nargs="+", choices=list(ENVS), default=list(ENVS))
    rec.add_argument("--sizes", nargs="+", type=int, default=[1000, 5000, 20000])
    rec.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2, 3, 4])
    rec.add_argument("--out", type=Path, default=DEFAULT_CSV)
    rec.add_argument("--resume", action="store_true", help="skip the rows the CSV already has")
    for name in ("report", "redecide"):
        commands.add_parser(name).add_argument("--csv", type=Path, default=DEFAULT_CSV)
    args = parser.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    {"recover": main_recover, "report": main_report, "redecide": main_redecide}[args.command](args)


if __name__ == "__main__":
    main()
