"""RLlib's classic tuned-example format, read into Ray Tune runs for RLlib 2.60 (whose CLI is gone).

    experiment-name:
      run: PPO                       # an RLlib algorithm, or this library's FastDQN
      env: rllib_factored/AntBullet-v0
      stop: {timesteps_total: 1000000}
      checkpoint_freq: 10
      num_samples: 1
      config: {...}                  # AlgorithmConfig keys; the appendix's old names are translated

Config keys of RLlib's older releases (the paper's appendix uses them) are translated to their RLlib 2.60
names (:data:`RENAMED`), a few become settings (``horizon`` -> the env's episode limit, ``observation_filter:
MeanStdFilter`` -> RLlib's mean-std env-to-module connector, ``exploration_config`` -> the epsilon schedule,
``use_gae: false`` -> ``lambda_ = 1``: the new stack always runs GAE, and GAE with lambda 1 is the old
no-GAE advantage, the discounted return minus the value),
and any other key RLlib does not know is an error naming it: RLlib 2.60 itself stores unknown keys silently.
This library's own keys: ``rl_module: factored`` (the factored RLModule for the algorithm) and
``model_config`` (see :mod:`rllib_factored.model_config`). ``{grid_search: [...]}`` values are Tune's.
"""

from __future__ import annotations

import copy
import difflib
import importlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import yaml

from rllib_factored import schema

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
EXPERIMENT_KEYS = {"run", "env", "stop", "config", "checkpoint_freq", "checkpoint_at_end", "keep_checkpoints_num",
                   "num_samples", "storage_path"}
OWN_TRAINERS = {"FastDQN": "rllib_factored.fast_dqn:FastDQN",
                "FactoredMCTS": "rllib_factored.factored_mcts:FactoredMCTS"}
#: Trainers configured by a plain dict, checked by their own config class, rather than an AlgorithmConfig.
DICT_CONFIGS = {"FactoredMCTS": "rllib_factored.factored_mcts:MCTSConfig"}
FACTORED_MODULES = {"PPO": "rllib_factored.rl_modules:FactoredPPOModule",
                    "DQN": "rllib_factored.rl_modules:FactoredDQNModule",
                    "FastDQN": "rllib_factored.rl_modules:FactoredDQNModule"}


def algorithm_class(run: str):
    """The trainable for ``run:``, imported lazily (``Tuner("PPO")`` would import every algorithm RLlib has)."""
    if run in OWN_TRAINERS:
        return _load(OWN_TRAINERS[run])
    from ray.rllib.algorithms.registry import ALGORITHMS

    if run not in ALGORITHMS:
        raise ValueError(f"Unknown 'run' {run!r}: RLlib's algorithms are {sorted(ALGORITHMS)}, "
                         f"this library's trainers {sorted(OWN_TRAINERS)}")
    return ALGORITHMS[run]()[0]


