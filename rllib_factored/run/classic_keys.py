"""RLlib's classic config keys, translated to RLlib 2.60's: the appendix's tables use the old names.

Config keys of RLlib's older releases are renamed (:data:`RENAMED`), a few become settings (``horizon`` -> the
env's episode limit, ``observation_filter: MeanStdFilter`` -> RLlib's mean-std env-to-module connector,
``exploration_config`` -> the epsilon schedule, ``use_gae: false`` -> ``lambda_ = 1``: the new stack always runs
GAE, and GAE with lambda 1 is the old no-GAE advantage, the discounted return minus the value), values RLlib
does not check are checked (:data:`VALUE_CHECKS`), and any other key RLlib does not know is an error naming it:
RLlib 2.60 itself stores unknown keys silently. Old stop keys become the new stack's result keys
(:func:`translate_stop`). This library's own keys: ``rl_module: factored`` (the factored model for the
algorithm, through :func:`rllib_factored.run.wiring.with_factored_model`) and ``model_config``.
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
from typing import Any, Mapping

from ray.rllib.connectors.env_to_module.mean_std_filter import MeanStdFilter
from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
from ray.rllib.core.rl_module.rl_module import RLModuleSpec

from rllib_factored.core import registry, schema, upstream
from rllib_factored.core.finite import with_finite_checks
from rllib_factored.graphs.graph_source import is_discover, resolve_graph
from rllib_factored.run.wiring import critic_setting, factored_q_settings, resolved_graph, with_factored_model

#: Old config key -> RLlib 2.60 name.
RENAMED = {
    "num_sgd_iter": "num_epochs", "sgd_minibatch_size": "minibatch_size", "lambda": "lambda_",
    "num_workers": "num_env_runners", "num_envs_per_worker": "num_envs_per_env_runner",
    "timesteps_per_iteration": "min_sample_timesteps_per_iteration",
    "learning_starts": "num_steps_sampled_before_learning_starts", "GAE": "use_gae", "gae": "use_gae",
}
#: Keys with no RLlib 2.60 counterpart.
REMOVED = {
    "soft_horizon": "episodes end with the env's own truncation", "no_done_at_end": "use the env's terminations",
    "simple_optimizer": "the new stack always uses its Learner", "sample_async": "removed in RLlib 2.x",
    "batch_mode_truncate": "use batch_mode", "monitor": "use a gymnasium RecordVideo wrapper",
}
#: Old stop keys -> result keys of the new stack.
STOP_RENAMED = {"timesteps_total": "num_env_steps_sampled_lifetime",
                "episode_reward_mean": "env_runners/episode_return_mean"}
STOP_KEYS = {"training_iteration", "time_total_s", "num_env_steps_sampled_lifetime",
             "num_env_steps_trained_lifetime", "env_runners/episode_return_mean"}
#: Deprecated RLlib keys that do nothing, and what does their job now.
DEPRECATED_INSTEAD = {
    "vf_share_layers": "use model_config's 'vf_share_layers' (the factored PPO module keeps policy and critic apart)",
    "synchronize_filters": "the new stack's connectors keep their own filter state", "worker_cls": "use env_runner_cls",
    "enable_connectors": "the new stack always runs connectors", "env_task_fn": "set the task from a callback",
}
#: AlgorithmConfig keys whose values RLlib 2.60 does not check (a negative batch trains nothing), checked here.
VALUE_CHECKS = {
    **dict.fromkeys(("train_batch_size", "train_batch_size_per_learner", "minibatch_size", "num_epochs",
                     "num_envs_per_env_runner"), schema.positive_int),
    **dict.fromkeys(("num_env_runners", "num_learners", "min_sample_timesteps_per_iteration",
                     "num_steps_sampled_before_learning_starts", "target_network_update_freq"),
                    schema.non_negative_int),
    **dict.fromkeys(("gamma", "lambda_", "clip_param"), schema.discount),
    "rollout_fragment_length": lambda name, v: v if v == "auto" else schema.positive_int(name, v),
    "lr": lambda name, v: v if isinstance(v, list) else schema.positive_number(name, v),
    "seed": lambda name, v: v if v is None else schema.non_negative_int(name, v),
}


def check_values(config) -> None:
    """:data:`VALUE_CHECKS` on an AlgorithmConfig's own values: a trial's, its grid branch resolved, so that a value
    refused outside a grid is refused inside one too."""
    for name, check in VALUE_CHECKS.items():
        value = getattr(config, name, None)
        if value is not None:
            check(f"config {name!r}", value)


def translate(run: str, env: str, raw: Mapping, where: str = "config"):
    """The AlgorithmConfig for ``run`` on ``env`` from a config dict in old or new key names."""
    if registry.dict_config_class(run) is not None:
        schema.check_keys(registry.dict_config_class(run), raw, f"{where}: {run} config")
        raw = copy.deepcopy(dict(raw))
        if "graph" in raw:  # read here, on the driver: a trial on another node has no such file
            raw["graph"] = _transition_graph_file(raw["graph"], env, raw.get("env_config") or {}, where)
        return {**raw, "env": env}
    config = registry.algorithm_class(run).get_default_config()
    known = set(config.to_dict())
    raw = copy.deepcopy(dict(raw))
    for key, value in raw.items():
        schema.refuse_nested_sampled(key, value, where)
    env_config = raw.pop("env_config", None) or {}
    if not isinstance(env_config, Mapping):
        raise ValueError(f"{where}: 'env_config' must be a mapping, got {env_config!r}")
    env_config = dict(env_config)
    settings: dict[str, Any] = {}
    new_stack = raw.get("enable_rl_module_and_learner", config.enable_rl_module_and_learner)

    module = raw.pop("rl_module", None)
    model_config = raw.pop("model_config", None)
    if "model" in raw and new_stack:
        model_config = _classic_model(raw.pop("model"), model_config, where)
    if "horizon" in raw:
        if "max_episode_steps" in env_config:
            raise ValueError(f"{where}: 'horizon' and env_config 'max_episode_steps' both set the episode limit; "
                             f"give one")
        env_config["max_episode_steps"] = raw.pop("horizon")
    observation_filter = raw.pop("observation_filter", "NoFilter")
    if observation_filter not in ("NoFilter", "MeanStdFilter"):
        raise ValueError(f"{where}: 'observation_filter' {observation_filter!r} is not supported; "
                         f"use 'MeanStdFilter' or 'NoFilter'")
    exploration = raw.pop("exploration_config", None)
    if exploration is not None:  # the new stack's epsilon schedule; the old stack takes it as it is
        settings["epsilon" if new_stack else "exploration_config"] = (
            _epsilon_schedule(exploration, where) if new_stack else exploration)
    if observation_filter != "NoFilter" and not new_stack:
        settings["observation_filter"] = observation_filter
    buffer_size = raw.pop("buffer_size", None)
    if module == "factored" and "use_critic" in known:
        try:
            critic, use_critic = critic_setting((model_config or {}).get("critic"), raw.get("use_critic"))
        except ValueError as e:
            raise ValueError(f"{where}: {e}") from None
        if critic is not None:
            model_config = {**(model_config or {}), "critic": critic}
        if use_critic is not None:
            raw["use_critic"] = use_critic
    if module is not None and not new_stack:
        raise ValueError(f"{where}: 'rl_module' is the new API stack's; on the old stack use "
                         f"model: {{custom_model: factored_policy | factored_q, custom_model_config: ...}}")
    settings.update(_renamed_settings(raw, config, known, where))
    if buffer_size is not None:  # the old name for the replay capacity, into whichever replay config stands
        settings["replay_buffer_config"] = _with_capacity(settings, config, buffer_size, where)

    lambda_ = settings.pop("lambda_", None)
    if settings.get("use_gae") is False and new_stack:
        # The new stack always runs GAE; without it (old RLlib) the advantage was the discounted return minus V,
        # which is exactly GAE with lambda = 1.
        if lambda_ not in (None, 1, 1.0):
            raise ValueError(f"{where}: 'use_gae: false' means lambda = 1 on the new stack, but 'lambda' is {lambda_}")
        settings.pop("use_gae")
        lambda_ = 1.0
    config.update_from_dict(settings)
    if lambda_ is not None:
        config.lambda_ = lambda_
    config.environment(env, env_config=env_config)
    if new_stack:  # --resume: new episodes after the restore, not iteration 1's again; a NaN stops the trial
        upstream.reseeding_after_restore(config)
        with_finite_checks(config)
    if observation_filter == "MeanStdFilter" and new_stack:
        config.env_runners(env_to_module_connector=mean_std_filter)
    if model_config is not None or module is not None:
        if module == "factored":
            _refuse_factored_q_conflicts(config, settings, where)
        _set_module(config, module, model_config, where)
    return config


def _renamed_settings(raw: Mapping, config, known: set[str], where: str) -> dict[str, Any]:
    """The config's keys under their RLlib 2.60 names, each value checked where RLlib does not; a removed,
    deprecated, unknown or doubly given key is an error naming it."""
    deprecated = upstream.deprecated_config_keys(config)
    given_as: dict[str, str] = {}
    settings = {}
    for key, value in raw.items():
        if key in REMOVED:
            raise ValueError(f"{where}: config key {key!r} was removed from RLlib ({REMOVED[key]})")
        new = RENAMED.get(key, key)
        if new in deprecated:
            instead = DEPRECATED_INSTEAD.get(new)
            raise ValueError(f"{where}: config key {key!r} is deprecated in RLlib and does nothing"
                             + (f"; {instead}" if instead else ""))
        if new not in known and new != "lambda_":
            hint = difflib.get_close_matches(key, sorted(known | set(RENAMED)), n=1)
            raise ValueError(f"{where}: unknown config key {key!r}" + (f"; did you mean {hint[0]!r}?" if hint else ""))
        if new in given_as:
            raise ValueError(f"{where}: config keys {given_as[new]!r} and {key!r} are the same setting ({new!r}); "
                             f"give one")
        given_as[new] = key
        if schema.is_sampled(value):
            schema.sampled_domain(value, f"{where}: config {key!r}")  # its arguments; its values per trial
        checked = new in VALUE_CHECKS and not schema.is_search(value) and not schema.is_sampled(value)
        settings[new] = VALUE_CHECKS[new](f"{where}: config {key!r}", value) if checked else value
    return settings


def _with_capacity(settings: Mapping, config, buffer_size, where: str) -> dict:
    """The replay config that stands (the file's, else the algorithm's) with ``buffer_size`` as its capacity."""
    replay = dict(settings.get("replay_buffer_config", config.replay_buffer_config))
    if replay.get("capacity", buffer_size) != buffer_size and "replay_buffer_config" in settings:
        raise ValueError(f"{where}: 'buffer_size' {buffer_size} and replay_buffer_config's 'capacity' "
                         f"{replay['capacity']} disagree; give one")
    return {**replay, "capacity": schema.positive_int(f"{where}: 'buffer_size'", buffer_size)}


def _transition_graph_file(value, env, env_config, where: str):
    """FactoredMCTS's ``graph`` with graph files read (a grid over files included), sizes checked where the env
    config is fixed."""
    if schema.is_search(value):
        return {**value, "grid_search": [_transition_graph_file(v, env, env_config, where) for v in value["grid_search"]]}
    if not isinstance(value, str) or is_discover(value):
        return value
    if schema.contains_search(env_config):
        return resolve_graph(value, "transition", f"{where}: 'graph'").to_dict()
    return resolved_graph(value, "transition", env, env_config, f"{where}: 'graph'").to_dict()


def _classic_model(model, model_config, where: str) -> dict:
    """RLlib's classic ``model: {...}`` on the new stack: its keys that RLlib's DefaultModelConfig has become
    model_config keys, as ``num_sgd_iter`` becomes ``num_epochs``; any other is an error naming it."""
    if not isinstance(model, Mapping):
        raise ValueError(f"{where}: 'model' must be a mapping, got {model!r}")
    fields = {f.name for f in dataclasses.fields(DefaultModelConfig)}
    unknown = sorted(set(model) - fields)
    if unknown:
        raise ValueError(f"{where}: model key(s) {unknown} have no new-stack meaning (RLlib's DefaultModelConfig "
                         f"has {sorted(fields)}); on the new stack use 'model_config'")
    both = sorted(set(model) & set(model_config or {}))
    if both:
        raise ValueError(f"{where}: {both} given in both 'model' and 'model_config'; give them once")
    return {**dict(model), **dict(model_config or {})}


def mean_std_filter(env=None, spaces=None, device=None):
    """``observation_filter: MeanStdFilter`` on the new stack: RLlib's mean-std env-to-module connector."""
    return MeanStdFilter()


