"""The ``rllib`` command: ``rllib train -f FILE.yaml`` runs RLlib's classic tuned examples through Ray Tune;
``rllib benchmark`` runs the paper's experiments (:mod:`rllib_factored.benchmark`) the same way.

    rllib train -f tuned_examples/ant.yaml [--stop JSON] [--config JSON] [--storage-path DIR]
                [--num-samples N] [--address ADDR] [--resume] [--save DIR] [--max-failures N]
                [--eval-interval N [--eval-episodes M]] [--checkpoint-freq N [--keep-best K]]
    rllib train --run PPO --env rllib_factored/BitFlip-v0 --config '{"rl_module": "factored"}' --stop '{...}'
    rllib benchmark SUITE|EXPERIMENT --preset smoke|local|long|paper [--sizes N ...] [--storage-path DIR]
                [--address ADDR] [--resume] [--save DIR]
    rllib compare RESULTS [RESULTS ...] [--plot FILE.png] [--plots DIR] [--save DIR]   (rllib_factored.compare)
    rllib export CHECKPOINT [--onnx policy.onnx] [--pt2 policy.pt2] [--policy ID]      (rllib_factored.export)
    rllib graph discover --env ID --steps N [--out graph.yaml] | check --env ID --graph graph.yaml --steps N
                                                                                   (rllib_factored.graph_cli)

``train`` and ``benchmark`` end with ``compare``'s report of each experiment they ran; ``--save DIR`` also writes
its tidy curves as ``DIR/<experiment>.csv.gz`` (``rllib compare --save``'s file, which ``rllib compare`` reads
back with no Tune folder), rewritten as a cut-off run goes on with ``--resume``; a cut-off run's report and file
leave out the trials that had not finished. On a local Ray, a trial whose
env runners do not fit samples on the learner's process (``--exact-resources`` refuses it instead).
Without ``--address`` it attaches to the cluster in ``RAY_ADDRESS`` if set, else starts Ray on this machine.
``--resume`` continues an interrupted run of the same experiments where Tune saved it (Tune's ``Tuner.restore``):
finished trials stay, unfinished and errored ones go on from their newest whole checkpoint on disk
(:mod:`rllib_factored.resumable`), or from the start without one; an experiment of the file that had not started yet
starts. ``--max-failures N`` restarts a trial that fails (its node lost) from its last checkpoint, up to N times.
``--scheduler asha|median|pbt [--metric KEY] [--mode max|min]`` schedules the trials with Tune's own schedulers
(:mod:`rllib_factored.schedulers`), ``--max-concurrent-trials N`` runs at most N at once.
``--mlflow [URI]`` and ``--wandb [PROJECT]`` log each trial to MLflow and W&B too (Tune's logger callbacks). ``--eval-interval N`` evaluates
greedily every N iterations (RLlib's evaluation env runners), ``--keep-best K`` keeps a trial's K best checkpoints
by that return (else the training return) and the latest; ``rllib evaluate TRIAL --best`` plays the best one.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from rllib_factored import compare, evaluate, export, graph_cli, schedulers, upstream
from rllib_factored.benchmark import EXPERIMENTS, PRESETS, SUITES, experiments as benchmark_experiments
from rllib_factored.experiment import Experiment, from_spec, load_file
from rllib_factored.outputs import check_name, check_ray_address, safe_name
from rllib_factored.runner import check_outputs, check_resumable, mlflow_uri, run, wandb_project
from rllib_factored.schema import json_object, non_negative_int, positive_int


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if args.command == "evaluate":
        return _evaluate(args)
    if args.command == "export":
        try:
            for path in export.export(args.checkpoint, onnx=args.onnx, pt2=args.pt2, policy=args.policy):
                print(f"wrote {path}", flush=True)
        except ValueError as e:
            print(f"rllib: error: {e}", file=sys.stderr)
            return 2
        return 0
    if args.command == "graph":
        try:
            return graph_cli.main(args)
        except ValueError as e:
            print(f"rllib: error: {e}", file=sys.stderr)
            return 2
    if args.command == "compare":
        try:
            print(compare.main(args.results, plot=args.plot, plots_dir=args.plots, save=args.save,
                               steps=args.steps), flush=True)
        except ValueError as e:
            print(f"rllib: error: {e}", file=sys.stderr)
            return 2
        return 0
    try:
        evaluation = _evaluation(args)
        experiments = _experiments(args, evaluation) if args.command == "train" else _benchmark(args, evaluation)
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
    except ValueError as e:
        print(f"rllib: error: {e}", file=sys.stderr)
        return 2
    return run(experiments, address=args.address, resume=args.resume, exact_resources=args.exact_resources,
               save=args.save, max_failures=args.max_failures,
               as_test=args.stop_reward if getattr(args, "as_test", False) else None)


def _evaluate(args) -> int:
    import ray

    try:
        env_config = json_object("--env-config", args.env_config) if args.env_config else None
        if args.best:
            best, why = evaluate.best_checkpoint(args.checkpoint)
            print(why, flush=True)
        checkpoint = evaluate.check_readable(best if args.best else args.checkpoint)
        positive_int("--episodes", args.episodes)  # before Ray starts, as the other refusals
        check_ray_address(args.address)
        ray.init(address=args.address, include_dashboard=False, log_to_driver=False)
        try:
            episodes = evaluate.evaluate(checkpoint, episodes=args.episodes, explore=args.explore,
                                         env_config=env_config, seed=args.seed, video=args.video,
                                         progress=lambda line: print(f"  {line}", flush=True))
        finally:
            ray.shutdown()
    except ValueError as e:
        print(f"rllib: error: {e}", file=sys.stderr)
        return 2
    print(f"{checkpoint} ({'explore' if args.explore else 'greedy'}, seed {args.seed}):")
    print(episodes.summary(), flush=True)
    if args.video is not None:
        print(f"videos: {', '.join(sorted(p.name for p in args.video.glob('*.mp4')))} in {args.video}")
    return 0


def _evaluation(args) -> dict:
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


def _with_evaluation(overrides: dict, evaluation: dict, runs: set[str]) -> dict:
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
            config = _with_evaluation(config, evaluation, runs)
        return load_file(args.file, overrides=config, stop=stop, num_samples=args.num_samples,
                         storage_path=args.storage_path, checkpoint_freq=args.checkpoint_freq)
    if not (args.run and args.env):
        raise ValueError("give -f FILE.yaml, or --run ALGORITHM and --env ID")
    if args.experiment_name is not None:
        check_name(args.experiment_name, "--experiment-name")
    name = args.experiment_name or safe_name(f"{args.run}_{args.env}")
    config = _with_evaluation(config, evaluation, {args.run})
    return [from_spec(name, {"run": args.run, "env": args.env, "config": config}, stop=stop,
                      num_samples=args.num_samples, storage_path=args.storage_path,
                      checkpoint_freq=args.checkpoint_freq)]


def _benchmark(args, evaluation: dict) -> list[Experiment]:
    if evaluation:
        runs = {e.run for e in benchmark_experiments(args.suite, args.preset, args.storage_path, args.sizes)}
        evaluation = _with_evaluation({}, evaluation, runs)
    return benchmark_experiments(args.suite, args.preset, args.storage_path, args.sizes, args.checkpoint_freq,
                                 overrides=evaluation)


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


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="rllib", description="RLlib's tuned-example runner, for RLlib 2.60.")
    commands = parser.add_subparsers(dest="command", required=True)
    train_cmd = commands.add_parser("train", help="run experiments through Ray Tune")
    train_cmd.add_argument("-f", "--file", help="a tuned-example YAML file")
    train_cmd.add_argument("--run", help="the algorithm, without a file (PPO, DQN, FastDQN, ...)")
    train_cmd.add_argument("--env", help="the env id, without a file")
    train_cmd.add_argument("--experiment-name", help="the experiment's name, without a file")
    train_cmd.add_argument("--config", help="JSON merged over each experiment's config")
    train_cmd.add_argument("--stop", help="JSON stop criteria, merged over each experiment's")
    train_cmd.add_argument("--storage-path", help="where Tune writes results (default ~/ray_results)")
    train_cmd.add_argument("--num-samples", type=int, help="repeat each grid point this many times")
    train_cmd.add_argument("--address", help="an existing Ray cluster (default: $RAY_ADDRESS, else a local one)")
    train_cmd.add_argument("--resume", action="store_true",
                           help="go on with an interrupted run of these experiments in --storage-path")
    train_cmd.add_argument("--exact-resources", action="store_true",
                           help="on a local Ray, refuse a trial whose env runners do not fit instead of sampling "
                                "on the learner's process")
    train_cmd.add_argument("--save", type=Path, help=SAVE_HELP)
    train_cmd.add_argument("--checkpoint-freq", type=int, metavar="N", help=CHECKPOINT_HELP)
    train_cmd.add_argument("--max-failures", type=int, default=0, metavar="N", help=FAILURES_HELP)
    examples = train_cmd.add_argument_group("RLlib's example-script flags (a trial stops at whichever stop comes first)")
    examples.add_argument("--stop-iters", type=int, metavar="N", help="stop a trial after N iterations")
    examples.add_argument("--stop-timesteps", type=int, metavar="N", help="stop a trial after N env steps")
    examples.add_argument("--stop-reward", type=float, metavar="R", help="stop a trial once its mean return is R")
    examples.add_argument("--num-env-runners", type=int, metavar="N", help="the config's num_env_runners")
    examples.add_argument("--as-test", action="store_true",
                          help="exit 1 unless some trial of each experiment reached --stop-reward (its greedy "
                               "evaluation's return with --eval-interval), as RLlib's example scripts do")
    bench = commands.add_parser("benchmark", help="run the paper's experiments at a budget preset",
                                description="The paper's experiments as Tune sweeps, built from the tuned examples "
                                            "(rllib_factored/benchmark.py lists them and the presets).")
    bench.add_argument("suite", choices=sorted(SUITES) + sorted(EXPERIMENTS), metavar="SUITE|EXPERIMENT",
                       help=f"a suite ({', '.join(sorted(SUITES))}) or one experiment ({', '.join(EXPERIMENTS)})")
    bench.add_argument("--preset", choices=sorted(PRESETS), default="smoke")
    bench.add_argument("--sizes", type=int, nargs="+", help="only these env sizes (bits, cartpoles)")
    bench.add_argument("--storage-path", default=os.path.expanduser("~/ray_results"))
    bench.add_argument("--address", help="an existing Ray cluster (default: $RAY_ADDRESS, else a local one)")
    bench.add_argument("--resume", action="store_true", help="go on with an interrupted run of this command")
    bench.add_argument("--exact-resources", action="store_true",
                       help="on a local Ray, refuse a trial whose env runners do not fit")
    bench.add_argument("--save", type=Path, help=SAVE_HELP)
    bench.add_argument("--checkpoint-freq", type=int, metavar="N", help=CHECKPOINT_HELP + "; default: the preset's")
    bench.add_argument("--max-failures", type=int, default=0, metavar="N", help=FAILURES_HELP)
    for sub in (train_cmd, bench):
        sub.add_argument("--eval-interval", type=int, metavar="N", help=EVAL_HELP)
        sub.add_argument("--eval-episodes", type=int, metavar="M", help="episodes per evaluation (default 10)")
        sub.add_argument("--keep-best", type=int, metavar="K", help=KEEP_BEST_HELP)
        sub.add_argument("--scheduler", choices=schedulers.SCHEDULERS,
                         help="Tune's ASHA, median stopping rule or population-based training over the trials "
                              "(rllib_factored/schedulers.py)")
        sub.add_argument("--search-alg", choices=schedulers.SEARCH_ALGS,
                         help="pick each trial's values of the config's sampled searches ({loguniform: [a, b]}, "
                              "...) with Tune's Optuna or HyperOpt search, or at random; --num-samples trials")
        sub.add_argument("--metric", help="the result key the scheduler or search decides by (default: the return)")
        sub.add_argument("--mode", choices=("max", "min"), default="max")
        sub.add_argument("--max-concurrent-trials", type=int, metavar="N", help="run at most N trials at once")
        sub.add_argument("--mlflow", nargs="?", const="", metavar="URI",
                         help="also log each trial to MLflow at URI (default: an SQLite store, mlflow.db beside the "
                              "results); pip install 'rllib-factored[tracking]'")
        sub.add_argument("--wandb", nargs="?", const="", metavar="PROJECT",
                         help="also log each trial to W&B, in PROJECT (default: the experiment's name); online with "
                              "an API key, or to files beside the results with WANDB_MODE=offline; pip install "
                              "'rllib-factored[tracking]'")
    ev = commands.add_parser("evaluate", help="run a checkpoint's policy for some episodes and print its returns",
                             description="Runs episodes of a checkpoint rllib train wrote (rllib_factored/evaluate.py)")
    ev.add_argument("checkpoint", help="a checkpoint_* folder, or a trial folder (its latest checkpoint)")
    ev.add_argument("--episodes", type=int, default=10)
    ev.add_argument("--best", action="store_true",
                    help="a trial folder's best checkpoint by its return (the evaluation's where it evaluated)")
    act = ev.add_mutually_exclusive_group()
    act.add_argument("--greedy", dest="explore", action="store_false", help="the deterministic action (default)")
    act.add_argument("--explore", dest="explore", action="store_true", help="sample actions as in training")
    ev.set_defaults(explore=False)
    ev.add_argument("--env-config", help="JSON merged over the checkpoint's env_config")
    ev.add_argument("--seed", type=int, default=0)
    ev.add_argument("--video", type=Path, help="write an MP4 per episode here (pip install 'rllib-factored[video]')")
    ev.add_argument("--address", help="an existing Ray cluster (default: $RAY_ADDRESS, else a local one)")
    ex = commands.add_parser("export", help="write a checkpoint's acting network as ONNX or a torch.export program",
                             description="rllib_factored/export.py: PPO's policy network, DQN's greedy action")
    ex.add_argument("checkpoint", help="a checkpoint_* folder, or a trial folder (its latest checkpoint)")
    ex.add_argument("--onnx", type=Path, help="write it here as ONNX (pip install 'rllib-factored[export]')")
    ex.add_argument("--pt2", type=Path, help="write it here as a torch.export program (torch.export.load)")
    ex.add_argument("--policy", help="the policy to export, of a multi-agent checkpoint's (a module per policy)")
    compare.add_arguments(commands.add_parser(
        "compare", help="factored vs ordinary: final returns, sample efficiency, model loss, plots",
        description=compare.__doc__.split("\n\n")[0]))
    graph_cli.add_arguments(commands.add_parser(
        "graph", help="discover a transition graph from an env's transitions, or check one against them",
        description=graph_cli.__doc__.split("\n\n")[0]))
    return parser


if __name__ == "__main__":
    sys.exit(main())
