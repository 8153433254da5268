"""``rllib train``: RLlib's classic tuned examples (``-f FILE.yaml``), or one experiment from flags, through Ray Tune.

It ends with ``rllib compare``'s report of each experiment it ran; ``--save DIR`` also writes its tidy curves as
``DIR/<experiment>.csv.gz`` (``rllib compare --save``'s file, which ``rllib compare`` reads back with no Tune
folder), rewritten as a cut-off run goes on with ``--resume``; a cut-off run's report and file leave out the trials
that had not finished. On a local Ray, a trial whose env runners do not fit samples on the learner's process
(``--exact-resources`` refuses it instead). Without ``--address`` it attaches to the cluster in ``RAY_ADDRESS`` if
set, else starts Ray on this machine. ``--resume`` continues an interrupted run of the same experiments where Tune
saved it (Tune's ``Tuner.restore``): finished trials stay, unfinished and errored ones go on from their newest whole
checkpoint on disk (:mod:`rllib_factored.core.resumable`), or from the start without one; an experiment of the file that
had not started yet starts. The flags that shape a run (evaluation, schedulers, tracking, failures) are
:func:`add_run_arguments`', shared with ``rllib benchmark`` (:mod:`rllib_factored.commands.benchmark_cli`).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from rllib_factored.core import upstream
from rllib_factored.core.outputs import check_name, check_ray_address, safe_name
from rllib_factored.core.schema import json_object, non_negative_int, positive_int
from rllib_factored.run import schedulers
from rllib_factored.run.experiment import Experiment, from_spec, load_file
from rllib_factored.run.runner import check_outputs, check_resumable
from rllib_factored.run.runner import run as run_experiments
from rllib_factored.run.tracking import mlflow_uri, wandb_project

HELP = "run experiments through Ray Tune"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("-f", "--file", help="a tuned-example YAML file")
    parser.add_argument("--run", help="the algorithm, without a file (PPO, DQN, FastDQN, ...)")
    parser.add_argument("--env", help="the env id, without a file")
    parser.add_argument("--experiment-name", help="the experiment's name, without a file")
    parser.add_argument("--config", help="JSON merged over each experiment's config")
    parser.add_argument("--stop", help="JSON stop criteria, merged over each experiment's")
    parser.add_argument("--storage-path", help="where Tune writes results (default ~/ray_results)")
    parser.add_argument("--num-samples", type=int, help="repeat each grid point this many times")
    parser.add_argument("--resume", action="store_true",
                        help="go on with an interrupted run of these experiments in --storage-path")
    parser.add_argument("--checkpoint-freq", type=int, metavar="N", help=CHECKPOINT_HELP)
    examples = parser.add_argument_group("RLlib's example-script flags (a trial stops at whichever stop comes first)")
    examples.add_argument("--stop-iters", type=int, metavar="N", help="stop a trial after N iterations")
    examples.add_argument("--stop-timesteps", type=int, metavar="N", help="stop a trial after N env steps")
    examples.add_argument("--stop-reward", type=float, metavar="R", help="stop a trial once its mean return is R")
    examples.add_argument("--num-env-runners", type=int, metavar="N", help="the config's num_env_runners")
    examples.add_argument("--as-test", action="store_true",
                          help="exit 1 unless some trial of each experiment reached --stop-reward (its greedy "
                               "evaluation's return with --eval-interval), as RLlib's example scripts do")
    add_run_arguments(parser)


def run(args) -> int:
    evaluation = evaluation_keys(args)
    return run_checked(args, _experiments(args, evaluation))


def run_checked(args, experiments: list[Experiment]) -> int:
    """The run flags applied to ``experiments``, every check on the driver, then the Tune run."""
    for experiment in experiments:
        if args.keep_best is not None:
            experiment.keep_best_checkpoints(args.keep_best)
        if args.mlflow is not None:
            experiment.mlflow = mlflow_uri(args.mlflow, experiment)
        if args.wandb is not None:
            experiment.wandb = wandb_project(args.wandb, experiment)
        if args.scheduler is not None:
            experiment.scheduler = schedulers.scheduler(args.scheduler, experiment, args.metric, args.mode)
        if args.search_alg is not None:
            experiment.search_alg = schedulers.search_alg(args.search_alg, experiment, args.metric, args.mode)
        if args.scheduler is None and args.search_alg is None and (args.metric is not None or args.mode != "max"):
            raise ValueError("--metric and --mode are for --scheduler's and --search-alg's decisions: give one")
        if args.max_concurrent_trials is not None:
            experiment.max_concurrent_trials = positive_int("--max-concurrent-trials", args.max_concurrent_trials)
    non_negative_int("--max-failures", args.max_failures)
    check_ray_address(args.address)
    check_outputs(experiments, args.save)
    for experiment in experiments:
        experiment.check()
    if args.resume:
        check_resumable(experiments)
    return run_experiments(experiments, address=args.address, resume=args.resume,
                           exact_resources=args.exact_resources, save=args.save, max_failures=args.max_failures,
                           as_test=args.stop_reward if getattr(args, "as_test", False) else None)


def evaluation_keys(args) -> dict:
    """The config keys of ``--eval-interval N --eval-episodes M``: RLlib's evaluation env runners, every N
    iterations, M episodes, greedy (explore off)."""
    if args.eval_interval is None:
        if args.eval_episodes is not None:
            raise ValueError("--eval-episodes needs --eval-interval N (every how many iterations to evaluate)")
        return {}
    return {"evaluation_interval": positive_int("--eval-interval", args.eval_interval),
            "evaluation_duration": positive_int("--eval-episodes", 10 if args.eval_episodes is None
                                                else args.eval_episodes),
            "evaluation_duration_unit": "episodes", "evaluation_config": {"explore": False}}


def with_evaluation(overrides: dict, evaluation: dict, runs: set[str]) -> dict:
    if evaluation and "FactoredMCTS" in runs:
        raise ValueError("--eval-interval: FactoredMCTS has no evaluation env runners; its training episodes are "
                         "its search's own (greedy), and rllib evaluate plays a checkpoint")
    return {**overrides, **evaluation}


#: RLlib's example-script flags (ray.rllib.utils.test_utils.add_rllib_example_script_args): flag -> stop key
EXAMPLE_STOPS = {"stop_iters": "training_iteration", "stop_timesteps": "num_env_steps_sampled_lifetime",
                 "stop_reward": upstream.EPISODE_RETURN}


def _example_flags(args, config: dict, stop: dict) -> tuple[dict, dict]:
    """``--stop-iters/--stop-timesteps/--stop-reward`` into the stop (a trial stops at whichever comes first, as
    in RLlib's example scripts), ``--num-env-runners`` into the config; each refused where --stop or --config sets
    the same key."""
    stop, config = dict(stop), dict(config)
    for flag, key in EXAMPLE_STOPS.items():
        value = getattr(args, flag)
        if value is not None:
            if key in stop:
                raise ValueError(f"--{flag.replace('_', '-')} and --stop both set {key!r}: give one")
            stop[key] = value if flag == "stop_reward" else positive_int(f"--{flag.replace('_', '-')}", value)
    if args.num_env_runners is not None:
        if "num_env_runners" in config:
            raise ValueError("--num-env-runners and --config both set 'num_env_runners': give one")
        config["num_env_runners"] = non_negative_int("--num-env-runners", args.num_env_runners)
    if args.as_test and args.stop_reward is None:
        raise ValueError("--as-test checks that a trial reached --stop-reward: give --stop-reward R")
    return config, stop


def _experiments(args, evaluation: dict) -> list[Experiment]:
    config, stop = _example_flags(args, json_object("--config", args.config), json_object("--stop", args.stop))
    if args.file:
        if args.run or args.env:
            raise ValueError("give either -f FILE or --run/--env, not both")
        if evaluation:
            runs = {e.run for e in load_file(args.file)}
            config = with_evaluation(config, evaluation, runs)
        return load_file(args.file, overrides=config, stop=stop, num_samples=args.num_samples,
                         storage_path=args.storage_path, checkpoint_freq=args.checkpoint_freq)
    if not (args.run and args.env):
        raise ValueError("give -f FILE.yaml, or --run ALGORITHM and --env ID")
    if args.experiment_name is not None:
        check_name(args.experiment_name, "--experiment-name")
    name = args.experiment_name or safe_name(f"{args.run}_{args.env}")
    config = with_evaluation(config, evaluation, {args.run})
    return [from_spec(name, {"run": args.run, "env": args.env, "config": config}, stop=stop,
                      num_samples=args.num_samples, storage_path=args.storage_path,
                      checkpoint_freq=args.checkpoint_freq)]


SAVE_HELP = ("also write each experiment's curves as DIR/<experiment>.csv.gz (small, tidy; rllib compare reads it "
             "with no Tune folder), e.g. benchmarks/results")

CHECKPOINT_HELP = ("checkpoint each trial every N iterations (0: only at the end), over the file's checkpoint_freq, "
                   "so that --resume goes on with a cut-off trial from there; a resumed run keeps the one it began with")


EVAL_HELP = ("evaluate every N iterations with RLlib's evaluation env runners, greedy (explore off); rllib compare "
             "reports it beside the training return, whose policy explores")
KEEP_BEST_HELP = ("keep only the K best checkpoints by the return (the evaluation's with --eval-interval; needs "
                  "--checkpoint-freq); rllib evaluate TRIAL --best plays the best")
FAILURES_HELP = ("restart a trial that fails (its node lost, its process killed) up to N times, from its last "
                 "checkpoint, on whichever node has room (Tune's FailureConfig); default 0")


def add_run_arguments(parser: argparse.ArgumentParser) -> None:
    """The flags that shape a run, ``rllib train``'s and ``rllib benchmark``'s alike."""
    parser.add_argument("--address", help="an existing Ray cluster (default: $RAY_ADDRESS, else a local one)")
    parser.add_argument("--exact-resources", action="store_true",
                        help="on a local Ray, refuse a trial whose env runners do not fit instead of sampling "
                             "on the learner's process")
    parser.add_argument("--save", type=Path, help=SAVE_HELP)
    parser.add_argument("--max-failures", type=int, default=0, metavar="N", help=FAILURES_HELP)
    parser.add_argument("--eval-interval", type=int, metavar="N", help=EVAL_HELP)
    parser.add_argument("--eval-episodes", type=int, metavar="M", help="episodes per evaluation (default 10)")
    parser.add_argument("--keep-best", type=int, metavar="K", help=KEEP_BEST_HELP)
    parser.add_argument("--scheduler", choices=schedulers.SCHEDULERS,
                        help="Tune's ASHA, median stopping rule or population-based training over the trials "
                          "(rllib_factored/run/schedulers.py)")
    parser.add_argument("--search-alg", choices=schedulers.SEARCH_ALGS,
                        help="pick each trial's values of the config's sampled searches ({loguniform: [a, b]}, "
                          "...) with Tune's Optuna or HyperOpt search, or at random; --num-samples trials")
    parser.add_argument("--metric", help="the result key the scheduler or search decides by (default: the return)")
    parser.add_argument("--mode", choices=("max", "min"), default="max")
    parser.add_argument("--max-concurrent-trials", type=int, metavar="N", help="run at most N trials at once")
    parser.add_argument("--mlflow", nargs="?", const="", metavar="URI",
                        help="also log each trial to MLflow at URI (default: an SQLite store, mlflow.db beside the "
                          "results); pip install 'rllib-factored[tracking]'")
    parser.add_argument("--wandb", nargs="?", const="", metavar="PROJECT",
                        help="also log each trial to W&B, in PROJECT (default: the experiment's name); online with "
                          "an API key, or to files beside the results with WANDB_MODE=offline; pip install "
                          "'rllib-factored[tracking]'")
