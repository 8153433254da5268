"""``rllib evaluate``: plays a checkpoint's policy (:mod:`rllib_factored.results.evaluate`) for some episodes and prints
their returns."""

from __future__ import annotations

import argparse
from pathlib import Path

from rllib_factored.core.outputs import check_ray_address, ray_session
from rllib_factored.core.schema import json_object, positive_int
from rllib_factored.results import checkpoints, evaluate

HELP = "run a checkpoint's policy for some episodes and print its returns"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("checkpoint", help="a checkpoint_* folder, or a trial folder (its latest checkpoint)")
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--best", action="store_true",
                        help="a trial folder's best checkpoint by its return (the evaluation's where it evaluated)")
    act = parser.add_mutually_exclusive_group()
    act.add_argument("--greedy", dest="explore", action="store_false", help="the deterministic action (default)")
    act.add_argument("--explore", dest="explore", action="store_true", help="sample actions as in training")
    parser.set_defaults(explore=False)
    parser.add_argument("--env-config", help="JSON merged over the checkpoint's env_config")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--video", type=Path, help="write an MP4 per episode here (pip install "
                                                   "'rllib-factored[video]')")
    parser.add_argument("--address", help="an existing Ray cluster (default: $RAY_ADDRESS, else a local one)")


def run(args) -> int:
    env_config = json_object("--env-config", args.env_config) if args.env_config else None
    if args.best:
        best, why = checkpoints.best_checkpoint(args.checkpoint)
        print(why, flush=True)
    checkpoint = checkpoints.check_readable(best if args.best else args.checkpoint)
    positive_int("--episodes", args.episodes)  # before Ray starts, as the other refusals
    check_ray_address(args.address)
    with ray_session(args.address):
        episodes = evaluate.evaluate(checkpoint, episodes=args.episodes, explore=args.explore, env_config=env_config,
                                     seed=args.seed, video=args.video,
                                     progress=lambda line: print(f"  {line}", flush=True))
    print(f"{checkpoint} ({'explore' if args.explore else 'greedy'}, seed {args.seed}):")
    print(episodes.summary(), flush=True)
    if args.video is not None:
        print(f"videos: {', '.join(sorted(p.name for p in args.video.glob('*.mp4')))} in {args.video}")
    return 0
