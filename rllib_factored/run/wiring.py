"""The driver's side of the factored models: an algorithm config wired to its factored model, graphs resolved.

:func:`with_factored_model` is the one path from a config to a factored model, for Python users and for every
experiment ``rllib train`` runs: it picks the model by the config's class (:func:`registry.factored_model`),
resolves graph kinds and graph files against the config's env (:mod:`rllib_factored.graphs.graph_source`), per
trial where the env config is searched, and sets the RLModuleSpec (new stack) or the ModelCatalog model (old
stack). :func:`check_model_builds` builds a trial's model for its env's spaces before Ray starts, as the
learner will (:mod:`rllib_factored.models.build_check`).
"""

from __future__ import annotations

import warnings
from typing import Mapping

from ray import tune
from ray.rllib.core.rl_module.rl_module import RLModuleSpec

from rllib_factored.core import registry, schema, upstream
from rllib_factored.discovery.discover_in_run import placeholder, wanted_keys
from rllib_factored.envs.access import action_components, action_constraint, env_graph, env_label, with_env
from rllib_factored.graphs.graph import FactoredGraph
from rllib_factored.graphs.graph_source import DISCOVER, is_discover, is_graph_file, resolve_graph
from rllib_factored.models.build_check import check_builds
from rllib_factored.models.model_config import KIND_OF_KEY, FactoredModelConfig


def with_factored_model(config, **model_config):
    """Gives ``config`` (an AlgorithmConfig whose ``environment(...)`` is set) the factored model; returns it.

    New stack: :class:`~rllib_factored.algorithms.rl_modules.FactoredPPOModule` (PPO and other policy-gradient
    algorithms) or :class:`~rllib_factored.algorithms.rl_modules.FactoredDQNModule` (DQN, FastDQN) as the RLModule, and
    the resolved keys as ``config.rl_module(model_config=...)``, where Tune resolves searches in them. Old
    stack: ``config.training(model={"custom_model": "factored_policy" | "factored_q", "custom_model_config":
    ...})``. ``model_config`` takes the keys of :class:`FactoredModelConfig`, with ``graph`` / ``value_graph``
    as graph kinds of the env, graph files or dicts, resolved here; where ``env_config`` holds a Tune search,
    per trial (by Tune, on the driver). On a multi-agent config they may map each policy to its own graph (a
    MultiRLModuleSpec, a module per policy). ``critic: none`` needs PPO's ``use_critic=False`` and vice versa.
    """
    if config.env is None:
        raise ValueError("with_factored_model needs an algorithm config whose environment(...) is set")
    model = registry.factored_model(config)
    if hasattr(config, "use_critic"):
        critic, _ = critic_setting(model_config.get("critic"), config.use_critic)
        if critic is not None:
            model_config = {**model_config, "critic": critic}
    per_policy = per_policy_graphs(config, model_config)
    if per_policy is not None:
        return _with_module_per_policy(config, model, model_config, per_policy)
    graph = model_config.get("graph")
    if config.is_multi_agent and (graph is None or isinstance(graph, str) and not is_graph_file(graph)):
        raise ValueError(f"with_factored_model: the config is multi-agent (policies {sorted(config.policies)}), and a "
                         f"multi-agent env's graph kinds are not resolved: give graph={{policy: graph}}, a graph "
                         f"(a dict, a FactoredGraph or a graph file) per policy")
    resolved = resolve_model_config(model_config, config.env, config.env_config, model is registry.Q)
    if model is registry.Q:
        _set_factored_q_settings(config)
    if not config.enable_rl_module_and_learner:
        return config.training(model={"custom_model": model.catalog_name, "custom_model_config": resolved})
    if model.learner is not None:
        use_learner(config, registry.load(model.learner))
    return config.rl_module(rl_module_spec=RLModuleSpec(module_class=registry.load(model.module)),
                            model_config=resolved)


def factored_q_settings(config) -> dict:
    """What RLlib's DQN must be told for a factored Q, a sum over action components: no dueling head and, on the old
    stack, no layers of its own on top of the model."""
    return {"dueling": False, **({} if config.enable_rl_module_and_learner else {"hiddens": []})}