@dataclass
class Experiment:
    """One named experiment of a tuned-example file, translated."""

    name: str
    run: str
    config: Any  # the AlgorithmConfig, or a dict for DICT_CONFIGS trainers (grid_search values still inside)
    stop: dict = field(default_factory=dict)
    checkpoint_freq: int = 0
    checkpoint_at_end: bool = True
    keep_checkpoints_num: int | None = None
    num_samples: int = 1
    storage_path: str | None = None

    @property
    def trainable(self):
        return algorithm_class(self.run)

    def trial_configs(self) -> list:
        """Every trial's AlgorithmConfig (the grid expanded, times num_samples), built without training."""
        from ray.tune.search.variant_generator import generate_variants

        plain = isinstance(self.config, dict)
        configs = []
        for _, resolved in generate_variants(self.config if plain else self.config.to_dict()):  # as Tune's
            for _ in range(self.num_samples):
                configs.append(_load(DICT_CONFIGS[self.run]).from_dict(resolved) if plain
                               else type(self.config).from_dict(resolved))
        return configs

    def check(self) -> None:
        """Every trial as it will run, checked here on the driver before Tune starts one: its config's values,
        that its env can be made, that its factored model builds for the env's spaces (model_config's keys, the
        graph's sizes) or that FactoredMCTS's graph and actions fit its env. A mistake is a ValueError naming
        the experiment, not a trial failure."""
        where = f"experiment {self.name!r}"
        spaces: dict[str, tuple] = {}
        try:
            trials = self.trial_configs()
        except ValueError as e:
            raise ValueError(f"{where}: {e}") from None
        for config in trials:
            try:
                if not hasattr(config, "enable_rl_module_and_learner"):  # FactoredMCTS's own config
                    from rllib_factored.factored_mcts import FactoredMCTS

                    FactoredMCTS.env_and_graph(config)[0].close()
                    continue
                try:
                    config.validate()  # RLlib's own checks (minibatch_size <= train_batch_size, ...), here
                except (ValueError, TypeError, KeyError) as e:
                    raise ValueError(str(e).strip().splitlines()[0]) from None
                key = repr((config.env, sorted(config.env_config.items(), key=str)))
                if key not in spaces:
                    spaces[key] = _spaces(config.env, config.env_config)
                _build_model(config, *spaces[key])
            except ValueError as e:
                raise ValueError(f"{where}: {e}") from None


def _spaces(env, env_config) -> tuple:
    from rllib_factored.model_config import with_env

    return with_env(env, env_config, lambda made: (made.observation_space, made.action_space))


def _build_model(config, obs_space, action_space) -> None:
    """Builds the trial's factored model for the env's spaces, as the learner will: its setup checks the keys."""
    from rllib_factored.model_config import FactoredModelConfig, is_dqn
    from rllib_factored.networks import FactoredQ, critic_network, policy_network

    if config.enable_rl_module_and_learner:
        spec = config.rl_module_spec
        if spec is not None and getattr(spec.module_class, "__module__", "").startswith("rllib_factored."):
            config.get_rl_module_spec(spaces={"default_policy": (obs_space, action_space)}).build()
        return
    custom = config.model.get("custom_model")
    if custom in ("factored_policy", "factored_q"):
        factored = FactoredModelConfig.from_model_config(config.model.get("custom_model_config"),
                                                         "DQN" if is_dqn(config) else "PPO")
        if custom == "factored_q":
            FactoredQ(factored, obs_space, factored.component_sizes(int(action_space.n)))
        else:
            policy_network(factored, obs_space, action_space), critic_network(factored, obs_space)


def load_file(path, overrides: Mapping | None = None, stop: Mapping | None = None,
              num_samples: int | None = None, storage_path: str | None = None,
              checkpoint_freq: int | None = None) -> list[Experiment]:
    """Reads a tuned-example YAML file; ``overrides`` (``--config``) is merged over every experiment's config,
    ``num_samples`` and ``checkpoint_freq`` (given: not None) over its own."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"Tuned-example file {str(path)!r} does not exist")
    try:
        data = yaml.load(path.read_text(), Loader=UniqueKeyLoader)
    except yaml.YAMLError as e:
        raise ValueError(f"{path}: not valid YAML: {' '.join(str(e).split())}") from None
    if not isinstance(data, dict) or not data:
        raise ValueError(f"{path}: expected {{experiment_name: {{run: ..., env: ..., config: ...}}}}")
    return [from_spec(name, spec, overrides=overrides, stop=stop, num_samples=num_samples,
                      storage_path=storage_path, checkpoint_freq=checkpoint_freq,
                      where=f"{path}: experiment {name!r}", base_dir=path.parent)
            for name, spec in data.items()]


class UniqueKeyLoader(yaml.SafeLoader):
    """``yaml.safe_load``'s loader, but a key given twice in one mapping is an error, not the last one winning."""

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f"key {key!r} is given twice in one mapping", key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


