"""RLlib's classic tuned-example format, read into Ray Tune runs for RLlib 2.60 (whose CLI is gone).

    experiment-name:
      run: PPO                       # an RLlib algorithm, or this library's FastDQN
      env: rllib_factored/AntBullet-v0
      stop: {timesteps_total: 1000000}
      checkpoint_freq: 10
      num_samples: 1
      config: {...}                  # AlgorithmConfig keys; the appendix's old names are translated

The config's keys are translated by :mod:`rllib_factored.run.classic_keys` (old names, ``rl_module: factored``,
``model_config``); ``{grid_search: [...]}`` values are Tune's. :meth:`Experiment.check` checks every trial as
Tune will expand it, on the driver, before Ray starts.
"""

from __future__ import annotations

import itertools
import math
import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from rllib_factored.core import registry, schema
from rllib_factored.discovery.discover_in_run import UnequalBudgetWarning, budget_overshoot
from rllib_factored.envs.access import env_spaces
from rllib_factored.graphs.graph_source import graph_path, is_graph_file
from rllib_factored.models.build_check import available_memory
from rllib_factored.run import trial
from rllib_factored.run.classic_keys import check_values, translate, translate_stop, without_aliases
from rllib_factored.run.wiring import check_model_builds

EXPERIMENT_KEYS = {"run", "env", "stop", "config", "checkpoint_freq", "checkpoint_at_end", "keep_checkpoints_num",
                   "num_samples", "storage_path"}
#: The driver's memory per trial: a Tune ``Trial`` holding a PPO config, 12.7 KB, measured by
#: ``python benchmarks/timings/tune_trial_memory.py`` (more once it has results: this is the least).
TRIAL_BYTES = 13 * 1024


