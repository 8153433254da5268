"""``rllib compare``: did factored beat ordinary? Final returns, sample efficiency and model loss of runs.

    rllib compare RESULTS [RESULTS ...] [--steps N] [--plot out.png] [--plots DIR] [--save DIR] [--merge FILE]

RESULTS is a Tune experiment folder (``rllib train`` / ``rllib benchmark`` wrote it) or a ``.csv.gz`` that
``--save`` wrote from one (``rllib_factored.results.analysis.save_results``: variant, seed, env config, steps, return,
model loss per reported iteration), so results can be re-checked and re-plotted with no Tune folder present.

Per results it prints what ran (trials, seeds, env steps, wall time per trial), each variant's final return
(mean ± std over seeds, and "factored X ± s vs ordinary Y ± s" where both ran), the paper's sample-efficiency
figure (the fraction of the ordinary NN's budget at which the factored NN's mean curve first reaches the
ordinary NN's final mean return, and from which it stays there), the greedy evaluation's final return where the
run evaluated (``rllib train --eval-interval``), and for MCTS the final held-out model loss.
``--plot`` draws every result's curves in one paper-style figure (a mean line and a ±1 std band per variant);
``--plots DIR`` saves one per result (``<name>.png``, MCTS also ``<name>-loss.png``). ``--steps N`` reports, plots
and saves every result as if its trials had been stopped at N env steps (``analysis.stopped_at``): a ``long``
run's curves re-check the ``local`` preset's figures, since a trial's first N steps do not depend on its budget.
``--merge FILE.csv.gz`` joins runs of one experiment (more seeds, run later with ``rllib benchmark --seeds``) into
one table, refusing a run that two of them hold. ``rllib train`` prints the same report for the run it just finished.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pandas as pd

from rllib_factored.results import seed_stats
from rllib_factored.results.analysis import (
    VARIANT_KEYS,
    final_returns,
    last_reports,
    learning_curves,
    load_experiments,
    load_results,
    sample_efficiency,
    save_results,
    stopped_at,
    versions,
    versions_file,
)
from rllib_factored.results.plots import plot_learning_curves


def load(path: Path) -> pd.DataFrame:
    """The tidy table of one result: a Tune experiment folder or a saved ``.csv.gz``."""
    path = Path(path).expanduser()
    if path.is_file() and not path.name.endswith((".csv.gz", ".csv")):
        raise ValueError(f"{str(path)!r} is a file, and rllib compare reads a Tune experiment folder or a results "
                         f"table (.csv.gz or .csv) that --save wrote")
    return load_results([path]) if path.name.endswith((".csv.gz", ".csv")) else load_experiments([path])


def name_of(path: Path) -> str:
    return Path(path).name.removesuffix(".gz").removesuffix(".csv")


def report(df: pd.DataFrame, name: str) -> str:
    """The text report of one result's table."""
    last = df.sort_values("env_steps").groupby("trial").tail(1)
    lines = [f"## {name}",
             f"{df['trial'].nunique()} trials, seeds {sorted(set(df['seed']))}, env steps per trial "
             f"{int(last['env_steps'].min()):,}-{int(last['env_steps'].max()):,}, "
             f"wall time per trial {last['time_s'].min():.0f}-{last['time_s'].max():.0f} s",
             "final return (mean ± std over seeds):"]
    finals = final_returns(df)
    lines += [f"  {_group(r):<32} {r['variant']:<9} {_mean(r, '9.3f', '7.3f')}  ({_seeds(r)})"
              for _, r in finals.iterrows()]
    for key, group in finals.groupby(["env_config", "setting", "mode", "critic"]):
        by = {r["variant"]: r for _, r in group.iterrows()}
        if {"factored", "ordinary"} <= set(by):
            f, o = by["factored"], by["ordinary"]
            lines.append(f"  {_group(f)}: factored {_mean(f, '.2f', '.2f')} vs ordinary {_mean(o, '.2f', '.2f')}")
    lines += seed_statistics(df)
    curves = learning_curves(df)
    efficiency = sample_efficiency(curves)
    if len(efficiency):
        lines += ["sample efficiency (factored reaches the ordinary NN's final mean return):"]
    for _, row in efficiency.iterrows():
        if not row["reached"]:
            when = "never within the budget"
        else:
            when = f"first at {row['steps_to_match']:,.0f} steps = {row['fraction']:.0%} of the budget"
            when += (f", for good from {row['steps_to_stay']:,.0f} = {row['fraction_to_stay']:.0%}"
                     if pd.notna(row["steps_to_stay"]) else ", but ends below it")
        lines.append(f"  {_group(row):<32} ordinary final {row['ordinary_final']:.3f}, factored final "
                     f"{row['factored_final']:.3f}: {when}")
    if df["eval_return"].notna().any():
        lines += ["final greedy evaluation return (mean ± std over seeds; the training return above explores):"]
        lines += [f"  {_group(r):<32} {r['variant']:<9} {_mean(r, '9.3f', '7.3f')}  ({_seeds(r)})"
                  for _, r in final_returns(df, "eval_return").iterrows()]
    if df["model_loss"].notna().any():
        lines += ["final held-out model loss (mean ± std over seeds):"]
        lines += [f"  {_group(r):<32} {r['variant']:<9} {_mean(r, '.4g', '.2g')}"
                  for _, r in final_returns(df, "model_loss").iterrows()]
    return "\n".join(lines)