def from_spec(name: str, spec: Mapping, overrides: Mapping | None = None, stop: Mapping | None = None,
              num_samples: int | None = None, storage_path: str | None = None, checkpoint_freq: int | None = None,
              where: str = "", base_dir: Path | None = None) -> Experiment:
    """One experiment from its spec; graph files its config names are relative to ``base_dir`` (the YAML's
    folder), those of ``overrides`` (``--config``) to the working directory."""
    where = where or f"experiment {name!r}"
    if not isinstance(spec, Mapping):
        raise ValueError(f"{where}: expected a mapping with 'run', 'env' and 'config'")
    unknown = sorted(set(spec) - EXPERIMENT_KEYS - {"local_dir"})
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {unknown}; the keys are {sorted(EXPERIMENT_KEYS)}")
    if "run" not in spec:
        raise ValueError(f"{where}: 'run' is missing (PPO, DQN, FastDQN, ...)")
    run = spec["run"]
    if not isinstance(run, str):
        raise ValueError(f"{where}: 'run' must be an algorithm's name (PPO, DQN, FastDQN, ...), got {run!r}")
    for key, value in (("config", spec.get("config")), ("stop", spec.get("stop"))):
        if value is not None and not isinstance(value, Mapping):
            raise ValueError(f"{where}: {key!r} must be a mapping, got {value!r}")
    own = _graph_files(dict(spec.get("config") or {}), run, base_dir or Path.cwd(), where)
    raw = _deep_merge(_without_aliases(own, overrides or {}), _graph_files(dict(overrides or {}), run, Path.cwd(), where))
    env = raw.pop("env", spec.get("env"))
    if env is None:
        raise ValueError(f"{where}: 'env' is missing")
    if not isinstance(env, (str, type)):
        raise ValueError(f"{where}: 'env' must be an env id (a string), got {env!r}")
    config = translate(run, env, raw, where)
    merged_stop = {**(spec.get("stop") or {}), **(stop or {})}
    samples = num_samples if num_samples is not None else spec.get("num_samples", 1)
    every = checkpoint_freq if checkpoint_freq is not None else spec.get("checkpoint_freq", 0)
    keep = spec.get("keep_checkpoints_num")
    return Experiment(name=name, run=run, config=config, stop=translate_stop(merged_stop, where, run),
                      checkpoint_freq=schema.non_negative_int(f"{where}: 'checkpoint_freq' (--checkpoint-freq)", every),
                      checkpoint_at_end=schema.boolean(f"{where}: 'checkpoint_at_end'",
                                                       spec.get("checkpoint_at_end", True)),
                      keep_checkpoints_num=None if keep is None else schema.positive_int(
                          f"{where}: 'keep_checkpoints_num'", keep),
                      num_samples=schema.positive_int(f"{where}: 'num_samples' (--num-samples)", samples),
                      storage_path=storage_path or spec.get("storage_path") or spec.get("local_dir"))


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


def _graph_files(config: dict, run: str, base_dir: Path, where: str) -> dict:
    """``config`` with the graph files it names (model_config's ``graph`` and ``value_graph``, FactoredMCTS's
    ``graph``; also inside a ``grid_search``) made absolute against ``base_dir``; a missing file is an error."""
    from rllib_factored.graph import is_graph_file

    def absolute(key: str, value):
        if schema.is_search(value):
            return {**value, "grid_search": [absolute(key, option) for option in value["grid_search"]]}
        if not is_graph_file(value):
            return value
        path = (base_dir / Path(value).expanduser()).resolve()
        if not path.is_file():
            raise ValueError(f"{where}: {key} names the graph file {value!r}, which does not exist ({path})")
        return str(path)

    if run in DICT_CONFIGS:
        return {**config, "graph": absolute("'graph'", config["graph"])} if "graph" in config else config
    model_config = config.get("model_config")
    if isinstance(model_config, Mapping):
        config["model_config"] = {k: absolute(f"model_config {k!r}", v) if k in ("graph", "value_graph") else v
                                  for k, v in model_config.items()}
    return config