def _set_factored_q_settings(config) -> None:
    """Sets :func:`factored_q_settings`, silently over RLlib's defaults, with a warning over a value the user
    gave."""
    default = type(config)()
    for key, value in factored_q_settings(config).items():
        current = getattr(config, key)
        if current != value:
            if current != getattr(default, key):
                warnings.warn(f"with_factored_model: {key}={current!r} replaced by {value!r}, which the factored Q "
                              f"(a sum over action components) needs", stacklevel=3)
            config.training(**{key: value})


def per_policy_graphs(config, model_config: Mapping) -> dict | None:
    """``{policy: {graph key: value}}`` where ``graph`` (or ``value_graph``) maps a multi-agent config's policies to
    their own graphs; None where one graph serves every policy."""
    keyed = {key: value for key in ("graph", "value_graph")
             if isinstance(value := model_config.get(key), Mapping) and "parents" not in value
             and "grid_search" not in value}
    if not keyed:
        return None
    policies = set(config.policies or ()) if config.is_multi_agent else set()
    for key, value in keyed.items():
        if set(value) != policies:
            raise ValueError(f"model_config {key!r} maps {sorted(map(str, value))} to graphs, and the config's "
                             f"policies are {sorted(policies) or 'none (not multi-agent: config.multi_agent(...))'}"
                             f": give one graph per policy")
    return {policy: {key: value[policy] for key, value in keyed.items()} for policy in sorted(policies)}


def _with_module_per_policy(config, model, model_config: Mapping, graphs: dict):
    """A multi-agent config with each policy's own factored module: RLlib's MultiRLModuleSpec, a spec per policy
    with that policy's graphs (dicts or files: a multi-agent env's kinds are not resolved)."""
    from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec

    if not config.enable_rl_module_and_learner:
        raise ValueError("a graph per policy is for the new API stack (a MultiRLModuleSpec); on the old stack give "
                         "each policy's model in config.multi_agent(policies=...)")
    if model is registry.Q:
        raise ValueError("a graph per policy is for PPO-like algorithms here: a multi-agent DQN's action components "
                         "are not resolved per policy yet")
    schema.check_keys(FactoredModelConfig, model_config, "model_config", extra=upstream.rllib_model_config_keys())
    specs = {}
    for policy, own in graphs.items():
        resolved = dict(model_config)
        for key, value in own.items():
            where = f"model_config {key!r} of policy {policy!r}"
            if isinstance(value, str) and not is_graph_file(value):
                raise ValueError(f"{where} is the graph kind {value!r}: a multi-agent env's kinds are not resolved, "
                                 f"give the policy's graph (a dict, a FactoredGraph or a graph file)")
            resolved[key] = resolve_graph(value, KIND_OF_KEY[key], where).to_dict()
        resolved["policy"] = str(policy)
        specs[policy] = RLModuleSpec(module_class=registry.load(model.module), model_config=resolved)
    if model.learner is not None:
        use_learner(config, registry.load(model.learner))
    return config.rl_module(rl_module_spec=MultiRLModuleSpec(rl_module_specs=specs))


def use_learner(config, learner) -> None:
    """Sets the config's learner to ``learner`` (FactoredDQNModule's on a MultiDiscrete action trains with
    :class:`~rllib_factored.algorithms.learners.FactoredDQNLearner`); a learner class of the user's must subclass it."""
    current = config.learner_class
    if isinstance(current, type) and issubclass(current, learner):
        return
    if current is not config.get_default_learner_class():
        kind = registry.factored_model(config).kind
        raise ValueError(f"learner_class {getattr(current, '__name__', current)!r}: the factored {kind} module "
                         f"trains with {learner.__module__}.{learner.__name__}; subclass it")
    config.training(learner_class=learner)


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
    """model_config with graph kinds and files replaced by the env's graph dicts (and DQN's ``action_nvec``).

    Where ``env_config`` (or ``graph``) holds a Tune search, the graphs become ``tune.sample_from`` functions
    that Tune resolves per trial on the driver, so each trial's module gets its own env's graphs.
    """
    out = dict(model_config)
    schema.check_keys(FactoredModelConfig, out, "model_config", extra=upstream.rllib_model_config_keys())
    wanted = {"graph": out.get("graph", "policy")}
    critic = out.get("critic")
    if not dqn and (critic == "factored" or schema.is_search(critic) and "factored" in critic["grid_search"]):
        wanted["value_graph"] = out.get("value_graph", DISCOVER if is_discover(wanted["graph"]) else "value")
    elif "value_graph" in out:
        wanted["value_graph"] = out["value_graph"]
    if dqn:
        wanted.update({key: None for key in ("action_nvec", "action_constraint") if key not in out})
    if schema.contains_search(env_config):
        searched = [key for key, value in wanted.items() if schema.is_search(value)]
        if searched:
            raise ValueError(f"model_config {searched[0]!r} and env_config both hold a Tune search: a graph is "
                             f"resolved per env, so search one of them (one experiment per env size, say)")
        for key, value in wanted.items():
            out[key] = tune.sample_from(_PerTrial(key, value, env, dqn))
        return out
    if not dqn:
        refuse_constrained_policy(env, env_config)
    for key, value in wanted.items():
        out[key] = _resolve(key, value, env, env_config)
    return out


