"""The model_config of the factored models: graphs resolved once on the driver, read and checked in the model.

A module's ``model_config`` carries its graphs as :meth:`FactoredGraph.to_dict` dicts, so a module is
self-contained: it builds, and restores from a checkpoint, where no env is registered. Graph *kinds*
(``"policy"``, ``"value"``: what an env's ``factored_graph(kind)`` returns) are resolved on the driver:

- from Python, :func:`with_factored_model` gives an algorithm config whose env is already set its RLModuleSpec
  (new stack) or ModelCatalog model dict (old stack), graphs resolved; the env is named once;
- ``rllib train`` does the same for every trial (a grid over env sizes changes the graph).

The keys (see :class:`FactoredModelConfig`; ``docs/reference.md`` lists them): ``graph``, ``value_graph``,
``dense``, ``mode``, ``fcnet_hiddens``, ``fcnet_activation``, ``critic``, ``critic_hiddens``, ``action_nvec``.
Keys RLlib adds by itself (PPO's ``vf_share_layers``; DQN's ``double_q``, ``dueling``, ...) pass through;
anything else is an error that names the key.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import gymnasium as gym

from rllib_factored import schema, upstream
from rllib_factored.graph import FactoredGraph, graph_of_kind, is_graph_file
from rllib_factored.nn import ACTIVATIONS, MODES

CRITICS = ("ordinary", "factored", "none")
#: The keys only PPO's module reads, and the one only DQN's does.
PPO_KEYS, DQN_KEYS = ("critic", "value_graph", "critic_hiddens"), ("action_nvec",)


def _graph(name: str, value):
    if is_graph_file(value):
        raise ValueError(f"{name} is the graph file {value!r}: a module takes the graph itself, as a dict. "
                         f"rllib train and with_factored_model read graph files (FactoredGraph.load reads one)")
    if isinstance(value, str):
        raise ValueError(f"{name} is the graph kind {value!r}: a module takes the graph itself, as a dict. Build "
                         f"model_config with rllib_factored.with_factored_model(config, ...), which resolves kinds of "
                         f"the config's env, or give the graph's to_dict()")
    if not isinstance(value, (Mapping, FactoredGraph)):
        raise ValueError(f"{name} must be a factored graph dict, got {value!r}")
    try:
        return FactoredGraph.from_dict(value)
    except ValueError as e:
        raise ValueError(f"{name}: {e}") from None


@dataclass(frozen=True)
class FactoredModelConfig:
    graph: Any = schema.key(None, _graph, "the policy graph (PPO) or the Q-function's graph over action "
                            "components (DQN), as a `FactoredGraph` dict; `with_factored_model` and `rllib train` "
                            "accept a graph kind of the env (`\"policy\"`) or a graph file (`graph.yaml`: its "
                            "policy graph) and resolve it on the driver")
    value_graph: Any = schema.key(None, _graph, "PPO's factored critic: observation -> one value per reward "
                                  "component (a graph dict; kind `\"value\"` by default where the critic is "
                                  "factored)")
    dense: bool = schema.key(False, schema.boolean, "every output sees every input: the ordinary-NN baseline, "
                             "the same module")
    mode: str = schema.key("masked", schema.one_of(*MODES), "`masked` (the paper's), `independent`, `shared` "
                           "(the graph's declared sharing classes)")
    fcnet_hiddens: tuple[int, ...] = schema.key((256, 256), schema.sizes, "hidden sizes, as in RLlib's "
                                                "DefaultModelConfig")
    fcnet_activation: str = schema.key("tanh", schema.one_of(*ACTIVATIONS), "activation, as in RLlib's "
                                       "DefaultModelConfig")
    critic: str = schema.key("ordinary", schema.one_of(*CRITICS), "PPO: `ordinary` (an MLP on the whole "
                             "observation), `factored` (a sum of per-reward-component values over `value_graph`), "
                             "`none` (no critic; PPO's `use_critic` is set to false to match)")
    critic_hiddens: tuple[int, ...] | None = schema.key(None, schema.sizes, "the critic's hidden sizes "
                                                        "(default `fcnet_hiddens`)")
    action_nvec: tuple[int, ...] | None = schema.key(None, schema.sizes, "DQN over a joint `Discrete` action: "
                                                     "the sizes of its components (resolved from the env)")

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
        """The sizes n_k of the joint action's components, checked against the joint ``Discrete(n_joint)``."""
        nvec = self.action_nvec if self.action_nvec is not None else (n_joint,)
        size = 1
        for n in nvec:
            size *= n
        if size != n_joint:
            raise ValueError(f"model_config 'action_nvec' {list(nvec)} has {size} joint actions, but the action "
                             f"space is Discrete({n_joint})")
        return tuple(nvec)


