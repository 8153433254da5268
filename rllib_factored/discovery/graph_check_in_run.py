"""``graph_check_interval: K``: every K iterations a trial checks the graph its model uses against its own recent
transitions, and reports what the data contradicts.

The check is :func:`rllib_factored.discovery.discovery.check_graph` on the latest ``graph_check.transitions`` transitions the
trial already has, with no new collection: FastDQN's replay, PPO's train batch (the episodes of the iteration),
FactoredMCTS's model buffer. Its results land in result.json and TensorBoard as

- ``graph/missing_edges``: edges the data shows that the model's graph lacks (a policy or Q graph: that the
  transition graph discovered from the data gives, :meth:`rllib_factored.discovery.discovery.Discovery.check`);
- ``graph/weakest_gain``: the smallest gain, in nats per transition, of an edge the data shows: how near the
  weakest evidence is to the line;
- ``graph/missing``: those edges as text (``next_cart0 <- push1; ...``), which the progress output prints as one
  warning line when it changes.

The model is not changed: a check reports, it does not refit. A check fits a discovery (seconds to minutes: the
guide's "Graphs from data"), so K should leave the trial most of its time.
"""

from __future__ import annotations

import collections
import math
from typing import Mapping

import numpy as np

from rllib_factored.discovery.discover_in_run import groups_of
from rllib_factored.discovery.discovery import check_graph, transition_groups
from rllib_factored.envs.joint_action import JointActionCodec
from rllib_factored.graphs.graph import FactoredGraph, TransitionGraph
from rllib_factored.models.model_config import GraphCheckSettings
from rllib_factored.models.transitions import Transitions

#: The result keys of a check.
MISSING_EDGES, WEAKEST_GAIN, MISSING = "graph/missing_edges", "graph/weakest_gain", "graph/missing"


def check_metrics(graph: FactoredGraph, data: Transitions, groups: TransitionGraph | None,
                  settings: GraphCheckSettings, seed: int = 0) -> dict:
    """The result keys of ``graph`` checked against ``data`` (over ``groups``: the env's transition graph, or
    None for one group per entry)."""
    check = check_graph(graph, data, transition_groups(groups, data), alpha=settings.alpha,
                        max_steps=settings.fit_steps, seed=seed)
    edges = check.discovery.edges
    shown = edges[edges.kept & ~edges.forced]
    return {MISSING_EDGES: len(check.missing),
            WEAKEST_GAIN: float(shown.gain.min()) if len(shown) else math.nan,
            MISSING: "; ".join(f"{r.output} <- {r.input}" for r in check.missing.itertuples())}


def transitions_of_episodes(episodes, codec: JointActionCodec | None) -> Transitions:
    """The transitions of RLlib ``SingleAgentEpisode`` chunks, in the transition graph's layout: a joint action
    decoded by ``codec`` into its components, reward components from ``info["reward_components"]`` where the env
    reports them."""
    rows = collections.defaultdict(list)
    for episode in episodes:
        obs = np.asarray(episode.get_observations(), np.float32)
        if len(obs) < 2:
            continue
        actions = np.asarray(episode.get_actions())
        infos, rewards = episode.get_infos(), episode.get_rewards()
        done = np.zeros(len(obs) - 1, np.float32)
        done[-1] = float(episode.is_terminated)
        rows["obs"].append(obs[:-1].reshape(len(obs) - 1, -1))
        rows["next_obs"].append(obs[1:].reshape(len(obs) - 1, -1))
        rows["action"].append(np.stack([codec.decode(a) for a in actions]) if codec else
                              actions.reshape(len(actions), -1))
        rows["rewards"].append(np.stack([Transitions.reward_components(r, i) for r, i in zip(rewards, infos[1:])]))
        rows["done"].append(done)
    if not rows:
        raise ValueError("graph check: the trial has no transitions yet")
    return Transitions(**{k: np.concatenate(v) for k, v in rows.items()})


def codec_of(model_config: Mapping) -> JointActionCodec | None:
    """The joint-action codec of a factored Q over a joint ``Discrete`` action (``action_nvec``), else None."""
    nvec = model_config.get("action_nvec")
    return JointActionCodec(nvec, model_config.get("action_constraint")) if nvec and len(nvec) > 1 else None


class ChecksGraph:
    """For an RLlib Algorithm: ``graph_check_interval`` in its module's model_config (the module docstring says
    what it reports). PPO checks the episodes of its last train batches, FastDQN the latest that went into its
    replay. RLlib hands an algorithm no hook with its sampled episodes, so the one call they pass through on this
    trial's algorithm (PPO's ``learner_group.update(episodes=...)``, FastDQN's ``add_episodes``) is wrapped."""

    def setup(self, config):
        super().setup(config)
        model_config = dict(self.config.model_config or {})
        self._check_every = int(model_config.get("graph_check_interval") or 0)
        if not self._check_every:
            return
        self._check_settings = GraphCheckSettings.read(model_config.get("graph_check"))
        self._recent = collections.deque()
        replay = getattr(self, "local_replay_buffer", None)
        source = replay if hasattr(replay, "add_episodes") else self.learner_group
        method = "add_episodes" if source is replay else "update"
        original = getattr(source, method)

        def keeping(*args, **kwargs):  # PPO's learner update / FastDQN's replay: the episodes pass through here
            episodes = kwargs.get("episodes", args[0] if args else None)
            if episodes:
                self._keep(episodes)
            return original(*args, **kwargs)

        setattr(source, method, keeping)

    def _keep(self, episodes) -> None:
        self._recent.append(list(episodes))
        n, kept = self._check_settings.transitions, 0
        for i in range(len(self._recent) - 1, -1, -1):  # drop what the latest n transitions no longer need
            kept += sum(len(e) for e in self._recent[i])
            if kept >= n:
                for _ in range(i):
                    self._recent.popleft()
                break

    def step(self):
        result = super().step()
        if self._check_every and self._recent and (self.iteration + 1) % self._check_every == 0:  # the one ending
            model_config = self.config.model_config
            graph = FactoredGraph.from_dict(model_config["graph"])
            graph = graph.dense() if model_config.get("dense") else graph
            data = transitions_of_episodes([e for chunk in self._recent for e in chunk], codec_of(model_config))
            data = data.latest(self._check_settings.transitions)
            result.update(check_metrics(graph, data, groups_of(self.config.env, dict(self.config.env_config or {})),
                                        self._check_settings, int(self.config.seed or 0)))
        return result