def refuse_constrained_policy(env, env_config) -> None:
    """A factored policy samples every component freely; under an action constraint the env would repair its
    actions, and PPO would train on actions it did not execute (its log-probabilities are of the sampled one)."""
    constraint = with_env(env, env_config, action_constraint)
    if constraint is not None:
        raise ValueError(f"env {env_label(env)} allows at most {constraint['max_nondefault']} action components "
                         f"off their defaults a step (RDDL max-nondef-actions), and a policy-gradient module samples "
                         f"every component: use (Fast)DQN, whose greedy and exploration keep to the limit, or an "
                         f"instance without the limit")


class _PerTrial:
    """A graph key of one trial, from that trial's env_config (a picklable ``tune.sample_from`` function)."""

    def __init__(self, key: str, value, env, dqn: bool = True):
        self.key, self.value, self.env, self.dqn = key, value, env, dqn

    def __call__(self, config):
        env_config = upstream.trial_env_config(config)
        if self.key == "graph" and not self.dqn:
            refuse_constrained_policy(self.env, env_config)
        return _resolve(self.key, self.value, self.env, env_config)


def _resolve(key: str, value, env, env_config):
    if key == "action_nvec":
        return list(with_env(env, env_config, action_components)) if value is None else value
    if key == "action_constraint":
        return with_env(env, env_config, action_constraint) if value is None else value
    if schema.is_search(value):
        return {"grid_search": [_resolve(key, option, env, env_config) for option in value["grid_search"]]}
    if is_discover(value):  # the trial finds it (rllib_factored.discovery.discover_in_run)
        return value
    if isinstance(value, (str, FactoredGraph)):
        return resolved_graph(value, KIND_OF_KEY[key], env, env_config, f"model_config {key!r}").to_dict()
    return value  # a graph dict: the module checks it where it builds


def resolved_graph(value, kind: str, env, env_config, where: str) -> FactoredGraph:
    """:func:`~rllib_factored.graphs.graph_source.resolve_graph` with the env's own graphs to resolve kinds and check
    files against."""
    return resolve_graph(value, kind, where, lambda wanted: env_graph(env, env_config, wanted),
                         env if isinstance(env, str) else getattr(env, "__name__", repr(env)))


def check_model_builds(config, obs_space, action_space) -> None:
    """Builds a trial's model for its env's spaces before Ray starts, as the learner will
    (:func:`~rllib_factored.models.build_check.check_builds`); a model whose graph a trial discovers is built at
    the most its discovery can find."""
    if config.enable_rl_module_and_learner:
        spec = config.rl_module_spec
        if spec is not None and registry.is_factored_module(spec.module_class) and wanted_keys(config.model_config):
            config = config.copy(copy_frozen=False).rl_module(
                model_config=placeholder(config.model_config, config.env, config.env_config))
    elif registry.model_named(config.model.get("custom_model")) is not None and \
            wanted_keys(config.model.get("custom_model_config") or {}):
        raise ValueError("model_config graph 'discover' is for the new API stack (RLModules: PPO, DQN, FastDQN); "
                         "on the old stack, run rllib graph discover --out graph.yaml and give graph: graph.yaml")
    check_builds(config, obs_space, action_space)
