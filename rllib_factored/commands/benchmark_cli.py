"""``rllib benchmark``: the paper's experiments as Tune sweeps at a budget preset (:mod:`rllib_factored.run.benchmark`
lists the suites, experiments and presets), run as ``rllib train`` runs a file."""

from __future__ import annotations

import argparse
import os

from rllib_factored.commands.train_cli import (
    CHECKPOINT_HELP,
    add_run_arguments,
    evaluation_keys,
    run_checked,
    with_evaluation,
)
from rllib_factored.run.benchmark import EXPERIMENTS, PRESETS, SUITES, experiments

HELP = "run the paper's experiments at a budget preset"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("suite", choices=sorted(SUITES) + sorted(EXPERIMENTS), metavar="SUITE|EXPERIMENT",
                        help=f"a suite ({', '.join(sorted(SUITES))}) or one experiment ({', '.join(EXPERIMENTS)})")
    parser.add_argument("--preset", choices=sorted(PRESETS), default="smoke")
    parser.add_argument("--sizes", type=int, nargs="+", help="only these env sizes (bits, cartpoles)")
    parser.add_argument("--seeds", type=int, nargs="+", metavar="SEED",
                        help="these seeds instead of the preset's, in a folder of their own (NAME-seeds-3-4-PRESET): "
                             "more seeds for a finished run, joined to it with rllib compare --merge")
    parser.add_argument("--storage-path", default=os.path.expanduser("~/ray_results"))
    parser.add_argument("--resume", action="store_true", help="go on with an interrupted run of this command")
    parser.add_argument("--checkpoint-freq", type=int, metavar="N", help=CHECKPOINT_HELP + "; default: the preset's")
    add_run_arguments(parser)


def run(args) -> int:
    evaluation = evaluation_keys(args)
    if evaluation:
        runs = {e.run for e in experiments(args.suite, args.preset, args.storage_path, args.sizes, seeds=args.seeds)}
        evaluation = with_evaluation({}, evaluation, runs)
    return run_checked(args, experiments(args.suite, args.preset, args.storage_path, args.sizes,
                                         args.checkpoint_freq, overrides=evaluation, seeds=args.seeds))
