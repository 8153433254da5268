"""The model_config keys of the factored models, read and checked once for both API stacks.

New stack: ``RLModuleSpec(module_class=FactoredPPOModule, model_config={...})``; old stack:
``model={"custom_model": "factored_ppo", "custom_model_config": {...}}``. The keys:

``graph``           the policy graph: a FactoredGraph dict, or a graph kind of the env (default ``"policy"``)
``value_graph``     the factored critic's graph: a dict or a kind (default ``"value"``)
``env``, ``env_config``
                    the env whose graphs the kinds name (its RLlib / gymnasium id and config)
``dense``           true: every output sees every input - the ordinary-NN baseline (default false)
``mode``            FactoredMLP mode: ``masked`` (the paper's), ``independent``, ``shared``
``fcnet_hiddens``, ``fcnet_activation``
                    as in RLlib's DefaultModelConfig (defaults [256, 256], tanh)
``critic``          PPO: ``ordinary`` (an MLP on the whole observation), ``factored`` (a sum of per-reward-
                    component values over ``value_graph``) or ``none`` (no critic: set ``use_critic=False``)
``critic_hiddens``  the critic's hidden sizes (default ``fcnet_hiddens``)
``action_nvec``     DQN: the sizes of the joint action's components (default: read from ``env``)

Keys RLlib adds by itself (PPO's ``vf_share_layers``; DQN's ``double_q``, ``dueling``, ...) pass through.
Anything else is an error that names the key.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

import gymnasium as gym
import numpy as np

from rllib_factored.graph import FactoredGraph
from rllib_factored.nn import ACTIVATIONS, MODES

CRITICS = ("ordinary", "factored", "none")
#: What RLlib's algorithms put into model_config on their own (``_model_config_auto_includes``), and the old
#: stack's ModelV2 defaults: read by RLlib, not by us.
RLLIB_KEYS = frozenset({"vf_share_layers", "double_q", "dueling", "epsilon", "num_atoms", "std_init", "v_max",
                        "v_min", "twin_q", "max_seq_len", "_disable_preprocessor_api", "_disable_action_flattening"})


@dataclass(frozen=True)
class FactoredModelConfig:
    graph: Any = "policy"
    value_graph: Any = "value"
    env: str | None = None
    env_config: dict = field(default_factory=dict)
    dense: bool = False
    mode: str = "masked"
    fcnet_hiddens: tuple[int, ...] = (256, 256)
    fcnet_activation: str = "tanh"
    critic: str = "ordinary"
    critic_hiddens: tuple[int, ...] | None = None
    action_nvec: tuple[int, ...] | None = None

    @classmethod
    def from_model_config(cls, model_config: Mapping | None, ignore: frozenset = frozenset()) -> "FactoredModelConfig":
        """Reads our keys from a model_config; ``ignore`` lists further keys the caller's stack owns."""
        model_config = dict(model_config or {})
        ours = set(cls.__dataclass_fields__)
        unknown = sorted(k for k in model_config if k not in ours and k not in RLLIB_KEYS and k not in ignore)
        if unknown:
            raise ValueError(f"Unknown factored model_config key(s) {unknown}; the keys are {sorted(ours)}")
        values = {k: v for k, v in model_config.items() if k in ours}
        for key in ("fcnet_hiddens", "critic_hiddens", "action_nvec"):
            if values.get(key) is not None:
                values[key] = tuple(values[key])
        config = cls(**values)
        config.check()
        return config

    def check(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"model_config 'mode' must be one of {list(MODES)}, got {self.mode!r}")
        if self.critic not in CRITICS:
            raise ValueError(f"model_config 'critic' must be one of {list(CRITICS)}, got {self.critic!r}")
        if self.fcnet_activation not in ACTIVATIONS:
            raise ValueError(f"model_config 'fcnet_activation' must be one of {sorted(ACTIVATIONS)}, "
                             f"got {self.fcnet_activation!r}")
        if not isinstance(self.dense, bool):
            raise ValueError(f"model_config 'dense' must be true or false, got {self.dense!r}")
        for key in ("fcnet_hiddens", "critic_hiddens", "action_nvec"):
            sizes = getattr(self, key)
            if sizes is not None and not all(isinstance(h, int) and h > 0 for h in sizes):
                raise ValueError(f"model_config {key!r} must be a list of positive ints, got {list(sizes)}")
        if not isinstance(self.env_config, Mapping):
            raise ValueError(f"model_config 'env_config' must be a dict, got {self.env_config!r}")

    # ------------------------------------------------------------------ graphs
    def policy_graph(self) -> FactoredGraph:
        graph = self._resolve("graph", self.graph)
        return graph.dense() if self.dense else graph

    def critic_graph(self) -> FactoredGraph:
        graph = self._resolve("value_graph", self.value_graph)
        return graph.dense() if self.dense else graph

    def component_sizes(self, n_joint: int) -> tuple[int, ...]:
        """The sizes n_k of the joint action's components, checked against the joint ``Discrete(n_joint)``."""
        if self.action_nvec is not None:
            nvec = self.action_nvec
        elif self.env is not None:
            nvec = _with_env(self.env, self.env_config, _action_components)
        else:
            raise ValueError("model_config 'action_nvec' is needed (or an 'env' to read it from): the sizes of "
                             "the components of the joint Discrete action")
        if int(np.prod(nvec)) != n_joint:
            raise ValueError(f"model_config 'action_nvec' {list(nvec)} has {int(np.prod(nvec))} joint actions, "
                             f"but the action space is Discrete({n_joint})")
        return tuple(int(n) for n in nvec)

    def _resolve(self, key: str, value) -> FactoredGraph:
        if isinstance(value, (Mapping, FactoredGraph)):
            return FactoredGraph.from_dict(value)
        if not isinstance(value, str):
            raise ValueError(f"model_config {key!r} must be a factored graph dict or a graph kind, got {value!r}")
        if self.env is None:
            raise ValueError(f"model_config {key!r} names the graph kind {value!r}, but no 'env' says whose: "
                             f"add model_config 'env' (and 'env_config'), or give {key!r} as a graph dict")
        return env_graph(self.env, self.env_config, value)


