"""Beyond the paper: the graph screen (one test per output) on the RDDL instances the full check is too slow for.

    python benchmarks/studies/graph_screen.py run [--envs ...] [--sizes 5000] [--seeds 0] [--full]
                                              [--out benchmarks/results/graph-screen.csv] [--resume]
    python benchmarks/studies/graph_screen.py report [--csv benchmarks/results/graph-screen.csv]
    python benchmarks/studies/graph_screen.py cost [--envs ...] [--steps 5]

``run`` collects N transitions of a random policy per (env, N, seed) and screens the env's own transition graph (the
one read from its RDDL file) with :func:`rllib_factored.discovery.graph_screen.screen_graph`'s defaults; one row per run: the
outputs screened and flagged, the edges named missing, the models fit and the screen's wall time. The edge-by-edge
check of the same transitions (:func:`rllib_factored.discovery.discovery.check_graph`, what ``rllib graph check`` does without
``--screen``) is read from graph_discovery.py's saved discovery where there is one (its wall time from that run), or,
with ``--full``, fit in the same process after the screen: its missing edges and wall time beside the screen's.
``--resume`` skips the (env, N, seed) rows the CSV has. ``report`` prints the table of RESULTS.md. ``cost`` times one
gradient step (a minibatch of 256, forward, backward and Adam) of the screen's models and of the edge-by-edge check's,
in one process, per env: the ratio of the two is the speed-up a fit of as many steps gets.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from graph_discovery import DISCOVERIES, each_new_row
from graph_discovery import ENVS as RECOVERY_ENVS

#: The RDDL suite's other instances: each discrete domain's largest official one, and this project's "1-half" files
#: (instance 1 with max-nondef-actions raised to 5: more actions at once in the random data).
ENVS = {**RECOVERY_ENVS,
        **{f"rddl-{name}-10": ("rllib_factored/RDDL-v0", {"domain": domain, "instance": "10"})
           for name, domain in (("sysadmin", "SysAdmin_MDP_ippc2011"),
                                ("academic-advising", "AcademicAdvising_MDP_ippc2014"),
                                ("traffic", "Traffic_MDP_ippc2014"), ("game-of-life", "GameOfLife_MDP_ippc2011"))},
        **{f"rddl-{name}-1-half": ("rllib_factored/RDDL-v0", {"domain": domain, "instance": "1-half"})
           for name, domain in (("sysadmin", "SysAdmin_MDP_ippc2011"),
                                ("academic-advising", "AcademicAdvising_MDP_ippc2014"))}}
FIELDS = ["env", "n", "seed", "input_groups", "outputs", "screened", "exact", "exact_over_line", "flagged", "missing",
          "models", "seconds", "full_models", "full_missing", "full_seconds", "full_source"]
DEFAULT_CSV = Path(__file__).resolve().parents[1] / "results" / "graph-screen.csv"
DECOYS_FULL = 6  # check_graph's default decoys


def screen(env_name: str, n: int, seed: int, full: bool) -> dict:
    import rllib_factored  # noqa: F401  (registers the envs)
    from rllib_factored.discovery.discovery import Discovery, check_graph
    from rllib_factored.discovery.graph_screen import screen_graph
    from rllib_factored.envs.access import env_graph
    from rllib_factored.models.transitions import Transitions

    env, config = ENVS[env_name]
    data = Transitions.collect(env, n, config, seed=seed)
    graph = env_graph(env, config, "transition")
    found = screen_graph(graph, data, seed=seed)
    flagged = found.outputs[found.outputs.flagged].output
    screened = found.outputs[found.outputs.outside > 0]
    row = {"env": env_name, "n": n, "seed": seed, "input_groups": len(graph.inputs), "outputs": len(graph.outputs),
           "screened": len(screened), "exact": int(screened.exact.sum()),
           "exact_over_line": " ".join(screened.output[screened.exact & (screened.p_value < found.alpha / len(screened))
                                                       & (screened.gain - screened.null >= screened.line)]),
           "flagged": " ".join(flagged),
           "missing": " ".join(f"{r.output}<-{r.input}" for r in found.missing.itertuples()),
           "models": found.models, "seconds": round(found.seconds, 1)}
    saved = DISCOVERIES / f"{env_name}-{n}-seed{seed}.json.gz"  # graph_discovery.py's fit of the same transitions
    if full or saved.is_file():
        check = check_graph(graph, data, seed=seed) if full else Discovery.load(saved).check(graph)
        row.update(full_models=len(graph.outputs) * (1 + len(graph.inputs) + DECOYS_FULL),
                   full_missing=" ".join(f"{r.output}<-{r.input}" for r in check.missing.itertuples()),
                   full_seconds=round(check.discovery.seconds, 1), full_source="refit" if full else saved.name)
    return row


def step_seconds(env_name: str, steps: int) -> dict:
    """Seconds per gradient step of the screen's models and of the edge-by-edge check's, on the env's own graph."""
    import time

    import torch

    import rllib_factored  # noqa: F401  (registers the envs)
    from rllib_factored.discovery import discovery, held_out
    from rllib_factored.discovery.graph_screen import screen_models
    from rllib_factored.envs.access import env_graph
    from rllib_factored.models.transitions import Transitions

    env, config = ENVS[env_name]
    data = Transitions.collect(env, 300, config, seed=0)
    graph = env_graph(env, config, "transition")
    dense = discovery.transition_groups(graph, data)
    wide, _, sees = screen_models(graph, dense, data, 3, seed=0)
    copied = [list(dense.inputs[g]) for g in discovery._spread(dense, DECOYS_FULL)]
    full, _ = held_out.with_decoys(dense, data, copied, 0)
    nets = {"screen": (held_out.CandidateModels(wide, (32, 32), 0, sees, copies=3), wide.n_inputs),
            "full": (held_out.CandidateModels(full, (32, 32), 0), full.n_inputs)}
    row = {"env": env_name}
    for name, (net, width) in nets.items():
        optimizer, x = torch.optim.Adam(net.parameters(), lr=3e-3), torch.randn(256, width)
        for i in range(1 + steps):  # the first step warms up
            if i == 1:
                start = time.perf_counter()
            optimizer.zero_grad()
            net(x).pow(2).mean().backward()
            optimizer.step()
        row[f"{name}_models"] = net.shape[0] * net.shape[1]
        row[f"{name}_s"] = (time.perf_counter() - start) / steps
    return row