def seed_statistics(df: pd.DataFrame) -> list[str]:
    """The report's lines of :mod:`rllib_factored.results.seed_stats` over the trials' final returns: each variant's IQM and
    its 95% stratified-bootstrap interval over seeds, and per task (an env config and setting) the probability that
    a factored run beats a run of each other variant, then averaged over the tasks that have both."""
    last = last_reports(df)
    lines = ["seed statistics (interquartile mean [95% stratified-bootstrap interval] over seeds; P(factored > "
             "other) over pairs of runs):"]
    improvement: dict[str, list[float]] = {}
    for key, task in last.groupby(["env_config", "setting", "mode", "critic"], sort=True):
        runs = {v: g["episode_return"].to_numpy(float) for v, g in task.groupby("variant")}
        head = {"env_config": key[0], "setting": key[1]}
        for variant, scores in runs.items():
            point, low, high = seed_stats.iqm_interval([scores])
            lines.append(f"  {_group(head):<32} {variant:<9} IQM {point:9.3f} [{low:.3f}, {high:.3f}]  "
                         f"({_seeds({'count': len(scores)})})")
        for other in sorted(set(runs) - {"factored"}) if "factored" in runs else []:
            p = seed_stats.probability_of_improvement([runs["factored"]], [runs[other]])
            improvement.setdefault(other, []).append(p)
            lines.append(f"  {_group(head)}: P(factored > {other}) = {p:.2f}")
    for other, ps in improvement.items():
        if len(ps) > 1:
            lines.append(f"  across {len(ps)} tasks: P(factored > {other}) = {sum(ps) / len(ps):.2f}")
    return lines if len(lines) > 1 else []


def _group(row) -> str:
    """What a row's trials share besides the variant: the env's config, and the settings that vary in the run."""
    return row["env_config"] + (f", {row['setting']}" if row.get("setting", "-") != "-" else "")


def _mean(row, mean: str, std: str) -> str:
    """``mean ± std`` over seeds; one seed has no spread, and none is printed."""
    return f"{row['mean']:{mean}}" + (f" ± {row['std']:{std}}" if row["count"] > 1 else "")


def _seeds(row) -> str:
    return "1 seed" if row["count"] == 1 else f"{int(row['count'])} seeds"