@dataclass
class Experiment:
    """One named experiment of a tuned-example file, translated."""

    name: str
    run: str
    config: Any  # the AlgorithmConfig, or a dict for trainers with a dict config (grid_search values still inside)
    stop: dict = field(default_factory=dict)
    checkpoint_freq: int = 0
    checkpoint_at_end: bool = True
    keep_checkpoints_num: int | None = None
    #: keep only the K checkpoints best by the return (the greedy evaluation's where the run evaluates)
    keep_best: int | None = None
    #: log every trial's results to this MLflow tracking URI too (``--mlflow``)
    mlflow: str | None = None
    #: log every trial's results to this W&B project too (``--wandb``)
    wandb: str | None = None
    #: Tune's trial scheduler (``--scheduler``: rllib_factored.run.schedulers), and how many trials run at once
    scheduler: Any = None
    #: Tune's search algorithm (``--search-alg``: rllib_factored.run.schedulers), None for Tune's own grid and random
    search_alg: Any = None
    max_concurrent_trials: int | None = None
    num_samples: int = 1
    storage_path: str | None = None

    @property
    def evaluation_interval(self) -> int:
        """Every how many iterations the trials evaluate greedily (RLlib's evaluation env runners; 0: never)."""
        return int(getattr(self.config, "evaluation_interval", None) or 0) if not isinstance(self.config, dict) else 0

    def keep_best_checkpoints(self, k: int) -> None:
        """Keep only the ``k`` checkpoints with the best return (the greedy evaluation's where the trials evaluate,
        else the training return): they must be taken where that return is reported."""
        where = f"experiment {self.name!r}: --keep-best"
        schema.positive_int("--keep-best", k)
        if not self.checkpoint_freq:
            raise ValueError(f"{where} needs checkpoints to choose from: give --checkpoint-freq N")
        every = self.evaluation_interval
        if every and self.checkpoint_freq % every:
            raise ValueError(f"{where} scores each checkpoint by the evaluation return, reported every {every} "
                             f"iterations (--eval-interval), and --checkpoint-freq {self.checkpoint_freq} is not a "
                             f"multiple of it")
        self.keep_best = k

    @property
    def trainable(self):
        """The trainable Tune runs: ``run``'s class, going on from its trials' newest whole checkpoints
        (:mod:`rllib_factored.core.resumable`)."""
        return trial.trainable(registry.algorithm_class(self.run))

    def trial_configs(self) -> list:
        """Every trial's AlgorithmConfig (the grid expanded, times num_samples), built without training; where
        the config samples values, the configs at each sampled search's check points instead."""
        return [config for _, config in self.trials()]

    @property
    def spec(self) -> dict:
        """The config as a plain dict, its searches written as data."""
        return self.config if isinstance(self.config, dict) else self.config.to_dict()

    @property
    def n_trials(self) -> int:
        """How many trials Tune runs: the grid's points times num_samples (a sampled search draws per sample)."""
        return self.num_samples * math.prod(len(options) for _, options in _grid_paths(self.spec, sampled=False))

    @property
    def param_space(self):
        """The config as Tune's ``param_space``; where it samples values, a plain dict with each sampled search one
        of Tune's distributions."""
        spec = self.spec
        return schema.with_domains(spec) if schema.contains_sampled(spec) else self.config

    def trials(self) -> list[tuple[str, Any]]:
        """``(branch, config)`` for every trial: ``branch`` names the grid values that made it (``lr=-1.0,
        seed=2``), the config is built as Tune's expansion will build it. A value that cannot be resolved (an
        env_config a graph cannot be read for) is a ValueError naming its branch and the cause."""
        from ray.tune.search.variant_generator import generate_variants

        plain = isinstance(self.config, dict)
        spec = self.spec
        grids = _grid_paths(spec)
        out = []
        for values in itertools.product(*(options for _, options in grids)):
            branch = ", ".join(f"{'.'.join(map(str, path)).lstrip('_')}={value!r}"
                               for (path, _), value in zip(grids, values)) or "the only trial"
            one = _set_paths(spec, {path: value for (path, _), value in zip(grids, values)})
            try:
                ((_, resolved),) = generate_variants(one)  # resolves the tune.sample_from graphs, as Tune does
                config = registry.dict_config_class(self.run).from_dict(resolved) if plain else \
                    type(self.config).from_dict(resolved)
            except Exception as e:  # Tune wraps a graph's error in "Failed to evaluate expression"
                cause = e.__cause__ or e.__context__ or e
                raise ValueError(f"grid branch {branch}: {str(cause).strip().splitlines()[0]}") from None
            out += [(branch, config)] * (1 if schema.contains_sampled(spec) else self.num_samples)
        return out

    def check(self) -> int:
        """Every trial as it will run, checked here on the driver before Tune starts one: its config's values
        (in every grid branch, as outside a grid), that its env can be made, that its factored model builds for
        the env's spaces (model_config's keys, the graph's sizes) or that FactoredMCTS's graph and actions fit its
        env; returns the number of trials checked. A mistake is a ValueError naming the experiment and the grid
        branch, not a trial failure."""
        where = f"experiment {self.name!r}"
        need, free = self.n_trials * TRIAL_BYTES, available_memory()
        if need > free / 2:  # Tune keeps every trial, and snapshots them all every 10 s
            raise ValueError(f"{where}: {self.n_trials:,} trials (num_samples {self.num_samples:,} times the grid's "
                             f"points) need about {need / 2 ** 30:.1f} GiB of Tune's trial state on the driver "
                             f"({TRIAL_BYTES // 1024} KB each), and this machine has {free / 2 ** 30:.1f} GiB "
                             f"available: run at most {int(free / 2 / TRIAL_BYTES):,}")
        spaces: dict[str, tuple] = {}
        try:
            trials = self.trials()
        except ValueError as e:
            raise ValueError(f"{where}: {e}") from None
        checked, warned = set(), set()
        for branch, config in trials:
            if branch in checked:  # num_samples copies of one branch: checked once
                continue
            checked.add(branch)
            try:
                if not hasattr(config, "enable_rl_module_and_learner"):  # a dict config: its trainer checks it
                    self.trainable.check_config(config)
                    continue
                check_values(config)
                try:
                    config.validate()  # RLlib's own checks (minibatch_size <= train_batch_size, ...), here
                except (ValueError, TypeError, KeyError) as e:
                    raise ValueError(str(e).strip().splitlines()[0]) from None
                key = repr((config.env, sorted(config.env_config.items(), key=str)))
                if key not in spaces:
                    spaces[key] = env_spaces(config.env, config.env_config)
                check_model_builds(config, *spaces[key])
                overshoot = budget_overshoot(config, self.stop)
                if overshoot and overshoot not in warned:  # once per experiment, not per seed
                    warned.add(overshoot)
                    warnings.warn(f"{where}: {overshoot}", UnequalBudgetWarning, stacklevel=2)
            except ValueError as e:
                raise ValueError(f"{where}, grid branch {branch}: {e}" if len(trials) > 1 else f"{where}: {e}") \
                    from None
        return len(trials)


