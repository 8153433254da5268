"""``graph: discover``: a trial learns its graph from its own first transitions, then builds its model.

With ``model_config: {graph: discover}`` a PPO, DQN or FastDQN trial, before its first iteration, collects
``discover.steps`` transitions of a random policy in its own process (on whichever node Tune placed it), discovers
the env's transition graph from them (:func:`rllib_factored.discovery.discovery.discover`, over the env's own groups where
the env states a graph, else one group per entry) and builds its module with the graph it needs: the policy graph
of what it found (PPO's policy, DQN's Q over action components), and its value graph for a factored critic.

- The collected steps count in the trial's env steps: ``num_env_steps_sampled_lifetime``, which the stop reads,
  includes them, so at the same budget a trial with a hand-written graph trains ``steps`` more (a fair
  comparison). The algorithm's own schedules (epsilon, learning starts) count only its own steps. PPO samples a
  whole train batch an iteration, so the stop falls on the same step as a hand-written graph's only where
  ``steps`` is a multiple of it: otherwise the driver warns, with both trials' end (:func:`budget_overshoot`).
- The graph found is written to the trial folder (``discovered_graph.yaml``, a graph file ``model_config: {graph:
  ...}`` reads; every edge's score in ``discovery.json.gz``) and printed as one line. A trial that Tune restores
  reads it back from there, and every checkpoint carries it in its config: no checkpoint restore rediscovers.

The driver checks a trial before Ray starts with the graph that has every edge discovery could find (the
groups' dense graph): its sizes and memory are an upper bound of what the trial builds.
"""

from __future__ import annotations

import tempfile
import time
from typing import Mapping

from rllib_factored.discovery.discovery import Discovery, discover, edges_of, transition_groups
from rllib_factored.envs.access import env_graph
from rllib_factored.graphs.graph import TransitionGraph, policy_graph
from rllib_factored.graphs.graph_source import graph_of_kind, is_discover
from rllib_factored.models.model_config import KIND_OF_KEY, DiscoverSettings
from rllib_factored.models.transitions import Transitions, check_memory

#: The files a discovering trial writes to its folder.
GRAPH_FILE, SCORES_FILE = "discovered_graph.yaml", "discovery.json.gz"


class UnequalBudgetWarning(UserWarning):
    """A discovering trial will stop past (or short of) the env steps a hand-written graph's trial stops at."""