def plots(df: pd.DataFrame, folder: Path, name: str) -> list[Path]:
    """``<name>.png`` (returns) and, where there is a model loss, ``<name>-loss.png``, in ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    written = [folder / f"{name}.png"]
    plot_learning_curves(learning_curves(df), written[0])
    if df["model_loss"].notna().any():
        written.append(folder / f"{name}-loss.png")
        plot_learning_curves(learning_curves(df, value="model_loss"), written[1], ylabel="held-out model loss")
    return written


def merge(paths: list[Path], target: Path) -> Path:
    """One results table of several runs of one experiment (more seeds run later, ``rllib benchmark --seeds``), as
    ``target`` (a new ``.csv.gz``, or one of ``paths``: never another file, which it would overwrite), its rows
    named after it. A ValueError where two results hold the same run (variant, env config, setting, seed), which
    the merged table would count twice; beside it, ``NAME.versions.json`` records each source's versions (a
    source's own record where it has one)."""
    target = Path(target)
    if not target.name.endswith(".csv.gz"):
        raise ValueError(f"--merge {str(target)!r}: name a .csv.gz file")
    if target.exists() and target.resolve() not in {Path(p).resolve() for p in paths}:
        raise ValueError(f"--merge {str(target)!r} exists and is none of the results merged: name a new file, or one "
                         f"of them to extend it")
    run_keys = [k for k in VARIANT_KEYS if k != "experiment"] + ["seed"]  # the merged rows share the experiment
    tables, made_by, seen = [], {}, {}
    for path in paths:
        df = load(path)
        for key in df[run_keys].drop_duplicates().itertuples(index=False):
            if key in seen:
                raise ValueError(f"--merge: {key.variant} {key.env_config} seed {key.seed} is in both {seen[key]} "
                                 f"and {str(path)!r}")
            seen[key] = repr(str(path))
        recorded = versions_file(Path(path))
        made_by[name_of(path)] = json.loads(recorded.read_text()) if recorded.is_file() else versions()
        tables.append(df.assign(experiment=name_of(target)))
    written = save_results(pd.concat(tables, ignore_index=True), target)
    versions_file(written).write_text(json.dumps({"merged from": made_by}, indent=1, sort_keys=True) + "\n")
    return written


def main(paths: list[Path], plot: Path | None = None, plots_dir: Path | None = None, save: Path | None = None,
         steps: int | None = None, merged: Path | None = None) -> str:
    """The report of every result (cut at ``steps`` env steps if given), with the plots and saved tables asked
    for; with ``merged``, the results are first joined into that one file (:func:`merge`) and it is reported. A
    ValueError names a bad path, or a result whose trials end before ``steps``."""
    if merged is not None:
        paths = [merge(paths, merged)]
    out, tables = [], []
    for path in paths:
        df, name = load(path), name_of(path)
        if steps is not None:
            try:
                df = stopped_at(df, steps)
            except ValueError as e:
                raise ValueError(f"--steps {steps}: {path}: {e}") from None
            name += f"-at-{steps}"
            df["experiment"] += f", its first {steps:,} steps"  # the plots' panel titles say so
        tables.append(df)
        if save is not None:
            save_results(df, Path(save) / f"{name}.csv.gz")
        text = report(df, name)
        if plots_dir is not None:
            text += "".join(f"\nplot: {p}" for p in plots(df, Path(plots_dir), name))
        out.append(text)
    if plot is not None:
        Path(plot).parent.mkdir(parents=True, exist_ok=True)
        plot_learning_curves(learning_curves(pd.concat(tables, ignore_index=True)), plot)
        out.append(f"plot: {plot}")
    return "\n\n".join(out)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("results", nargs="+", type=Path, metavar="RESULTS",
                        help="Tune experiment folders (rllib train, rllib benchmark) or .csv.gz files --save wrote")
    parser.add_argument("--steps", type=int, metavar="N",
                        help="as if every trial had stopped at N env steps (its first report at or past N)")
    parser.add_argument("--plot", type=Path, help="one figure of every result's curves (a .png path)")
    parser.add_argument("--plots", type=Path, help="a figure per result in this folder")
    parser.add_argument("--save", type=Path, help="write each result's curves here as <name>.csv.gz")
    parser.add_argument("--merge", type=Path, metavar="FILE.csv.gz",
                        help="join the results (runs of one experiment: more seeds, rllib benchmark --seeds) into "
                             "this one file first, and report it")


HELP = "factored vs ordinary: final returns, sample efficiency, model loss, plots"


def run(args) -> int:
    print(main(args.results, plot=args.plot, plots_dir=args.plots, save=args.save, steps=args.steps,
               merged=args.merge), flush=True)
    return 0