def main_cost(args) -> None:
    for env in args.envs:
        r = step_seconds(env, args.steps)
        print(f"{env:25s} screen: {r['screen_models']:>6,} models, {r['screen_s'] * 1000:7.0f} ms a step; edge by "
              f"edge: {r['full_models']:>6,} models, {r['full_s'] * 1000:7.0f} ms a step; "
              f"{r['full_s'] / r['screen_s']:.1f}x", flush=True)


def main_run(args) -> None:
    for env, n, seed, write in each_new_row(args.out, args.resume, FIELDS, args.envs, args.sizes, args.seeds):
        row = screen(env, n, seed, args.full)
        write(row)
        print(f"{env:25s} N={n:>6,} seed {seed}: {row['screened']} outputs screened, flagged: "
              f"{row['flagged'] or '-'}; missing: {row['missing'] or '-'}; {row['seconds']:.0f} s"
              + (f"; full check: missing {row['full_missing'] or '-'}, {row['full_seconds']:.0f} s"
                 if args.full else ""), flush=True)


def main_report(args) -> None:
    import pandas as pd

    rows = pd.read_csv(args.csv, keep_default_na=False)
    print("| env | N | seed | input groups | outputs screened | models | exact from parents (over the line) | "
          "flagged | missing | s | edge by edge: models, missing, s |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows.itertuples():
        full = (f"{int(r.full_models):,}, {r.full_missing or 'none'}, {float(r.full_seconds):.0f}"
                + (" (saved)" if r.full_source != "refit" else "") if str(r.full_seconds) else "not run")
        print(f"| {r.env} | {r.n:,} | {r.seed} | {r.input_groups} | {r.screened} | {r.models:,} | "
              f"{r.exact} ({r.exact_over_line or 'none'}) | {r.flagged or 'none'} | {r.missing or 'none'} | "
              f"{r.seconds:.0f} | {full} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)
    run = commands.add_parser("run")
    run.add_argument("--envs", nargs="+", choices=list(ENVS), default=[e for e in ENVS if e not in RECOVERY_ENVS])
    run.add_argument("--sizes", nargs="+", type=int, default=[5000])
    run.add_argument("--seeds", nargs="+", type=int, default=[0])
    run.add_argument("--full", action="store_true", help="also check edge by edge, for the time and the verdicts")
    run.add_argument("--out", type=Path, default=DEFAULT_CSV)
    run.add_argument("--resume", action="store_true", help="skip the rows the CSV already has")
    commands.add_parser("report").add_argument("--csv", type=Path, default=DEFAULT_CSV)
    cost = commands.add_parser("cost")
    cost.add_argument("--envs", nargs="+", choices=list(ENVS), default=["rddl-sysadmin-1", "rddl-sysadmin-10"])
    cost.add_argument("--steps", type=int, default=5)
    args = parser.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    {"run": main_run, "report": main_report, "cost": main_cost}[args.command](args)


if __name__ == "__main__":
    main()