# ------------------------------------------------------------------------------------------- on the driver
def with_factored_model(config, **model_config):
    """Gives ``config`` (an AlgorithmConfig whose ``environment(...)`` is set) the factored model; returns it.

    New stack: :class:`~rllib_factored.rl_modules.FactoredPPOModule` (PPO and other policy-gradient
    algorithms) or :class:`~rllib_factored.rl_modules.FactoredDQNModule` (DQN, FastDQN) as the RLModule, and
    the resolved keys as ``config.rl_module(model_config=...)``, where Tune resolves searches in them. Old
    stack: ``config.training(model={"custom_model": "factored_policy" | "factored_q", "custom_model_config":
    ...})``. ``model_config`` takes the keys of :class:`FactoredModelConfig`, with ``graph`` / ``value_graph``
    as graph kinds of the env or dicts, resolved here; where ``env_config`` holds a Tune search, per trial (by
    Tune, on the driver). ``critic: none`` needs PPO's ``use_critic=False`` and vice versa.
    """
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec

    if config.env is None:
        raise ValueError("with_factored_model needs an algorithm config whose environment(...) is set")
    dqn = is_dqn(config)
    if hasattr(config, "use_critic"):
        critic, _ = critic_setting(model_config.get("critic"), config.use_critic)
        if critic is not None:
            model_config = {**model_config, "critic": critic}
    resolved = resolve_model_config(model_config, config.env, config.env_config, dqn)
    if config.enable_rl_module_and_learner:
        from rllib_factored.rl_modules import FactoredDQNModule, FactoredPPOModule

        if dqn:
            use_factored_dqn_learner(config)
        return config.rl_module(rl_module_spec=RLModuleSpec(module_class=FactoredDQNModule if dqn else FactoredPPOModule),
                                model_config=resolved)
    from rllib_factored.catalog_models import POLICY_MODEL, Q_MODEL

    return config.training(model={"custom_model": Q_MODEL if dqn else POLICY_MODEL, "custom_model_config": resolved})


def use_factored_dqn_learner(config) -> None:
    """Sets a DQN config's learner to :class:`~rllib_factored.learners.FactoredDQNLearner`, which
    FactoredDQNModule needs on a MultiDiscrete action; a learner class of the user's must be one."""
    from ray.rllib.algorithms.dqn.torch.dqn_torch_learner import DQNTorchLearner

    from rllib_factored.learners import FactoredDQNLearner

    current = config.learner_class
    if isinstance(current, type) and issubclass(current, FactoredDQNLearner):
        return
    if current is not DQNTorchLearner:
        raise ValueError(f"learner_class {getattr(current, '__name__', current)!r}: the factored DQN module trains "
                         f"with rllib_factored.learners.FactoredDQNLearner (the summed Q's loss); subclass it")
    config.training(learner_class=FactoredDQNLearner)


def is_dqn(config) -> bool:
    from ray.rllib.algorithms.dqn import DQNConfig

    return isinstance(config, DQNConfig)


def critic_setting(critic, use_critic: bool | None):
    """PPO's ``use_critic`` and model_config's ``critic`` must say the same thing: ``(critic, use_critic)``.

    One given sets the other (``critic: none`` -> ``use_critic: false`` and back); ``use_critic=None`` means
    not given. A contradiction is an error: PPO would otherwise train against a zero baseline, or fit a critic
    it never uses. A Tune search over critics is left to the user.
    """
    if schema.is_search(critic):
        return critic, use_critic
    if critic == "none":
        if use_critic:
            raise ValueError("model_config 'critic: none' but PPO's 'use_critic' is true: PPO would train against a "
                             "zero baseline. Set use_critic: false (config.training(use_critic=False)), or choose "
                             "a critic")
        return critic, False
    if use_critic is False:
        if critic is not None:
            raise ValueError(f"PPO's 'use_critic' is false but model_config 'critic' is {critic!r}: set "
                             f"critic: none, or use_critic: true")
        return "none", False
    return critic, use_critic


def resolve_model_config(model_config: Mapping, env, env_config: Mapping, dqn: bool) -> dict:
    """model_config with graph kinds replaced by the env's graph dicts (and DQN's ``action_nvec`` filled in).

    Where ``env_config`` (or ``graph``) holds a Tune search, the graphs become ``tune.sample_from`` functions
    that Tune resolves per trial on the driver, so each trial's module gets its own env's graphs.
    """
    out = dict(model_config)
    schema.check_keys(FactoredModelConfig, out, "model_config", extra=upstream.rllib_model_config_keys())
    wanted = {"graph": out.get("graph", "policy")}
    critic = out.get("critic")
    if not dqn and (critic == "factored" or schema.is_search(critic) and "factored" in critic["grid_search"]):
        wanted["value_graph"] = out.get("value_graph", "value")
    elif "value_graph" in out:
        wanted["value_graph"] = out["value_graph"]
    if dqn and "action_nvec" not in out:
        wanted["action_nvec"] = None
    if schema.contains_search(env_config):
        from ray import tune

        searched = [key for key, value in wanted.items() if schema.is_search(value)]
        if searched:
            raise ValueError(f"model_config {searched[0]!r} and env_config both hold a Tune search: a graph is "
                             f"resolved per env, so search one of them (one experiment per env size, say)")

        for key, value in wanted.items():
            out[key] = tune.sample_from(_PerTrial(key, value, env))
        return out
    for key, value in wanted.items():
        out[key] = _resolve(key, value, env, env_config)
    return out