def budget_overshoot(config, stop: Mapping) -> str | None:
    """Where a discovering PPO trial stops at other env steps than the same trial with its graph given, the
    sentence that says so; else None. PPO samples ``total_train_batch_size`` env steps an iteration and Tune
    reads the stop after each, so a discovery of ``steps`` that is not a multiple of it moves the stop's
    iteration boundary (5,000 steps and a batch of 25,000: 205,000 env steps against 200,000)."""
    from ray.rllib.algorithms.ppo import PPOConfig

    budget = stop.get("num_env_steps_sampled_lifetime", stop.get("timesteps_total"))
    keys = wanted_keys(config.model_config or {}) if isinstance(config, PPOConfig) else []
    if not keys or not budget:
        return None
    steps, batch = DiscoverSettings.read((config.model_config or {}).get("discover")).steps, config.total_train_batch_size
    given = -(-budget // batch) * batch
    found = steps + max(-(-(budget - steps) // batch), 0) * batch
    if found == given:
        return None
    return (f"model_config 'discover' 'steps' {steps:,} is not a multiple of the {batch:,} env steps PPO samples an "
            f"iteration: with the stop at {budget:,} env steps its trials stop at {found:,}, the same trials with "
            f"their graph given at {given:,}; for equal budgets give 'steps' a multiple of {batch:,}")


def wanted_keys(model_config: Mapping) -> list[str]:
    """The graph keys of a model_config that ask for discovery."""
    return [key for key in KIND_OF_KEY if is_discover(model_config.get(key))]


def groups_of(env, env_config) -> TransitionGraph | None:
    """The env's own transition graph as transitions show it (discovery uses its groups; a termination in parts is
    one ``done``, :meth:`~rllib_factored.graphs.graph.TransitionGraph.single_termination`), or None where it states
    none."""
    try:
        return env_graph(env, env_config, "transition").single_termination()
    except ValueError:
        return None


def with_graphs(model_config: Mapping, transition: TransitionGraph) -> dict:
    """model_config with each ``discover`` graph key replaced by that kind of ``transition``, as a dict. An action
    the data linked to no reward sees the whole observation (:func:`policy_graph`'s ``unreached="all"``)."""
    out = {k: v for k, v in model_config.items() if k != "discover"}
    for key in wanted_keys(model_config):
        kind = KIND_OF_KEY[key]
        graph = policy_graph(transition, unreached="all") if kind == "policy" else graph_of_kind(transition, kind)
        out[key] = graph.to_dict()
    return out


def most_graph(env, env_config, probe: Transitions | None = None) -> TransitionGraph:
    """Every edge discovery could find: the dense graph over the env's groups (one per entry where it has none),
    sized by ``probe`` (one transition of the env; collected here if not given)."""
    return transition_groups(groups_of(env, env_config), probe or Transitions.collect(env, 1, env_config))


def placeholder(model_config: Mapping, env, env_config) -> dict:
    """model_config as the driver checks it: every discovered graph at its most (:func:`most_graph`)."""
    settings = DiscoverSettings.read(model_config.get("discover"))
    probe = Transitions.collect(env, 1, env_config)
    check_memory(settings.steps, probe, "model_config 'discover' 'steps'")
    return with_graphs(model_config, most_graph(env, env_config, probe))


def discover_from(data: Transitions, env, env_config, settings: DiscoverSettings, seed: int) -> Discovery:
    """The discovery of a trial from its transitions ``data``, over its env's groups."""
    return discover(data, groups_of(env, env_config), alpha=settings.alpha, max_steps=settings.fit_steps, seed=seed)


def saved_discovery(storage) -> Discovery | None:
    """The discovery an earlier start of this trial wrote to its folder (Tune's ``StorageContext``), or None."""
    from pyarrow.fs import LocalFileSystem, copy_files

    if storage is None:  # an algorithm built outside Tune
        return None
    with tempfile.TemporaryDirectory() as local:
        try:
            copy_files(f"{storage.trial_fs_path}/{SCORES_FILE}", f"{local}/{SCORES_FILE}",
                       source_filesystem=storage.storage_filesystem, destination_filesystem=LocalFileSystem())
        except (FileNotFoundError, OSError):
            return None
        return Discovery.load(f"{local}/{SCORES_FILE}")


def save_discovery(storage, found: Discovery) -> None:
    """Writes the graph file and the scores to the trial folder (wherever Tune keeps it: local or cloud)."""
    from pyarrow.fs import LocalFileSystem, copy_files

    if storage is None:
        return
    with tempfile.TemporaryDirectory() as local:
        found.graph.save(f"{local}/{GRAPH_FILE}")
        found.save(f"{local}/{SCORES_FILE}")
        storage.storage_filesystem.create_dir(storage.trial_fs_path, recursive=True)
        for name in (GRAPH_FILE, SCORES_FILE):
            copy_files(f"{local}/{name}", f"{storage.trial_fs_path}/{name}",
                       source_filesystem=LocalFileSystem(), destination_filesystem=storage.storage_filesystem)


def report(found: Discovery, env_steps: int, seconds: float) -> dict:
    """The metrics of a trial's first result that the progress output prints as one line (seconds 0: read back)."""
    return {"discovery/edges": len(edges_of(found.graph)), "discovery/seconds": seconds,
            "discovery/env_steps": env_steps}


class DiscoversGraph:
    """For an RLlib Algorithm: ``graph: discover`` in its module's model_config is found here, in the trial,
    before the algorithm builds its modules (the module docstring says how)."""

    def setup(self, config):
        self._discovery_steps, self._discovery_report = 0, {}
        model_config = dict(self.config.model_config or {})
        if wanted_keys(model_config):
            settings = DiscoverSettings.read(model_config.get("discover"))
            start = time.perf_counter()
            storage = getattr(self, "_storage", None)  # Tune's
            found = saved_discovery(storage)
            fresh = found is None
            if fresh:
                env, env_config = self.config.env, dict(self.config.env_config or {})
                data = Transitions.collect(env, settings.steps, env_config, seed=int(self.config.seed or 0))
                found = discover_from(data, env, env_config, settings, int(self.config.seed or 0))
                save_discovery(storage, found)
            resolved = self.config.copy(copy_frozen=False)
            resolved.rl_module(model_config=with_graphs(model_config, found.graph))
            resolved.freeze()
            self.config = resolved
            self._discovery_steps = settings.steps
            self._discovery_report = report(found, settings.steps, time.perf_counter() - start if fresh else 0.0)
        super().setup(config)

    def step(self):
        result = super().step()
        if self._discovery_steps:
            for key in ("num_env_steps_sampled_lifetime", "timesteps_total"):
                if key in result:
                    result[key] += self._discovery_steps
            result["discovery/env_steps"] = self._discovery_steps
            result.update(self._discovery_report)  # the first result only: the driver prints it as one line
            self._discovery_report = {}
        return result
