"""Every instance of every IPPC MDP domain through ``rllib_factored/RDDL-v0``, as a new user would try them.

    python benchmarks/studies/rddl_domains.py run [--domains ...] [--out benchmarks/results/rddl-domains.csv] [--resume]
    python benchmarks/studies/rddl_domains.py report [--csv benchmarks/results/rddl-domains.csv]

``run`` takes each MDP domain of rddlrepository's IPPC 2011, 2014, 2018 and 2023 folders, and each of its instances,
through :func:`rllib_factored.envs.rddl.try_instance` (made through the registry, the transition and policy graphs
built, 200 random steps with finite rewards whose components sum to the reward): one CSV row per instance, its
outcome (``ok`` or the error's type and message) and what was read (the graph's source: the grounded CPFs, or the
lifted ones where pyRDDLGym's grounder cannot ground the domain). Each instance runs in a process of its own, held
to 8 GB and 30 minutes. ``--resume`` skips the instances the CSV has.
``report`` prints "N of M run end to end", per domain, and each failure's cause.
"""

from __future__ import annotations

import argparse
import csv
import json
import resource
import subprocess
import sys
import time
import warnings
from pathlib import Path

FIELDS = ["domain", "instance", "outcome", "graph", "observations", "actions", "rewards", "density",
          "policy_parents", "seconds"]
DEFAULT_CSV = Path(__file__).resolve().parents[1] / "results" / "rddl-domains.csv"
YEARS = ("ippc2011", "ippc2014", "ippc2018", "ippc2023")
MEMORY = 8 * 2 ** 30  # bytes of address space an instance's process may take
SECONDS = 1800  # and seconds of wall time


def ippc_domains() -> list[str]:
    """The IPPC MDP domains of rddlrepository (31 in rddlrepository 2.2), POMDPs left out."""
    from rddlrepository.core.manager import RDDLRepoManager

    return [p for p in RDDLRepoManager(rebuild=False).list_problems()
            if any(year in p for year in YEARS) and "POMDP" not in p]


def instances(domain: str) -> list[str]:
    from rddlrepository.core.manager import RDDLRepoManager

    return RDDLRepoManager(rebuild=False).get_problem(domain).list_instances()


def run_one(domain: str, instance: str) -> dict:
    """One instance through ``try_instance`` in a process of its own, held to :data:`MEMORY` and :data:`SECONDS`
    (RecSim's larger instances ground into more than this machine's 24 GB): what it ran out of is its outcome."""
    start = time.perf_counter()
    row = {"domain": domain, "instance": instance}
    limit = lambda: resource.setrlimit(resource.RLIMIT_AS, (MEMORY, MEMORY))  # noqa: E731
    try:
        done = subprocess.run([sys.executable, __file__, "one", domain, instance], capture_output=True, text=True,
                              timeout=SECONDS, preexec_fn=limit)
        lines = done.stdout.strip().splitlines()
        row.update(json.loads(lines[-1]) if done.returncode == 0 and lines else
                   {"outcome": _cause(done.stderr, done.returncode)})
    except subprocess.TimeoutExpired:
        row["outcome"] = f"timeout: over {SECONDS} s"
    row["seconds"] = round(time.perf_counter() - start, 2)
    return row


def _cause(stderr: str, returncode: int) -> str:
    """Why the child died: out of its memory (a MemoryError, or an allocation that aborts it), a fatal error, a
    signal, or its last line."""
    lines = [line.strip() for line in stderr.splitlines() if line.strip()]
    if any(m in line for line in lines for m in ("MemoryError", "bad_alloc", "Cannot allocate memory")):
        return f"over {MEMORY // 2 ** 30} GB (a MemoryError or a failed allocation)"
    fatal = [line for line in lines if line.startswith("Fatal Python error")]
    if fatal:
        return fatal[0][:200]
    return f"killed by signal {-returncode}" if returncode < 0 else (lines[-1][:200] if lines else f"exit {returncode}")


def main_one(args) -> None:
    """The child of :func:`run_one`: one instance, its row's outcome as one JSON line."""
    import rllib_factored  # noqa: F401  (registers the envs)
    from rllib_factored.envs.rddl import try_instance

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            found = try_instance(args.domain, args.instance)
        print(json.dumps({"outcome": "ok", **found, "density": round(found["density"], 4)}))
    except MemoryError:
        print(json.dumps({"outcome": f"over {MEMORY // 2 ** 30} GB"}))
    except Exception as e:  # the study records every failure's cause; it stops on none
        print(json.dumps({"outcome": f"{type(e).__name__}: {str(e).splitlines()[0][:200] if str(e) else ''}"}))


def main_run(args) -> None:
    done = set()
    if args.resume and args.out.is_file():
        with args.out.open() as f:
            done = {(r["domain"], r["instance"]) for r in csv.DictReader(f)}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    new = not (args.resume and args.out.is_file())
    with args.out.open("w" if new else "a", newline="") as f:
        writer = csv.DictWriter(f, FIELDS)
        if new:
            writer.writeheader()
        for domain in args.domains or ippc_domains():
            for instance in instances(domain):
                if (domain, instance) in done:
                    continue
                row = run_one(domain, instance)
                writer.writerow(row)
                f.flush()
                print(f"{domain:32s} {instance:>3s}  {row['outcome'][:100]}  ({row['seconds']} s)", flush=True)


def main_report(args) -> None:
    import pandas as pd

    rows = pd.read_csv(args.csv, dtype={"instance": str})
    ok = rows.outcome == "ok"
    at_one = rows[rows.instance == "1"]
    print(f"{int(ok.sum())} of {len(rows)} instances run end to end ({rows.domain.nunique()} domains); at instance 1: "
          f"{int((at_one.outcome == 'ok').sum())} of {len(at_one)}")
    print("| domain | instances run | graph read from | observations x actions (instance 1) |")
    print("|---|---|---|---|")
    for domain, group in rows.groupby("domain", sort=False):
        one = group[group.instance == "1"].iloc[0] if (group.instance == "1").any() else group.iloc[0]
        sizes = f"{int(one.observations)} x {int(one.actions)}" if one.outcome == "ok" else "—"
        print(f"| {domain} | {int((group.outcome == 'ok').sum())} of {len(group)} | "
              f"{'/'.join(sorted(set(group.graph.dropna())))} | {sizes} |")
    for r in rows[~ok].itertuples():
        print(f"failed: {r.domain} instance {r.instance}: {r.outcome}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)
    run = commands.add_parser("run")
    run.add_argument("--domains", nargs="+", help="rddlrepository names (default: every IPPC MDP domain)")
    run.add_argument("--out", type=Path, default=DEFAULT_CSV)
    run.add_argument("--resume", action="store_true", help="skip the instances the CSV already has")
    commands.add_parser("report").add_argument("--csv", type=Path, default=DEFAULT_CSV)
    one = commands.add_parser("one", help="one instance, in the process run starts for it")
    one.add_argument("domain")
    one.add_argument("instance")
    args = parser.parse_args()
    {"run": main_run, "report": main_report, "one": main_one}[args.command](args)


if __name__ == "__main__":
    main()