class _PerTrial:
    """A graph key of one trial, from that trial's env_config (a picklable ``tune.sample_from`` function)."""

    def __init__(self, key: str, value, env):
        self.key, self.value, self.env = key, value, env

    def __call__(self, config):
        return _resolve(self.key, self.value, self.env, upstream.trial_env_config(config))


#: The graph kind each graph key of model_config needs.
KIND_OF_KEY = {"graph": "policy", "value_graph": "value"}


def _resolve(key: str, value, env, env_config):
    if key == "action_nvec":
        return list(with_env(env, env_config, _action_components)) if value is None else value
    if schema.is_search(value):
        return {"grid_search": [_resolve(key, option, env, env_config) for option in value["grid_search"]]}
    if is_graph_file(value):
        return graph_file(value, KIND_OF_KEY[key], env, env_config, f"model_config {key!r}").to_dict()
    if isinstance(value, str):
        return env_graph(env, env_config, value).to_dict()
    return value.to_dict() if isinstance(value, FactoredGraph) else value


def graph_file(path: str, kind: str, env, env_config, where: str) -> FactoredGraph:
    """The ``kind`` graph a graph file gives (:func:`~rllib_factored.graph.graph_of_kind`), checked against the
    sizes of the env's own graph of that kind where it has one; a mistake is a ValueError naming the file."""
    where = f"{where}: graph file {path!r}"
    try:
        graph = graph_of_kind(FactoredGraph.load(path), kind, where)
    except ValueError as e:
        raise ValueError(f"{where}: {e}" if where not in str(e) and path not in str(e) else str(e)) from None
    try:
        own = env_graph(env, env_config, kind)
    except ValueError:  # an env with no graphs of its own: the module's build checks the sizes
        return graph
    try:
        name = env if isinstance(env, str) else _name(env)
        return graph.check_sizes(own.n_inputs, own.n_outputs, f"in {name}'s own {kind} graph (its env config's)")
    except ValueError as e:
        raise ValueError(f"{where}: {e}") from None


def env_graph(env, env_config: Mapping | None, kind: str) -> FactoredGraph:
    """The ``kind`` graph of the env RLlib would build for ``env`` (an id, registered or gymnasium's, or a class)."""

    def graph(made):
        source = made if hasattr(made, "factored_graph") else made.unwrapped
        if not hasattr(source, "factored_graph"):
            raise ValueError(f"env {_name(env)} has no factored graphs (no factored_graph method): give "
                             f"model_config 'graph' as a graph dict instead")
        return source.factored_graph(kind)

    return with_env(env, env_config, graph)


def _action_components(env) -> tuple[int, ...]:
    if hasattr(env, "nvec"):  # JointDiscreteAction
        return tuple(env.nvec)
    space = env.action_space
    if isinstance(space, gym.spaces.MultiDiscrete):
        return tuple(int(n) for n in space.nvec)
    if isinstance(space, gym.spaces.Discrete):
        return (int(space.n),)
    raise ValueError(f"The env's action space {space} has no discrete components")


def make_env_as_rllib(env, env_config: Mapping | None):
    """The env RLlib would make for ``env`` (an id, registered or gymnasium's, or a class); a named error if not."""
    from rllib_factored.envs import ENV_SPECS, env_error, make_env

    config = dict(env_config or {})
    try:
        if isinstance(env, type):
            return env(config)
        if env in ENV_SPECS:
            return make_env(env, config)
        if upstream.registered_env_creator(env) is not None:
            return upstream.registered_env_creator(env)(config)
        return gym.make(env, **config)
    except (gym.error.Error, TypeError) as e:
        raise env_error(env if isinstance(env, str) else _name(env), config, e) from None


def with_env(env, env_config: Mapping | None, read):
    """Makes the env as RLlib would, reads it, closes it."""
    made = make_env_as_rllib(env, env_config)
    try:
        return read(made)
    finally:
        made.close()


def _name(env) -> str:
    return env.__name__ if isinstance(env, type) else repr(env)