def translate(run: str, env: str, raw: Mapping, where: str = "config"):
    """The AlgorithmConfig for ``run`` on ``env`` from a config dict in old or new key names."""
    if run in DICT_CONFIGS:
        schema.check_keys(_load(DICT_CONFIGS[run]), raw, f"{where}: {run} config")
        raw = copy.deepcopy(dict(raw))
        if "graph" in raw:  # read here, on the driver: a trial on another node has no such file
            raw["graph"] = _transition_graph_file(raw["graph"], env, raw.get("env_config") or {}, where)
        return {**raw, "env": env}
    config = algorithm_class(run).get_default_config()
    known = set(config.to_dict())
    raw = copy.deepcopy(dict(raw))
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
        from rllib_factored.model_config import critic_setting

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
    from rllib_factored import upstream

    deprecated = upstream.deprecated_config_keys(config)
    given_as: dict[str, str] = {}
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
        settings[new] = VALUE_CHECKS[new](f"{where}: config {key!r}", value) if new in VALUE_CHECKS and not \
            schema.is_search(value) else value
    if buffer_size is not None:  # the old name for the replay capacity, into whichever replay config stands
        replay = dict(settings.get("replay_buffer_config", config.replay_buffer_config))
        if replay.get("capacity", buffer_size) != buffer_size and "replay_buffer_config" in settings:
            raise ValueError(f"{where}: 'buffer_size' {buffer_size} and replay_buffer_config's 'capacity' "
                             f"{replay['capacity']} disagree; give one")
        settings["replay_buffer_config"] = {**replay, "capacity": schema.positive_int(f"{where}: 'buffer_size'",
                                                                                     buffer_size)}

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
    if new_stack:  # --resume: new episodes after the restore, not iteration 1's again
        upstream.reseeding_after_restore(config)
    if observation_filter == "MeanStdFilter" and new_stack:
        config.env_runners(env_to_module_connector=mean_std_filter)
    if model_config is not None or module is not None:
        _set_module(config, run, module, model_config, where)
    return config


def _transition_graph_file(value, env, env_config, where: str):
    """FactoredMCTS's ``graph`` with graph files read (a grid over files included), sizes checked where the env
    config is fixed."""
    from rllib_factored.graph import FactoredGraph, graph_of_kind, is_graph_file
    from rllib_factored.model_config import graph_file

    if schema.is_search(value):
        return {**value, "grid_search": [_transition_graph_file(v, env, env_config, where) for v in value["grid_search"]]}
    if not is_graph_file(value):
        return value
    if schema.contains_search(env_config):
        return graph_of_kind(FactoredGraph.load(value), "transition", f"{where}: graph file {value!r}").to_dict()
    return graph_file(value, "transition", env, env_config, f"{where}: 'graph'").to_dict()


def _classic_model(model, model_config, where: str) -> dict:
    """RLlib's classic ``model: {...}`` on the new stack: its keys that RLlib's DefaultModelConfig has become
    model_config keys, as ``num_sgd_iter`` becomes ``num_epochs``; any other is an error naming it."""
    import dataclasses

    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig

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
    from ray.rllib.connectors.env_to_module.mean_std_filter import MeanStdFilter

    return MeanStdFilter()


def translate_stop(stop: Mapping, where: str, run: str = "PPO") -> dict:
    """Stop criteria in the new stack's result keys; a key that no result of ``run`` can have is an error (Tune
    would only warn, and train forever)."""
    out = {}
    for key, value in stop.items():
        new = STOP_RENAMED.get(key, key)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"{where}: stop {key!r} must be a number, got {value!r}")
        if not _reported(run, new):
            known = sorted(STOP_KEYS | set(STOP_RENAMED))
            hint = difflib.get_close_matches(new, sorted(_reported_keys(run)), n=1)
            raise ValueError(f"{where}: unknown stop key {key!r}: no {run} result has it"
                             + (f"; did you mean {hint[0]!r}?" if hint else f"; use one of {known}"))
        out[new] = value
    return out


