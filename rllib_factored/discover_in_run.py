"""``graph: discover``: a trial learns its graph from its own first transitions, then builds its model.

With ``model_config: {graph: discover}`` a PPO, DQN or FastDQN trial, before its first iteration, collects
``discover.steps`` transitions of a random policy in its own process (on whichever node Tune placed it), discovers
the env's transition graph from them (:func:`rllib_factored.discovery.discover`, over the env's own groups where
the env states a graph, else one group per entry) and builds its module with the graph it needs: the policy graph
of what it found (PPO's policy, DQN's Q over action components), and its value graph for a factored critic.

- The collected steps count in the trial's env steps: ``num_env_steps_sampled_lifetime``, which the stop reads,
  includes them, so at the same budget a trial with a hand-written graph trains ``steps`` more (a fair
  comparison). The algorithm's own schedules (epsilon, learning starts) count only its own steps.
- The graph found is written to the trial folder (``discovered_graph.yaml``, a graph file ``model_config: {graph:
  ...}`` reads; every edge's score in ``discovery.json.gz``) and printed as one line. A trial that Tune restores
  reads it back from there, and every checkpoint carries it in its config: no checkpoint restore rediscovers.

The driver checks a trial before Ray starts with the graph that has every edge discovery could find (the
groups' dense graph): its sizes and memory are an upper bound of what the trial builds.
"""

from __future__ import annotations

import tempfile
import time
from dataclasses import dataclass
from typing import Mapping

from rllib_factored.discovery import Discovery, discover, edges_of, transition_groups
from rllib_factored.envs.access import env_graph
from rllib_factored.graph import TransitionGraph, policy_graph
from rllib_factored.graph_source import graph_of_kind, is_discover
from rllib_factored.model_config import KIND_OF_KEY, DiscoverSettings
from rllib_factored.transitions import Transitions

#: The files a discovering trial writes to its folder.
GRAPH_FILE, SCORES_FILE = "discovered_graph.yaml", "discovery.json.gz"


def wanted_keys(model_config: Mapping) -> list[str]:
    """The graph keys of a model_config that ask for discovery."""
    return [key for key in KIND_OF_KEY if is_discover(model_config.get(key))]


def groups_of(env, env_config) -> TransitionGraph | None:
    """The env's own transition graph (discovery uses its groups), or None where it states none."""
    try:
        return env_graph(env, env_config, "transition")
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


def placeholder(model_config: Mapping, env, env_config) -> dict:
    """model_config as the driver checks it: every discovered graph at its most, the groups' dense graph."""
    DiscoverSettings.read(model_config.get("discover"))
    probe = Transitions.collect(env, 1, env_config)
    return with_graphs(model_config, transition_groups(groups_of(env, env_config), probe))


def find_graph(env, env_config, settings: DiscoverSettings, seed: int) -> Discovery:
    """The discovery of a trial: ``settings.steps`` random transitions of its env, fit and tested."""
    data = Transitions.collect(env, settings.steps, env_config, seed=seed)
    return discover(data, groups_of(env, env_config), alpha=settings.alpha, max_steps=settings.fit_steps,
                    seed=seed)


class DiscoversGraph:
    """For an RLlib Algorithm: ``graph: discover`` in its module's model_config is found here, in the trial,
    before the algorithm builds its modules (the module docstring says how)."""

    def setup(self, config):
        self._discovery_steps, self._discovery_report = 0, {}
        model_config = dict(self.config.model_config or {})
        if wanted_keys(model_config):
            settings = DiscoverSettings.read(model_config.get("discover"))
            start = time.perf_counter()
            found, fresh = self._discovered(settings)
            seconds = time.perf_counter() - start if fresh else 0.0
            resolved = self.config.copy(copy_frozen=False)
            resolved.rl_module(model_config=with_graphs(model_config, found.graph))
            resolved.freeze()
            self.config = resolved
            self._discovery_steps = settings.steps
            self._discovery_report = {"discovery/edges": len(edges_of(found.graph)), "discovery/seconds": seconds}
        super().setup(config)

    def _discovered(self, settings: DiscoverSettings) -> tuple[Discovery, bool]:
        """(the trial folder's discovery where an earlier start of this trial wrote it, else a new one; whether it
        is new)."""
        from pyarrow.fs import LocalFileSystem, copy_files

        storage = getattr(self, "_storage", None)  # Tune's: None for an algorithm built outside Tune
        with tempfile.TemporaryDirectory() as local:
            if storage is not None:
                try:
                    copy_files(f"{storage.trial_fs_path}/{SCORES_FILE}", f"{local}/{SCORES_FILE}",
                               source_filesystem=storage.storage_filesystem, destination_filesystem=LocalFileSystem())
                    return Discovery.load(f"{local}/{SCORES_FILE}"), False
                except (FileNotFoundError, OSError):
                    pass
            found = find_graph(self.config.env, dict(self.config.env_config or {}), settings,
                               int(self.config.seed or 0))
            if storage is not None:
                found.graph.save(f"{local}/{GRAPH_FILE}")
                found.save(f"{local}/{SCORES_FILE}")
                storage.storage_filesystem.create_dir(storage.trial_fs_path, recursive=True)
                for name in (GRAPH_FILE, SCORES_FILE):
                    copy_files(f"{local}/{name}", f"{storage.trial_fs_path}/{name}",
                               source_filesystem=LocalFileSystem(), destination_filesystem=storage.storage_filesystem)
        return found, True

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
