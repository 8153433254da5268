"""The benchmark report's figures for suite results: budget, final returns, sample efficiency, and plots.

    python benchmarks/report.py ~/ray_results/suite/dqn-bitflip-local [...] [--plots DIR] [--save DIR]
    python benchmarks/report.py benchmarks/results/dqn-bitflip-local.csv.gz [...] [--plots DIR]

Reads Tune experiment folders, or the compressed CSVs (``benchmarks/results/``) that ``--save`` writes from them
(``rllib_factored.analysis.save_results``: variant, seed, env config, steps, return, model loss per reported
iteration), so that every figure of benchmarks/RESULTS.md can be re-checked and re-plotted without a Tune folder.

Prints, per results folder, what ran (trials, seeds, env steps, wall time per trial), the final return of each
variant (mean ± std over seeds) and the paper's sample-efficiency figure (the fraction of the ordinary NN's budget
at which the factored NN's mean curve first reaches the ordinary NN's final mean return, and from which it stays
there). With ``--plots`` it saves ``<folder name>.png`` (returns; MCTS also ``<folder name>-loss.png``, the
held-out model loss, like the paper's Fig. 3 top row). benchmarks/RESULTS.md is written from this output.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pandas as pd

from rllib_factored.analysis import (final_returns, learning_curves, load_experiments, load_results,
                                     plot_learning_curves, sample_efficiency, save_results)


def report(folder: Path, plots: Path | None, save: Path | None = None) -> str:
    name = folder.name.removesuffix(".csv.gz")
    df = load_results([folder]) if folder.name.endswith(".csv.gz") else load_experiments([folder])
    if save is not None:
        save_results(df, save / f"{name}.csv.gz")
    last = df.sort_values("env_steps").groupby("trial").tail(1)
    lines = [f"## {name}",
             f"{df['trial'].nunique()} trials, seeds {sorted(set(df['seed']))}, env steps per trial "
             f"{int(last['env_steps'].min()):,}-{int(last['env_steps'].max()):,}, "
             f"wall time per trial {last['time_s'].min():.0f}-{last['time_s'].max():.0f} s",
             "final return (mean ± std over seeds):"]
    lines += [f"  {r['env_config']:<32} {r['variant']:<9} {r['mean']:9.3f} ± {r['std']:7.3f}  ({int(r['count'])} seeds)"
              for _, r in final_returns(df).iterrows()]
    curves = learning_curves(df)
    lines += ["sample efficiency (factored reaches the ordinary NN's final mean return):"]
    for _, row in sample_efficiency(curves).iterrows():
        if not row["reached"]:
            when = "never within the budget"
        else:
            when = f"first at {row['steps_to_match']:,.0f} steps = {row['fraction']:.0%} of the budget"
            when += (f", for good from {row['steps_to_stay']:,.0f} = {row['fraction_to_stay']:.0%}"
                     if pd.notna(row["steps_to_stay"]) else ", but ends below it")
        lines.append(f"  {row['env_config']:<32} ordinary final {row['ordinary_final']:.3f}, factored final "
                     f"{row['factored_final']:.3f}: {when}")
    has_loss = df["model_loss"].notna().any()
    if has_loss:
        lines += ["final held-out model loss (mean ± std over seeds):"]
        lines += [f"  {r['env_config']:<32} {r['variant']:<9} {r['mean']:.4g} ± {r['std']:.2g}"
                  for _, r in final_returns(df, "model_loss").iterrows()]
    if plots is not None:
        plots.mkdir(parents=True, exist_ok=True)
        plot_learning_curves(curves, plots / f"{name}.png")
        lines.append(f"plot: {plots / (name + '.png')}")
        if has_loss:
            plot_learning_curves(learning_curves(df, value="model_loss"), plots / f"{name}-loss.png",
                                 ylabel="held-out model loss")
            lines.append(f"plot: {plots / (name + '-loss.png')}")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", nargs="+", type=Path,
                        help="Tune experiment folders written by rllib benchmark, or .csv.gz files written by --save")
    parser.add_argument("--plots", type=Path, help="save a PNG per folder here")
    parser.add_argument("--save", type=Path, help="write each folder's curves here as <name>.csv.gz")
    args = parser.parse_args(argv)
    for folder in args.folders:
        try:
            print(report(folder.expanduser(), args.plots, args.save), end="\n\n", flush=True)
        except ValueError as e:
            parser.error(str(e))
    return 0


if __name__ == "__main__":
    sys.exit(main())