def _reported_keys(run: str) -> set[str]:
    """The result keys a trainer reports, as far as they are fixed: Tune's, RLlib's metric names (top level and
    under ``env_runners/``), or a trainer's own ``RESULT_KEYS``."""
    from rllib_factored import upstream

    tune_keys = {"training_iteration", "time_total_s", "time_this_iter_s", "timesteps_total"}
    own = getattr(algorithm_class(run), "RESULT_KEYS", None)
    if own is not None:
        return tune_keys | set(own)
    metrics = upstream.rllib_result_metrics()
    return tune_keys | STOP_KEYS | set(metrics) | {f"env_runners/{m}" for m in metrics}


def _reported(run: str, key: str) -> bool:
    # learner results are keyed by module id, which is the user's: only their prefix is fixed
    free = key.startswith(("learners/", "timers/", "evaluation/")) and getattr(algorithm_class(run), "RESULT_KEYS",
                                                                            None) is None
    return free or key in _reported_keys(run)


def _set_module(config, run, module, model_config, where):
    """The factored module (``rl_module: factored``) or another RLModule class, with model_config's graph kinds
    resolved on this driver, per trial where the env config is searched."""
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec

    from rllib_factored.model_config import is_dqn, resolve_model_config, use_factored_dqn_learner

    model_config = dict(model_config or {})
    factored = module == "factored"
    if factored:
        if run not in FACTORED_MODULES:
            raise ValueError(f"{where}: 'rl_module: factored' has no module for {run!r}; "
                             f"it has {sorted(FACTORED_MODULES)}")
        module = FACTORED_MODULES[run]
    if module is not None:
        config.rl_module(rl_module_spec=RLModuleSpec(module_class=_load(module, where)))
    if factored:
        try:
            if is_dqn(config):
                use_factored_dqn_learner(config)
            model_config = resolve_model_config(model_config, config.env, config.env_config, is_dqn(config))
        except ValueError as e:
            raise ValueError(f"{where}: {e}") from None
    config.rl_module(model_config=model_config)


def _epsilon_schedule(exploration: Mapping, where: str):
    kind = exploration.get("type", "EpsilonGreedy")
    unknown = set(exploration) - {"type", "initial_epsilon", "final_epsilon", "epsilon_timesteps"}
    if kind != "EpsilonGreedy" or unknown:
        raise ValueError(f"{where}: 'exploration_config' becomes the new stack's epsilon schedule; only "
                         f"EpsilonGreedy with initial_epsilon, final_epsilon, epsilon_timesteps translates")
    return [[0, float(exploration.get("initial_epsilon", 1.0))],
            [int(exploration.get("epsilon_timesteps", 10000)), float(exploration.get("final_epsilon", 0.05))]]


def _without_aliases(base: dict, over: Mapping) -> dict:
    """``base`` without the keys that ``over`` sets under their other name (``--config '{"minibatch_size": 64}'``
    over a file's ``sgd_minibatch_size``): an override replaces the setting, whichever name either uses. Within
    one file or one override, two names for one setting stay an error."""
    overridden = {RENAMED.get(key, key) for key in over}
    return {key: value for key, value in base.items() if RENAMED.get(key, key) not in overridden or key in over}


def _deep_merge(base: dict, over: Mapping) -> dict:
    for key, value in over.items():
        if isinstance(value, Mapping) and isinstance(base.get(key), Mapping) and "grid_search" not in value:
            base[key] = _deep_merge(dict(base[key]), value)
        else:
            base[key] = value
    return base


def _load(target: str, where: str = "rl_module"):
    module_name, _, attr = target.replace(":", ".").rpartition(".")
    try:
        return getattr(importlib.import_module(module_name), attr)
    except (ImportError, AttributeError, ValueError):
        raise ValueError(f"{where}: cannot import {target!r} (write 'package.module:Class')") from None
