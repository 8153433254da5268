"""The Tune runner behind ``rllib train`` and ``rllib benchmark``: experiments run one after the other on a local
Ray or a cluster, each fitted to the resources there, with a line per iteration and the report at the end.

:func:`run` starts Ray and runs the experiments (:func:`train` each: a new Tune run, or with ``resume`` the
interrupted one going on); :func:`fit_resources` keeps a trial that asks for more than a local Ray has from
waiting forever; :class:`ProgressLines` is the progress output. The exit status: 0, 1 (a trial failed, or the run
after training began), 2 (a mistake, one line, before training), 130 (interrupted by SIGINT, Ctrl-C) or 143 (by
SIGTERM, what ``timeout``, SLURM, Docker and Kubernetes send): go on with ``--resume``. :class:`Interruption` makes
SIGTERM the graceful stop Tune gives SIGINT.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import re
import signal
import socket
import sys
import threading
import time
from pathlib import Path

import ray
from ray import tune
from ray.tune import Callback

from rllib_factored.core import upstream

from rllib_factored.results import compare

from rllib_factored.run import schedulers
from rllib_factored.results.analysis import EVAL_RETURN, RETURN, save_results, shown
from rllib_factored.discovery.discover_in_run import GRAPH_FILE as DISCOVERED_GRAPH
from rllib_factored.run.experiment import Experiment
from rllib_factored.discovery.graph_check_in_run import MISSING, MISSING_EDGES
from rllib_factored.core.outputs import RunLock, check_folder, check_name
from rllib_factored.core.resumable import NewestCheckpointFirst


def run(experiments: list[Experiment], address: str | None = None, resume: bool = False,
        exact_resources: bool = False, save: Path | None = None, max_failures: int = 0,
        as_test: float | None = None) -> int:
    """Runs the experiments one after the other on a local Ray or the cluster at ``address`` (default
    ``RAY_ADDRESS``), fitting each to a local Ray's CPUs unless ``exact_resources`` (:func:`fit_resources`), each
    one's curves saved under ``save`` if given, a failed trial restarted up to ``max_failures`` times from its
    last checkpoint; with ``as_test``, a run where some experiment's trials never reached that return fails;
    the exit status (this module's docstring)."""
    missed = []
    attached = bool(address or os.environ.get("RAY_ADDRESS"))
    interruption = Interruption()
    locks = contextlib.ExitStack()
    try:
        for experiment in experiments:  # before Ray starts: another command's run folder is refused
            locks.enter_context(RunLock(run_path(experiment), f"experiment {experiment.name!r}"))
        ray.init(address=address, include_dashboard=False, log_to_driver=False)  # address None -> RAY_ADDRESS
        with interruption:  # after ray.init, whose own SIGTERM handler exits at once
            for experiment in experiments:
                fit_resources(experiment, ray.cluster_resources(), attached, exact_resources)
            for experiment in experiments:
                try:
                    results = train(experiment, resume=resume, save=save, interruption=interruption,
                                    max_failures=max_failures)
                except Exception as e:
                    if interruption.signal is not None:  # Ray's processes ended by the same signal: the stop failed
                        raise KeyboardInterrupt from None
                    if not isinstance(e, ValueError):
                        raise
                    print(f"rllib: error: experiment {experiment.name!r}: {e}", file=sys.stderr)
                    return 1  # after training began: a failed run, not a refusal (2)
                stopped = unfinished(results, interruption, experiment.scheduler is not None)
                if interruption.poll():
                    print(f"rllib: interrupted{interruption.by()}: {len(stopped)} trial(s) of {experiment.name!r} did "
                          f"not finish; go on with the same command and --resume", file=sys.stderr)
                    return interruption.exit_status()
                if stopped:  # Tune stopped them itself (its own error, above): a failed run, not an interruption
                    print(f"rllib: error: experiment {experiment.name!r}: Tune stopped with {len(stopped)} trial(s) "
                          f"unfinished and no signal came (its error is above); --resume goes on with them",
                          file=sys.stderr)
                    return 1
                if any(r.error is not None for r in results):
                    return 1
                if as_test is not None and not reached(results, as_test, experiment.name):
                    missed.append(experiment.name)
    except ValueError as e:
        print(f"rllib: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # a second signal, or one outside Tune's run (starting Ray, between experiments)
        interruption.signal = interruption.signal or signal.SIGINT
        print(f"rllib: interrupted{interruption.by()}; go on with the same command and --resume", file=sys.stderr)
        return interruption.exit_status()
    finally:
        ray.shutdown()
        locks.close()
    if missed:
        print(f"rllib: --as-test failed: {', '.join(missed)} did not reach --stop-reward {as_test:g}", file=sys.stderr)
        return 1
    return 0


def reached(results, target: float, name: str) -> bool:
    """Whether some trial reached ``target`` at some iteration (RLlib's ``check_learning_achieved``): by its greedy
    evaluation's return where it evaluates, else by its training return; says which, in one line."""
    best, by = -math.inf, "training"
    for r in results:
        df = r.metrics_dataframe
        for key, kind in ((upstream.EVAL_EPISODE_RETURN, "evaluation"), (upstream.EPISODE_RETURN, "training")):
            if df is not None and key in df.columns and df[key].notna().any():
                if float(df[key].max()) > best:
                    best, by = float(df[key].max()), kind
                break
    print(f"{name}: --as-test: the best {by} return of its {len(results)} trial(s), {best:.4g}, "
          f"{'reached' if best >= target else 'did not reach'} --stop-reward {target:g}", flush=True)
    return best >= target


def check_outputs(experiments: list[Experiment], save: Path | None = None) -> None:
    """Every place the run will write, before anything starts: each experiment's name one folder, its storage
    path a folder that is or can be made and written to, and ``--save``'s too; a ValueError naming it."""
    for experiment in experiments:
        check_name(experiment.name, "experiment name")
        check_folder(os.path.dirname(run_path(experiment)), f"experiment {experiment.name!r}: --storage-path")
    if save is not None:
        check_folder(save, "--save")


#: What Tune logs about an interruption, which the command says once in its own words (the ``--resume`` hint, the
#: trials that did not finish): its "Stop signal received", "Resume experiment with: Tuner.restore(...)", and a
#: "Failed to fetch metrics" for each trial that had not started yet, once per reading of the results.
TUNE_CHATTER = {"ray.tune.tune": ("Stop signal received", "Experiment has been interrupted"),
                "ray.tune.analysis.experiment_analysis": ("Failed to fetch metrics",)}


def _drop_tune_chatter(record: logging.LogRecord) -> bool:
    return not str(record.msg).startswith(TUNE_CHATTER.get(record.name, ()))


class Interruption:
    """While entered, SIGTERM does what SIGINT does: inside Tune's run, its graceful stop (the experiment state
    saved, the trials stopped); elsewhere, or a second time, a KeyboardInterrupt. It remembers the signal, for
    the exit status (128 + its number) and for telling trials it stopped from trials that failed.

    A SIGTERM sent to the whole process group (``timeout``, SLURM) ends Ray's own processes with the driver's, and
    Tune's graceful stop then waits on them forever: where the stop has not ended ``grace_s`` seconds after the
    signal (Docker's own grace is 10 s), the command says so and exits 143 itself. Tune saves its state first
    thing, and ``--resume`` goes on from each trial's newest whole checkpoint either way."""

    def __init__(self, grace_s: float = 5.0):
        self.signal: int | None = None
        self.grace_s = grace_s
        self._previous = None

    def __enter__(self):
        self._previous = signal.signal(signal.SIGTERM, self._on_sigterm)
        # every signal this process receives, whoever handles it (Tune handles SIGINT itself), is written here
        self._read, self._write = socket.socketpair()
        self._read.setblocking(False), self._write.setblocking(False)
        self._wakeup = signal.set_wakeup_fd(self._write.fileno(), warn_on_full_buffer=False)
        for name in TUNE_CHATTER:
            logging.getLogger(name).addFilter(_drop_tune_chatter)
        return self

    def __exit__(self, *exc):
        self.poll()
        signal.set_wakeup_fd(self._wakeup)
        self._read.close(), self._write.close()
        signal.signal(signal.SIGTERM, self._previous)
        for name in TUNE_CHATTER:
            logging.getLogger(name).removeFilter(_drop_tune_chatter)

    def _on_sigterm(self, signum, frame):
        if self.signal is None:
            watchdog = threading.Timer(self.grace_s, self._give_up)
            watchdog.daemon = True
            watchdog.start()
        self.signal = signal.SIGTERM
        handler = signal.getsignal(signal.SIGINT)  # Tune's during its run, restored by it after the first signal
        if callable(handler) and handler is not signal.default_int_handler:
            handler(signal.SIGINT, frame)
        else:
            raise KeyboardInterrupt

    def poll(self) -> int | None:
        """The signal that stopped the run, if one came: SIGTERM (handled here) or SIGINT (handled by Tune)."""
        try:
            received = self._read.recv(4096)
        except (BlockingIOError, OSError):
            received = b""
        if self.signal is None and signal.SIGINT in received:
            self.signal = signal.SIGINT
        return self.signal

    def _give_up(self) -> None:
        print(f"rllib: interrupted by SIGTERM: Ray's processes did not answer within {self.grace_s:g} s (the signal "
              f"reached them too); go on with the same command and --resume", file=sys.stderr, flush=True)
        upstream.kill_local_ray_processes()
        os._exit(self.exit_status())

    def by(self) -> str:
        return f" by {signal.Signals(self.signal).name}" if self.signal else ""

    def exit_status(self) -> int:
        return 128 + int(self.signal or signal.SIGINT)


def fit_resources(experiment: Experiment, cluster: dict, attached: bool, exact: bool = False) -> None:
    """A trial that asks more than Ray has would wait forever in Tune.

    On a local Ray an RLlib trial whose env runners do not fit samples on the learner's process instead, with the
    same number of envs in total (``num_env_runners=0``, ``num_envs_per_env_runner`` = runners x envs each): the
    parallelism changes, not the algorithm; one line says so. ``exact`` (``--exact-resources``) keeps the request
    and makes it an error naming the setting. On an attached cluster, which an autoscaler may grow, the request
    stands and a warning says what it needs.
    """
    short = _shortfall(experiment, cluster)
    if short is None:
        return
    config = experiment.config
    runners, envs = getattr(config, "num_env_runners", 0), getattr(config, "num_envs_per_env_runner", 1)
    if not attached and not exact and isinstance(runners, int) and runners > 0 and isinstance(envs, int):
        config.env_runners(num_env_runners=0, num_envs_per_env_runner=runners * envs)
        print(f"rllib: {experiment.name}: {short}; sampling on the learner's process instead, with the same "
              f"{runners * envs} envs (num_env_runners=0, num_envs_per_env_runner={runners * envs}); "
              f"--exact-resources keeps the request", flush=True)
        short = _shortfall(experiment, cluster)
        if short is None:
            return
    message = (f"experiment {experiment.name!r}: {short}; lower it, e.g. --config '{{\"num_env_runners\": 0}}'")
    if attached:
        print(f"rllib: warning: {message}", file=sys.stderr)
        return
    raise ValueError(message)


def _shortfall(experiment: Experiment, cluster: dict) -> str | None:
    """What the first trial that does not fit asks for, in words; None when every trial fits."""
    for config in experiment.trial_configs():
        request = experiment.trainable.default_resource_request(config)
        if request is None:  # a plain Tune trainable: one CPU
            continue
        for resource, amount in request.required_resources.items():
            if amount > cluster.get(resource, 0):
                return (f"a trial needs {amount:g} {resource} (num_env_runners={config.num_env_runners}, plus the "
                        f"learner), but Ray has {cluster.get(resource, 0):g}")
    return None


def check_resumable(experiments: list[Experiment]) -> None:
    """``--resume`` with no saved run for any of the experiments is a mistake (a wrong --storage-path, say)."""
    if not any(tune.Tuner.can_restore(run_path(e)) for e in experiments):
        raise ValueError("no run to resume: " + ", ".join(f"experiment {e.name!r} has none in {run_path(e)}"
                                                          for e in experiments))


def tracking(experiment: Experiment) -> list:
    """Tune's MLflow and W&B loggers where the experiment asks for them (``--mlflow``, ``--wandb``): each trial one
    run, its config as params and every result's numbers as metrics, in the experiment (group) of the same name."""
    callbacks = []
    if experiment.mlflow is not None:
        from ray.air.integrations.mlflow import MLflowLoggerCallback

        callbacks.append(MLflowLoggerCallback(tracking_uri=experiment.mlflow, experiment_name=experiment.name))
    if experiment.wandb is not None:  # W&B's own settings decide online or offline (WANDB_MODE, wandb login)
        from ray.air.integrations.wandb import WandbLoggerCallback

        callbacks.append(WandbLoggerCallback(project=experiment.wandb, group=experiment.name,
                                             dir=os.path.dirname(run_path(experiment))))
    return callbacks


def wandb_project(value: str, experiment: Experiment) -> str:
    """``--wandb``'s project (the experiment's name where none is given), once W&B can log: with an API key
    (``wandb login``, ``WANDB_API_KEY``), or to local files with ``WANDB_MODE=offline`` (``wandb sync`` uploads
    them later)."""
    try:
        import wandb
    except ImportError as e:
        raise ValueError(f"--wandb needs W&B ({e}): pip install 'rllib-factored[tracking]'") from None
    if os.environ.get("WANDB_MODE") not in ("offline", "disabled") and not wandb.login(prompt=False, verify=False):
        raise ValueError("--wandb: W&B has no API key here (wandb login, or WANDB_API_KEY); or set "
                         "WANDB_MODE=offline to log to local files beside the results (wandb sync uploads them)")
    return value or experiment.name


def mlflow_uri(value: str, experiment: Experiment) -> str:
    """``--mlflow``'s tracking URI: as given, or (``--mlflow`` alone) an SQLite store beside the run's results
    (``mlflow.db``; MLflow 3 refuses its old file store)."""
    try:
        import mlflow  # noqa: F401
        if not value:
            import alembic  # noqa: F401  (MLflow's SQLite store)
            import sqlalchemy  # noqa: F401
    except ImportError as e:
        raise ValueError(f"--mlflow needs MLflow and, for its local SQLite store, SQLAlchemy and Alembic ({e}): "
                         f"pip install 'rllib-factored[tracking]'") from None
    if value:
        return value
    return f"sqlite:///{Path(os.path.dirname(run_path(experiment)), 'mlflow.db')}"


def run_path(experiment: Experiment) -> str:
    """Where Tune writes the experiment's run: ``<storage path>/<name>``."""
    return os.path.join(os.path.abspath(experiment.storage_path or os.path.expanduser("~/ray_results")),
                        experiment.name)


def train(experiment: Experiment, resume: bool = False, save: Path | None = None,
          interruption: Interruption | None = None, max_failures: int = 0):
    """Runs one experiment with Tune, or with ``resume`` goes on with its interrupted run where there is one;
    prints a line per iteration and, at the end, where the results are, their report, and with ``save`` the file
    its curves were saved in."""
    path = run_path(experiment)
    if resume and tune.Tuner.can_restore(path):
        tuner = tune.Tuner.restore(path, experiment.trainable, resume_errored=True)
    else:
        tuner = tune.Tuner(
            experiment.trainable, param_space=experiment.param_space,
            tune_config=tune.TuneConfig(num_samples=experiment.num_samples, scheduler=experiment.scheduler,
                                        search_alg=experiment.search_alg,
                                        trial_dirname_creator=None if experiment.search_alg is None else short_name,
                                        max_concurrent_trials=experiment.max_concurrent_trials),
            run_config=tune.RunConfig(
                name=experiment.name, storage_path=os.path.dirname(path), stop=experiment.stop, verbose=0,
                failure_config=tune.FailureConfig(max_failures=max_failures),
                callbacks=[ProgressLines(experiment.stop, experiment.n_trials), NewestCheckpointFirst(),
                           *tracking(experiment)],
                checkpoint_config=checkpoint_config(experiment)))
    results = tuner.fit()
    for r in results:  # Tune continues a restored trial's progress.csv with other fields, and repeats iterations
        upstream.rewrite_progress_csv(r.path)
    left_out = unfinished(results, interruption, experiment.scheduler is not None)
    errors = [r for r in results if r.error and (r.metrics or {}).get("trial_id", "") not in left_out]
    if left_out:  # without a signal, Tune stopped them itself (its storage unwritable, say): not an interruption
        how = "interrupted" if interruption is not None and interruption.poll() else "stopped by Tune (no signal came)"
        print(f"{experiment.name}: {len(results)} trial(s): {len(results) - len(left_out) - len(errors)} finished, "
              f"{len(errors)} failed, {len(left_out)} {how}; results in {path}", flush=True)
    else:
        print(f"{experiment.name}: {len(results)} trial(s), {len(errors)} failed; results in {path}", flush=True)
    for r in errors:
        print(f"  failed: {r.path}: {error_cause(r.error)}", file=sys.stderr)
    if experiment.scheduler is not None and not left_out:  # ended short of the budget: the scheduler stopped it
        key, limit = schedulers.budget(experiment)
        short = [r.metrics or {} for r in results if r.error is None and (r.metrics or {}).get(key, limit) < limit]
        for m in sorted(short, key=lambda m: m.get("training_iteration", 0)):
            print(f"  stopped early by {type(experiment.scheduler).__name__}: {m.get('trial_id', '?')} at iteration "
                  f"{m.get('training_iteration', '?')} ({int(m.get('num_env_steps_sampled_lifetime', 0)):,} env steps)",
                  flush=True)
    restarted = restarted_trials(results)
    if restarted:
        print(f"{experiment.name}: {len(restarted)} trial(s) failed and were restarted from their last checkpoint: "
              + ", ".join(f"{trial} ({cause})" for trial, cause in restarted.items()), flush=True)
    if max_failures or restarted:
        print(f"{experiment.name}: trials lost {len(errors)} of {len(results)}", flush=True)
    try:
        df = compare.load(path)
    except ValueError:  # no trial reported a return yet (interrupted in its first iteration)
        print(f"{experiment.name}: no reported returns to compare yet", flush=True)
        return results
    if left_out:  # an interrupted run: a report over the trials that ended, not over where the others stopped
        print(f"{experiment.name}: {len(left_out)} trial(s) did not finish; the report and saved curves leave them "
              f"out (--resume finishes them)", flush=True)
        df = df[~df["trial"].isin(left_out)]
        if df.empty:
            print(f"{experiment.name}: no finished trial to compare yet", flush=True)
            return results
    print(compare.report(df, experiment.name), flush=True)
    if save is not None:
        print(f"{experiment.name}: curves saved in {save_results(df, Path(save) / f'{experiment.name}.csv.gz')}",
              flush=True)
    return results


def short_name(trial) -> str:
    """A searched trial's folder: its trainable and id (Tune would name it after every key of the searcher's
    config)."""
    return f"{trial.trainable_name}_{trial.trial_id}"


def restarted_trials(results) -> dict[str, str]:
    """Trial id -> the first line of why it failed, for each trial that failed and went on (Tune keeps the
    ``error.txt`` of a failure in the trial folder, also once a restart has finished it)."""
    out = {}
    for r in results:
        error = Path(r.path) / "error.txt" if r.path else None
        if r.error is None and error is not None and error.is_file():
            out[(r.metrics or {}).get("trial_id", Path(r.path).name)] = raised_line(error.read_text(errors="replace"))
    return out


def unfinished(results, interruption: Interruption | None = None, early_stopping: bool = False) -> set[str]:
    """The trial ids (``analysis``'s ``trial`` column) of the trials an interruption stopped: not done, and no
    error, or any error after a signal (a SIGTERM to the process group ends Ray's workers too: ``--resume`` goes on
    with them). A trial that never started has no id and no rows. With ``early_stopping`` (a scheduler that stops
    trials: ``--scheduler``) a trial that ended short without a signal was stopped by it, not interrupted."""
    signalled = interruption is not None and interruption.poll() is not None
    if early_stopping and not signalled:
        return set()
    return {(r.metrics or {}).get("trial_id", "") for r in results
            if (r.error is None or signalled) and not (r.metrics or {}).get("done")}


def error_cause(error: BaseException) -> str:
    """The one line that says why a trial failed: the original exception's, not Ray's wrapper around it."""
    cause = getattr(error, "cause", None)  # RayTaskError keeps the exception raised in the trial
    if isinstance(cause, BaseException) and cause is not error:
        return error_cause(cause)
    return raised_line(str(error), default=f"{type(error).__name__}: ")


def raised_line(text: str, default: str = "") -> str:
    """The last ``SomeError: ...`` line of a traceback's text, else ``default`` and its last line."""
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    raised = [line for line in lines if re.match(r"^[\w.]+(Error|Exception|Interrupt)\b.*:", line)]
    return raised[-1] if raised else f"{default}{lines[-1] if lines else ''}"


def checkpoint_config(experiment: Experiment) -> tune.CheckpointConfig:
    """Tune's checkpoint settings of an experiment: its frequency, and which it keeps (``--keep-best K``: the K
    best by the greedy evaluation's return where the trials evaluate, else by the training return)."""
    if experiment.keep_best is None:
        return tune.CheckpointConfig(checkpoint_frequency=experiment.checkpoint_freq,
                                     checkpoint_at_end=experiment.checkpoint_at_end,
                                     num_to_keep=experiment.keep_checkpoints_num)
    return tune.CheckpointConfig(checkpoint_frequency=experiment.checkpoint_freq,
                                 checkpoint_at_end=experiment.checkpoint_at_end, num_to_keep=experiment.keep_best,
                                 checkpoint_score_attribute=upstream.checkpoint_score_key(
                                     EVAL_RETURN if experiment.evaluation_interval else RETURN),
                                 checkpoint_score_order="max")


#: Stop keys that measure how far a trial has come (a return threshold does not).
PROGRESS_KEYS = ("num_env_steps_sampled_lifetime", "training_iteration", "time_total_s")


class ProgressLines(Callback):
    """A line per trial start (its grid point) and per training iteration: steps (of the stop's, where it stops on
    steps), return, time per iteration, and an estimate of the time left for the whole run. In a resumed run the
    trials that had finished count as done and the estimate comes from the progress made since the resume."""

    def __init__(self, stop: dict | None = None, n_trials: int = 1):
        self._start = time.time()
        self._stop = {k: v for k, v in (stop or {}).items() if k in PROGRESS_KEYS and isinstance(v, (int, float))}
        self._n_trials, self._done, self._base, self._missing = max(n_trials, 1), {}, {}, {}

    def setup(self, **info):  # the run's start, also when a resumed run brings this callback back
        self._start, self._done, self._base = time.time(), {}, {}

    def on_trial_start(self, iteration, trials, trial, **info):
        point = ", ".join(f"{k}={shown(k, v)}" for k, v in (trial.evaluated_params or {}).items())
        print(f"{trial.trial_id} started{': ' + point if point else ''}", flush=True)
        self._base[trial.trial_id] = self._fraction(trial.last_result or {})  # a restored trial starts part-way

    def on_trial_result(self, iteration, trials, trial, result, **info):
        if "discovery/edges" in result:  # the first result of a trial that found its graph (graph: discover)
            found = (f"found in {result['discovery/seconds']:.0f} s from {int(result['discovery/env_steps']):,} random "
                     f"transitions" if result["discovery/seconds"] else "read back from its first start")
            print(f"{trial.trial_id} graph: discover: {int(result['discovery/edges'])} edges, {found}: "
                  f"{os.path.join(trial.path or '', DISCOVERED_GRAPH)}", flush=True)
        missing = result.get(MISSING)
        if missing is not None and missing != self._missing.get(trial.trial_id, ""):  # graph_check_interval
            self._missing[trial.trial_id] = missing
            print(f"{trial.trial_id} WARNING graph check: the data shows {int(result[MISSING_EDGES])} edge(s) the "
                  f"model's graph lacks: {missing}" if missing else
                  f"{trial.trial_id} graph check: the data now shows no edge the model's graph lacks", flush=True)
        ret = result.get("env_runners", {}).get("episode_return_mean")
        ret = f"{ret:9.3f}" if isinstance(ret, (int, float)) else "        -"
        steps = result.get("num_env_steps_sampled_lifetime", 0)
        target = self._stop.get("num_env_steps_sampled_lifetime")
        of = f" / {int(target):,}" if target else ""
        line = (f"[{time.time() - self._start:7.1f}s] {trial.trial_id} iter {result.get('training_iteration', 0):4d}"
                f"  steps {int(steps):>9,}{of}  return {ret}  ({result.get('time_this_iter_s', 0):.1f}s/iter)")
        if self._stop:
            done = self._fraction(result)
            if done < self._base.get(trial.trial_id, 0.0):  # restored without a checkpoint: it started over
                self._base[trial.trial_id] = 0.0
            self._done[trial.trial_id] = done
            line += f"  {self._eta(trials)}"
        print(line, flush=True)

    def _fraction(self, result: dict) -> float:
        return min(max((result.get(k, 0) / v for k, v in self._stop.items()), default=0.0), 1.0)

    def _eta(self, trials) -> str:
        """The run's time left: the fraction of all trials' budgets done (a trial finished before a resume counts
        whole), at the pace of the progress made in this process."""
        finished = {t.trial_id for t in trials if t.status == "TERMINATED"} - set(self._done)
        done = (len(finished) + sum(self._done.values())) / self._n_trials
        here = sum(d - self._base.get(t, 0.0) for t, d in self._done.items()) / self._n_trials
        if here <= 0:
            return f"run {done:.0%}"
        left = (time.time() - self._start) * max(1 - done, 0.0) / here
        return f"run {done:.0%}, ~{left / 60:.0f} min left" if left >= 60 else f"run {done:.0%}, ~{left:.0f} s left"

    def on_trial_error(self, iteration, trials, trial, **info):
        print(f"{trial.trial_id} failed", flush=True)