def _grid_paths(spec, path=(), sampled: bool = True) -> list[tuple[tuple, list]]:
    """Where a config holds ``{"grid_search": [...]}``: ``(path of keys, options)``, in Tune's order; and, with
    ``sampled``, each sampled search with the points it is checked at (``schema.check_points``)."""
    if isinstance(spec, Mapping):
        if set(spec) == {"grid_search"}:
            return [(path, list(spec["grid_search"]))]
        if schema.is_sampled(spec):
            return [(path, schema.check_points(spec, "config " + ".".join(map(str, path))))] if sampled else []
        return [found for key, value in spec.items() for found in _grid_paths(value, (*path, key), sampled)]
    return []


def _set_paths(spec, values: Mapping[tuple, Any]):
    """A copy of ``spec`` with the value at each path replaced."""
    if () in values:
        return values[()]
    if not isinstance(spec, Mapping):
        return spec
    return {key: _set_paths(value, {p[1:]: v for p, v in values.items() if p[0] == key})
            if any(p[0] == key for p in values) else value for key, value in spec.items()}


def load_file(path, overrides: Mapping | None = None, stop: Mapping | None = None,
              num_samples: int | None = None, storage_path: str | None = None,
              checkpoint_freq: int | None = None) -> list[Experiment]:
    """Reads a tuned-example YAML file; ``overrides`` (``--config``) is merged over every experiment's config,
    ``num_samples`` and ``checkpoint_freq`` (given: not None) over its own."""
    path = Path(path)
    data = schema.load_yaml(path, "Tuned-example file")
    if not isinstance(data, dict) or not data:
        raise ValueError(f"{path}: expected {{experiment_name: {{run: ..., env: ..., config: ...}}}}")
    return [from_spec(name, spec, overrides=overrides, stop=stop, num_samples=num_samples,
                      storage_path=storage_path, checkpoint_freq=checkpoint_freq,
                      where=f"{path}: experiment {name!r}", base_dir=path.parent)
            for name, spec in data.items()]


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
    raw = _deep_merge(without_aliases(own, overrides or {}), _graph_files(dict(overrides or {}), run, Path.cwd(), where))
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


def _graph_files(config: dict, run: str, base_dir: Path, where: str) -> dict:
    """``config`` with the graph files it names (model_config's ``graph`` and ``value_graph``, FactoredMCTS's
    ``graph``; also inside a ``grid_search``) made absolute against ``base_dir``; a missing file is an error."""
    def absolute(key: str, value):
        if schema.is_search(value):
            return {**value, "grid_search": [absolute(key, option) for option in value["grid_search"]]}
        return graph_path(value, base_dir, f"{where}: {key}") if is_graph_file(value) else value

    if registry.dict_config_class(run) is not None:
        return {**config, "graph": absolute("'graph'", config["graph"])} if "graph" in config else config
    model_config = config.get("model_config")
    if isinstance(model_config, Mapping):
        config["model_config"] = {k: absolute(f"model_config {k!r}", v) if k in ("graph", "value_graph") else v
                                  for k, v in model_config.items()}
    return config


def _deep_merge(base: dict, over: Mapping) -> dict:
    for key, value in over.items():
        if (isinstance(value, Mapping) and isinstance(base.get(key), Mapping) and "grid_search" not in value
                and not schema.is_sampled(value) and not schema.is_sampled(base[key])):
            base[key] = _deep_merge(dict(base[key]), value)
        else:
            base[key] = value
    return base


def run_path(experiment: Experiment) -> str:
    """Where Tune writes the experiment's run: ``<storage path>/<name>``."""
    return os.path.join(os.path.abspath(experiment.storage_path or os.path.expanduser("~/ray_results")),
                        experiment.name)