def translate_stop(stop: Mapping, where: str, run: str = "PPO") -> dict:
    """Stop criteria in the new stack's result keys; a key that no result of ``run`` can have is an error (Tune
    would only warn, and train forever)."""
    out = {}
    for key, value in stop.items():
        new = STOP_RENAMED.get(key, key)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"{where}: stop {key!r} must be a number, got {value!r}")
        check_result_key(run, new, f"{where}: unknown stop key {key!r}", sorted(STOP_KEYS | set(STOP_RENAMED)))
        out[new] = value
    return out


def check_result_key(run: str, key: str, what: str, known: list[str] | None = None) -> None:
    """A key the trials must report (a stop key, a scheduler's metric) that no result of ``run`` can have is an
    error before launch, ``what`` naming it, not a run that trains forever or dies in Tune."""
    if not _reported(run, key):
        hint = difflib.get_close_matches(key, sorted(_reported_keys(run)), n=1)
        raise ValueError(f"{what}: no {run} result has it"
                         + (f"; did you mean {hint[0]!r}?" if hint else f"; use one of {known}" if known else ""))


def _reported_keys(run: str) -> set[str]:
    """The result keys a trainer reports, as far as they are fixed: Tune's, RLlib's metric names (top level and
    under ``env_runners/``), or a trainer's own ``RESULT_KEYS``."""
    tune_keys = {"training_iteration", "time_total_s", "time_this_iter_s", "timesteps_total"}
    own = getattr(registry.algorithm_class(run), "RESULT_KEYS", None)
    if own is not None:
        return tune_keys | set(own)
    metrics = upstream.rllib_result_metrics()
    return tune_keys | STOP_KEYS | set(metrics) | {f"env_runners/{m}" for m in metrics}


