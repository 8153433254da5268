"""The Tune runner behind ``rllib train`` and ``rllib benchmark``: experiments run one after the other on a local
Ray or a cluster, each fitted to the resources there (:mod:`.resources`), with a line per iteration
(:mod:`.progress`) and the report at the end.

:func:`run` starts Ray and runs the experiments (:func:`train` each: a new Tune run, or with ``resume`` the
interrupted one going on). The exit status: 0, 1 (a trial failed, or the run after training began), 2 (a mistake,
one line, before training), 130 (interrupted by SIGINT, Ctrl-C) or 143 (by SIGTERM, what ``timeout``, SLURM,
Docker and Kubernetes send, made Tune's graceful stop by :mod:`.interruption`): go on with ``--resume``.
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import signal
import sys
from pathlib import Path

import ray
from ray import tune

from rllib_factored.core import upstream
from rllib_factored.core.outputs import RunLock, check_folder, check_name, ray_session
from rllib_factored.core.resumable import NewestCheckpointFirst
from rllib_factored.results import compare
from rllib_factored.results.analysis import EVAL_RETURN, RETURN, save_results
from rllib_factored.run import schedulers
from rllib_factored.run.experiment import Experiment, run_path
from rllib_factored.run.interruption import Interruption
from rllib_factored.run.progress import ProgressLines, short_name
from rllib_factored.run.resources import fit_resources
from rllib_factored.run.tracking import tracking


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
        locks.enter_context(ray_session(address))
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
                if results.num_errors or any(r.error is not None for r in results):  # stored or not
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


def check_resumable(experiments: list[Experiment]) -> None:
    """``--resume`` with no saved run for any of the experiments is a mistake (a wrong --storage-path, say)."""
    if not any(tune.Tuner.can_restore(run_path(e)) for e in experiments):
        raise ValueError("no run to resume: " + ", ".join(f"experiment {e.name!r} has none in {run_path(e)}"
                                                          for e in experiments))


def train(experiment: Experiment, resume: bool = False, save: Path | None = None,
          interruption: Interruption | None = None, max_failures: int = 0):
    """Runs one experiment with Tune, or with ``resume`` goes on with its interrupted run where there is one;
    prints a line per iteration and, at the end, where the results are, their report, and with ``save`` the file
    its curves were saved in."""
    path = run_path(experiment)
    progress = None  # a restored run brings back its own callbacks
    if resume and tune.Tuner.can_restore(path):
        tuner = tune.Tuner.restore(path, experiment.trainable, resume_errored=True)
    else:
        progress = ProgressLines(experiment.stop, experiment.n_trials)
        tuner = tune.Tuner(
            experiment.trainable, param_space=experiment.param_space,
            tune_config=tune.TuneConfig(num_samples=experiment.num_samples, scheduler=experiment.scheduler,
                                        search_alg=experiment.search_alg,
                                        trial_dirname_creator=None if experiment.search_alg is None else short_name,
                                        max_concurrent_trials=experiment.max_concurrent_trials),
            run_config=tune.RunConfig(
                name=experiment.name, storage_path=os.path.dirname(path), stop=experiment.stop, verbose=0,
                failure_config=tune.FailureConfig(max_failures=max_failures),
                callbacks=[progress, NewestCheckpointFirst(),
                           *tracking(experiment)],
                checkpoint_config=checkpoint_config(experiment)))
    results = tuner.fit()
    for r in results:  # Tune continues a restored trial's progress.csv with other fields, and repeats iterations
        try:
            upstream.rewrite_progress_csv(r.path)
        except OSError as e:  # the storage gone read-only: the run's own outcome is what to report
            print(f"rllib: warning: {r.path}: could not rewrite progress.csv ({e.strerror or e})", file=sys.stderr)
    lost = errors_not_stored(results, progress)
    left_out = unfinished(results, interruption, experiment.scheduler is not None) - set(lost)
    errors = [r for r in results if r.error and (r.metrics or {}).get("trial_id", "") not in left_out]
    if left_out:  # without a signal, Tune stopped them itself (its storage unwritable, say): not an interruption
        how = "interrupted" if interruption is not None and interruption.poll() else "stopped by Tune (no signal came)"
        print(f"{experiment.name}: {len(results)} trial(s): {len(results) - len(left_out) - len(errors) - len(lost)} "
              f"finished, {len(errors) + len(lost)} failed, {len(left_out)} {how}; results in {path}", flush=True)
    else:
        print(f"{experiment.name}: {len(results)} trial(s), {len(errors) + len(lost)} failed; results in {path}",
              flush=True)
    for r in errors:
        print(f"  failed: {r.path}: {error_cause(r.error)}", file=sys.stderr)
    for trial, cause in lost.items():
        print(f"  failed: {trial}: {cause} (its error is not in the storage, which could not be written)",
              file=sys.stderr)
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


def restarted_trials(results) -> dict[str, str]:
    """Trial id -> the first line of why it failed, for each trial that failed and went on (Tune keeps the
    ``error.txt`` of a failure in the trial folder, also once a restart has finished it)."""
    out = {}
    for r in results:
        error = Path(r.path) / "error.txt" if r.path else None
        if r.error is None and error is not None and error.is_file():
            out[(r.metrics or {}).get("trial_id", Path(r.path).name)] = raised_line(error.read_text(errors="replace"))
    return out


def errors_not_stored(results, progress: ProgressLines | None) -> dict[str, str]:
    """Trial id -> why, for each trial that errored but whose error Tune's results do not hold: Tune reads a
    trial's error back from the storage, so where the storage could not be written (gone read-only, say) the
    trial looks unfailed. The driver's own record (``progress``) names them; a restored run, which has none,
    gets them counted by Tune's trial states."""
    stored = {(r.metrics or {}).get("trial_id") for r in results if r.error is not None}
    lost = {}
    for trial, error_file in (progress.failed if progress else {}).items():
        if trial not in stored:
            try:
                lost[trial] = raised_line(Path(error_file).read_text(errors="replace"))
            except (OSError, TypeError):  # no error file (None), or none to read
                lost[trial] = "its error file could not be read"
    uncounted = results.num_errors - len(stored) - len(lost)
    if uncounted > 0:
        lost[f"{uncounted} more trial(s)"] = "errored (Tune's trial states say so; the lines 'ID failed' above name them)"
    return lost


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


