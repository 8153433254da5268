"""The model_config of the factored models, as the model reads and checks it (in the env runner or learner).

A module's ``model_config`` carries its graphs as :meth:`FactoredGraph.to_dict` dicts, so a module is
self-contained: it builds, and restores from a checkpoint, where no env is registered. Graph *kinds*
(``"policy"``, ``"value"``: what an env's ``factored_graph(kind)`` returns) and graph files are resolved on the
driver, by :func:`rllib_factored.run.wiring.with_factored_model` (from Python, and for every trial of ``rllib
train``).

The keys (see :class:`FactoredModelConfig`; ``docs/reference.md`` lists them): ``graph``, ``value_graph``,
``dense``, ``mode``, ``fcnet_hiddens``, ``fcnet_activation``, ``critic``, ``critic_hiddens``, ``action_nvec``,
``action_constraint``, ``discover``, ``graph_check_interval``, ``graph_check``.
Keys RLlib adds by itself (PPO's ``vf_share_layers``; DQN's ``double_q``, ``dueling``, ...) pass through;
anything else is an error that names the key.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

from rllib_factored.core import schema, upstream
from rllib_factored.envs.joint_action import ActionConstraint, JointActionCodec
from rllib_factored.graphs.graph import FactoredGraph
from rllib_factored.graphs.graph_source import as_graph
from rllib_factored.models.nn import ACTIVATIONS, DEFAULT_MODE, MODES

CRITICS = ("ordinary", "factored", "none")
#: The graph kind each graph key of model_config needs.
KIND_OF_KEY = {"graph": "policy", "value_graph": "value"}
#: The keys only PPO's module reads, and the one only DQN's does.
PPO_KEYS, DQN_KEYS = ("critic", "value_graph", "critic_hiddens"), ("action_nvec", "action_constraint", "exploration")
#: How a DQN over a MultiDiscrete action explores: each component on its own, at the rate that keeps the whole
#: action greedy as often as joint epsilon-greedy does; or the whole action at once, a uniformly random joint
#: action with the joint epsilon (what RLlib's epsilon-greedy does on the joint Discrete action).
EXPLORATIONS = ("per_component", "joint")


def _constraint(name: str, value) -> ActionConstraint | None:
    try:
        return ActionConstraint.of(value)
    except (ValueError, TypeError) as e:
        raise ValueError(f"model_config {name!r}: {e}") from None


def _graph(name: str, value) -> FactoredGraph:
    return as_graph(value, name)


def discovery_steps(name: str, value) -> int:
    value = schema.positive_int(name, value)
    if value < 50:
        raise ValueError(f"{name} must be at least 50 (discovery holds out a fifth to score on), got {value}")
    return value


def error_rate(name: str, value) -> float:
    value = schema.positive_number(name, value)
    if not value < 1:
        raise ValueError(f"{name} is an error rate, between 0 and 1 (exclusive), got {value!r}")
    return value


@dataclass(frozen=True)
class DiscoverSettings:
    """model_config ``discover``: how a ``graph: discover`` trial finds its graph
    (:mod:`rllib_factored.discovery.discover_in_run`)."""

    steps: int = schema.key(5000, discovery_steps, "random-policy transitions collected before training (they count "
                            "in the trial's env steps; how many a graph needs: benchmarks/RESULTS.md, \"Graphs "
                            "from data\")")
    alpha: float = schema.key(0.01, error_rate, "the family-wise error rate of the edge tests")
    fit_steps: int = schema.key(3000, schema.positive_int, "the most gradient steps of the discovery's fit")
    policy: str = schema.key("random", schema.one_of("random"), "the policy that collects them")

    @classmethod
    def read(cls, value) -> "DiscoverSettings":
        return schema.read(cls, value, "model_config 'discover'")


@dataclass(frozen=True)
class GraphCheckSettings:
    """``graph_check``: what a ``graph_check_interval`` check fits (:mod:`rllib_factored.discovery.graph_check_in_run`)."""

    transitions: int = schema.key(5000, discovery_steps, "the latest this many transitions the trial has")
    alpha: float = schema.key(0.01, error_rate, "the family-wise error rate of the edge tests")
    fit_steps: int = schema.key(3000, schema.positive_int, "the most gradient steps of the check's fit")

    @classmethod
    def read(cls, value) -> "GraphCheckSettings":
        return schema.read(cls, value, "'graph_check'")


def _discover(name: str, value) -> DiscoverSettings:
    return value if isinstance(value, DiscoverSettings) else DiscoverSettings.read(schema.mapping(name, value))


def _graph_check(name: str, value) -> GraphCheckSettings:
    return value if isinstance(value, GraphCheckSettings) else GraphCheckSettings.read(schema.mapping(name, value))


@dataclass(frozen=True)
class NetworkKeys:
    """The keys of the Factored NN and of how its graph gets in, shared by a module's model_config
    (:class:`FactoredModelConfig`) and FactoredMCTS's config (:class:`rllib_factored.algorithms.factored_mcts.MCTSConfig`)."""

    dense: bool = schema.key(False, schema.boolean, "every output sees every input: the ordinary-NN baseline, "
                             "the same class (a DQN Q over a MultiDiscrete action: action branching, a Q head "
                             "per component over the whole state; FactoredMCTS: the transition graph made dense)")
    mode: str = schema.key(DEFAULT_MODE, schema.one_of(*MODES), "`masked` (the paper's), `independent`, `shared` "
                           "(the graph's declared sharing classes)")
    fcnet_hiddens: tuple[int, ...] = schema.key((256, 256), schema.sizes, "hidden sizes, as in RLlib's "
                                                "DefaultModelConfig")
    discover: DiscoverSettings | None = schema.key(None, _discover, "with `graph: discover`: `{steps: 5000, alpha: "
                                                   "0.01, fit_steps: 3000, policy: random}`, how the trial finds its "
                                                   "graph before it trains (FactoredMCTS: its random warmup lasts "
                                                   "`steps` where longer than `warmup_steps`)")
    graph_check_interval: int = schema.key(0, schema.non_negative_int, "every this many iterations the trial checks "
                                           "its graph against its recent transitions and reports `graph/missing_edges` "
                                           "(0: never)")
    graph_check: GraphCheckSettings | None = schema.key(None, _graph_check, "with `graph_check_interval`: "
                                                        "`{transitions: 5000, alpha: 0.01, fit_steps: 3000}`, what a "
                                                        "check fits")