def _reported(run: str, key: str) -> bool:
    # learner results are keyed by module id, which is the user's: only their prefix is fixed
    free = key.startswith(("learners/", "timers/", "evaluation/")) and getattr(registry.algorithm_class(run), "RESULT_KEYS",
                                                                            None) is None
    return free or key in _reported_keys(run)


def _refuse_factored_q_conflicts(config, settings: Mapping, where: str) -> None:
    """A file that asks a factored Q for what it cannot have (``dueling: true``) is refused, not overridden."""
    if registry.factored_model(config) is not registry.Q:
        return
    for key, needed in factored_q_settings(config).items():
        if key in settings and settings[key] != needed:
            raise ValueError(f"{where}: {key!r} is {settings[key]!r}, and the factored Q (a sum over action "
                             f"components) needs {needed!r}: drop the key or set it so")


#: The model_config keys that give or check a graph: only the factored model reads them.
GRAPH_KEYS = frozenset({"graph", "value_graph", "discover", "graph_check", "graph_check_interval"})


def _set_module(config, module, model_config, where):
    """``rl_module: factored``: the factored model, as :func:`with_factored_model` gives it; another RLModule
    class (``package.module:Class``) is set with model_config as it is."""
    if module == "factored":
        try:
            with_factored_model(config, **(model_config or {}))
        except ValueError as e:
            raise ValueError(f"{where}: {e}") from None
        return
    graph_keys = sorted(GRAPH_KEYS & set(model_config or {}))
    if module is None and graph_keys:  # RLlib's own module would train, and never read the graph
        raise ValueError(f"{where}: model_config {graph_keys[0]!r} is the factored model's, and RLlib's own module "
                         f"(no 'rl_module') takes no graph: add rl_module: factored")
    if module is not None:
        config.rl_module(rl_module_spec=RLModuleSpec(module_class=registry.load(module, where)))
    config.rl_module(model_config=dict(model_config or {}))



def _epsilon_schedule(exploration: Mapping, where: str):
    kind = exploration.get("type", "EpsilonGreedy")
    unknown = set(exploration) - {"type", "initial_epsilon", "final_epsilon", "epsilon_timesteps"}
    if kind != "EpsilonGreedy" or unknown:
        raise ValueError(f"{where}: 'exploration_config' becomes the new stack's epsilon schedule; only "
                         f"EpsilonGreedy with initial_epsilon, final_epsilon, epsilon_timesteps translates")
    return [[0, float(exploration.get("initial_epsilon", 1.0))],
            [int(exploration.get("epsilon_timesteps", 10000)), float(exploration.get("final_epsilon", 0.05))]]


def without_aliases(base: dict, over: Mapping) -> dict:
    """``base`` without the keys that ``over`` sets under their other name (``--config '{"minibatch_size": 64}'``
    over a file's ``sgd_minibatch_size``): an override replaces the setting, whichever name either uses. Within
    one file or one override, two names for one setting stay an error."""
    overridden = {RENAMED.get(key, key) for key in over}
    return {key: value for key, value in base.items() if RENAMED.get(key, key) not in overridden or key in over}
