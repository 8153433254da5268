"""The progress output of a run: a line per trial start and per iteration, with the time left for the whole run."""

from __future__ import annotations

import os
import time

from ray.tune import Callback

from rllib_factored.discovery.discover_in_run import GRAPH_FILE as DISCOVERED_GRAPH
from rllib_factored.discovery.graph_check_in_run import MISSING, MISSING_EDGES
from rllib_factored.results.analysis import shown


def short_name(trial) -> str:
    """A searched trial's folder: its trainable and id (Tune would name it after every key of the searcher's
    config)."""
    return f"{trial.trainable_name}_{trial.trial_id}"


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
        #: trial id -> its local error file (or None), for each trial that errored for good in this process: the
        #: driver's own record, which holds where the storage could not take the error (gone read-only, say)
        self.failed: dict[str, str | None] = {}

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
        self.failed[trial.trial_id] = trial.error_file
        print(f"{trial.trial_id} failed", flush=True)