@dataclass(frozen=True)
class FactoredModelConfig(NetworkKeys):
    graph: Any = schema.key(None, _graph, "the policy graph (PPO) or the Q-function's graph over action "
                            "components (DQN), as a `FactoredGraph` dict; `with_factored_model` and `rllib train` "
                            "accept a graph kind of the env (`\"policy\"`) or a graph file (`graph.yaml`: its "
                            "policy graph) and resolve it on the driver; `discover`: the trial finds it from its "
                            "own first transitions (`discover` key)")
    value_graph: Any = schema.key(None, _graph, "PPO's factored critic: observation -> one value per reward "
                                  "component (a graph dict; kind `\"value\"` by default where the critic is "
                                  "factored)")
    fcnet_activation: str = schema.key("tanh", schema.one_of(*ACTIVATIONS), "activation, as in RLlib's "
                                       "DefaultModelConfig")
    critic: str = schema.key("ordinary", schema.one_of(*CRITICS), "PPO: `ordinary` (an MLP on the whole "
                             "observation), `factored` (a sum of per-reward-component values over `value_graph`), "
                             "`none` (no critic; PPO's `use_critic` is set to false to match)")
    critic_hiddens: tuple[int, ...] | None = schema.key(None, schema.sizes, "the critic's hidden sizes "
                                                        "(default `fcnet_hiddens`)")
    action_nvec: tuple[int, ...] | None = schema.key(None, schema.sizes, "DQN over a joint `Discrete` action: "
                                                     "the sizes of its components (resolved from the env)")
    action_constraint: ActionConstraint | None = schema.key(None, _constraint, "DQN: at most `max_nondefault` "
                                                            "components off their `default` values (RDDL's "
                                                            "max-nondef-actions; resolved from the env's "
                                                            "`action_constraint`)")
    exploration: str = schema.key("per_component", schema.one_of(*EXPLORATIONS), "DQN over a MultiDiscrete action: "
                                  "`per_component` (each component epsilon-greedy, at the rate that keeps the whole "
                                  "action greedy as often as joint epsilon-greedy) or `joint` (with the joint "
                                  "epsilon, a uniformly random joint action)")
    policy: str | None = schema.key(None, schema.text, "the policy this module acts for, in a multi-agent config "
                                    "(`with_factored_model` sets it from `graph={policy: graph}`): its errors name it")

    @classmethod
    def from_model_config(cls, model_config: Mapping | None, algorithm: str = "") -> "FactoredModelConfig":
        """Reads our keys from a module's model_config; ``algorithm`` (``PPO``/``DQN``) refuses the other's keys."""
        model_config = dict(model_config or {})
        foreign = {"PPO": DQN_KEYS, "DQN": PPO_KEYS}.get(algorithm, ())
        wrong = sorted(k for k in model_config if k in foreign)
        if wrong:
            raise ValueError(f"model_config key(s) {wrong} are not for {algorithm}'s factored module")
        config = schema.read(cls, model_config, "model_config", extra=upstream.rllib_model_config_keys())
        if config.graph is None:
            raise ValueError("model_config 'graph' is missing: build model_config with "
                             "rllib_factored.with_factored_model(config, ...), or give the graph's to_dict()")
        return config

    def policy_graph(self) -> FactoredGraph:
        return self.graph.dense() if self.dense else self.graph

    def critic_graph(self) -> FactoredGraph:
        if self.value_graph is None:
            raise ValueError("model_config 'critic: factored' needs 'value_graph' (the env's 'value' kind, which "
                             "with_factored_model and rllib train resolve)")
        return self.value_graph.dense() if self.dense else self.value_graph

    def component_sizes(self, n_joint: int) -> tuple[int, ...]:
        """The sizes n_k of the joint action's components, checked against the joint ``Discrete(n_joint)`` (the
        valid joint actions only, under an ``action_constraint``)."""
        nvec = self.action_nvec if self.action_nvec is not None else (n_joint,)
        size = JointActionCodec(nvec, self.action_constraint).size
        if size != n_joint:
            raise ValueError(f"model_config 'action_nvec' {list(nvec)} has {size} joint actions, but the action "
                             f"space is Discrete({n_joint})")
        return tuple(nvec)