def env_graph(env_id: str, env_config: Mapping | None, kind: str) -> FactoredGraph:
    """The ``kind`` graph of the env RLlib would build for ``env_id`` (its registered creator, else gymnasium)."""

    def graph(env):
        source = env if hasattr(env, "factored_graph") else env.unwrapped
        if not hasattr(source, "factored_graph"):
            raise ValueError(f"model_config 'env' {env_id!r} has no factored graphs (no factored_graph method); "
                             f"give the graph as a dict instead")
        return source.factored_graph(kind)

    return _with_env(env_id, env_config, graph)


def _action_components(env) -> tuple[int, ...]:
    if hasattr(env, "nvec"):  # JointDiscreteAction
        return tuple(env.nvec)
    space = env.unwrapped.action_space
    if isinstance(space, gym.spaces.MultiDiscrete):
        return tuple(int(n) for n in space.nvec)
    if isinstance(space, gym.spaces.Discrete):
        return (int(space.n),)
    raise ValueError(f"The env's action space {space} has no discrete components")


def _with_env(env_id: str, env_config: Mapping | None, read):
    """Makes the env as RLlib would (this library's creator, a registered one, else gymnasium), reads it, closes it."""
    from ray.tune.registry import ENV_CREATOR, _global_registry

    from rllib_factored.envs import ENV_SPECS, make_env

    try:
        if env_id in ENV_SPECS:
            env = make_env(env_id, env_config)
        elif _global_registry.contains(ENV_CREATOR, env_id):
            env = _global_registry.get(ENV_CREATOR, env_id)(dict(env_config or {}))
        else:
            env = gym.make(env_id, **dict(env_config or {}))
    except gym.error.Error as e:
        raise ValueError(f"model_config 'env' {env_id!r} could not be made: {e}") from None
    try:
        return read(env)
    finally:
        env.close()
