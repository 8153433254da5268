"""Tune's trial schedulers and search algorithms from the command line: ``rllib train|benchmark --scheduler
asha|median|pbt`` and ``--search-alg optuna|hyperopt|random``.

Each is Tune's own class (ASHAScheduler, MedianStoppingRule, PopulationBasedTraining), set from the experiment:

- the metric is the return (``--metric``: any result key; default the greedy evaluation's return where the run
  evaluates, else the training return), ``--mode max`` by default;
- time is the quantity the experiment stops on: env steps (``stop: {timesteps_total: N}``), else iterations;
- ASHA stops a trial early at rungs from a tenth of the budget on (reduction factor 4); the median rule stops a
  trial below the median of the others at the same time, from a tenth of the budget on;
- PBT, every fifth of the budget, copies the weights of a top-quartile trial into a bottom-quartile one and
  mutates the copied config among the grid's own values of each searched key. It copies weights, so every trial
  must have the same network: a grid over the graph, ``dense``, ``mode`` or the hidden sizes is refused (a copy
  between different networks would fail inside the trial, or load the wrong weights).

A search algorithm picks each trial's values from the config's sampled searches (``lr: {loguniform: [1e-5,
1e-3]}``; :data:`rllib_factored.core.schema.SAMPLERS`), ``--num-samples`` trials in all, by the same metric and mode:
Tune's OptunaSearch or HyperOptSearch, learning from the results so far, or Tune's own random draws (``random``,
what a sampled search gets with no ``--search-alg``). Optuna and HyperOpt take no grid: a ``grid_search`` there is
refused, with ``choice`` as the way to search over a list.
"""

from __future__ import annotations

from rllib_factored.core import schema, upstream
from rllib_factored.graphs.graph_source import is_discover
from rllib_factored.run.classic_keys import check_result_key
from rllib_factored.run.experiment import Experiment

SCHEDULERS = ("asha", "median", "pbt")
SEARCH_ALGS = ("optuna", "hyperopt", "random")
#: model_config keys that change the network: PBT cannot copy weights between trials that differ in them
NETWORK_KEYS = ("graph", "value_graph", "dense", "mode", "fcnet_hiddens", "critic", "critic_hiddens")


def metric_of(experiment: Experiment, metric: str | None) -> str:
    """``--metric`` as given, else the return the experiment reports (a flat key Tune finds in every result)."""
    if metric:
        check_result_key(experiment.run, metric, f"--metric {metric!r}")
        return metric
    return upstream.checkpoint_score_key(upstream.EVAL_EPISODE_RETURN if experiment.evaluation_interval
                                         else upstream.EPISODE_RETURN)


def scheduler(name: str, experiment: Experiment, metric: str | None = None, mode: str = "max"):
    """Tune's scheduler ``name`` for the experiment (this module's docstring says how it is set)."""
    from ray.tune.schedulers import ASHAScheduler, MedianStoppingRule, PopulationBasedTraining

    if name not in SCHEDULERS:
        raise ValueError(f"--scheduler {name!r}: the schedulers are {list(SCHEDULERS)}")
    if mode not in ("max", "min"):
        raise ValueError(f"--mode {mode!r}: max or min")
    time_attr, limit = budget(experiment)
    metric = metric_of(experiment, metric)
    if name == "asha":
        return ASHAScheduler(time_attr=time_attr, metric=metric, mode=mode, max_t=limit,
                             grace_period=max(limit // 10, 1))
    if name == "median":
        return MedianStoppingRule(time_attr=time_attr, metric=metric, mode=mode, grace_period=max(limit // 10, 1),
                                  min_samples_required=2)
    return PopulationBasedTraining(time_attr=time_attr, metric=metric, mode=mode,
                                   perturbation_interval=max(limit // 5, 1),
                                   hyperparam_mutations=mutations(experiment))


def search_alg(name: str, experiment: Experiment, metric: str | None = None, mode: str = "max"):
    """Tune's search algorithm ``name`` for the experiment, or None for ``random`` (Tune's own draws)."""
    where = f"experiment {experiment.name!r}: --search-alg {name}"
    if name not in SEARCH_ALGS:
        raise ValueError(f"--search-alg {name!r}: the search algorithms are {list(SEARCH_ALGS)}")
    spec = experiment.spec
    if not schema.contains_sampled(spec):
        raise ValueError(f"{where} has nothing to search: give a config key a sampled search, e.g. "
                         f"--config '{{\"lr\": {{\"loguniform\": [1e-5, 1e-3]}}}}' (one of {list(schema.SAMPLERS)})")
    if name == "random":
        return None
    if schema.contains_search(spec):
        raise ValueError(f"{where} takes no grid_search (Tune's {name} samples every trial's values): search a "
                         f"list with {{choice: [...]}} instead")
    if name == "optuna":
        try:
            from ray.tune.search.optuna import OptunaSearch
        except ImportError as e:
            raise ValueError(f"{where} needs Optuna ({e}): pip install 'rllib-factored[search]'") from None
        return OptunaSearch(metric=metric_of(experiment, metric), mode=mode, seed=0)
    try:
        import hyperopt  # noqa: F401
        from ray.tune.search.hyperopt import HyperOptSearch
    except ImportError as e:
        raise ValueError(f"{where} needs HyperOpt ({e}): pip install 'rllib-factored[search]'") from None
    return HyperOptSearch(metric=metric_of(experiment, metric), mode=mode, random_state_seed=0)


def budget(experiment: Experiment) -> tuple[str, int]:
    """The result key a scheduler schedules by, and the budget in it the trials stop at."""
    for key in ("num_env_steps_sampled_lifetime", "training_iteration"):
        if isinstance(experiment.stop.get(key), (int, float)):
            return key, int(experiment.stop[key])
    raise ValueError(f"experiment {experiment.name!r}: --scheduler needs a budget to schedule against: stop on "
                     f"timesteps_total or training_iteration")


def mutations(experiment: Experiment) -> dict:
    """PBT's mutations: each grid-searched config key with its grid values; the network must not vary."""
    where = f"experiment {experiment.name!r}: --scheduler pbt"
    config = experiment.config if isinstance(experiment.config, dict) else experiment.config.to_dict()
    if experiment.run == "FactoredMCTS":
        raise ValueError(f"{where}: FactoredMCTS's model and replay are not PBT's to copy; use asha or median")
    out = {}
    for key, value in config.items():
        if key in ("seed", "env_config") or not (isinstance(value, dict) and set(value) == {"grid_search"}):
            continue
        out[key] = list(value["grid_search"])
    model_config = config.get("_model_config") or config.get("model_config") or {}
    varying = [k for k in NETWORK_KEYS if isinstance(model_config.get(k), dict)
               and set(model_config[k]) == {"grid_search"}]
    if varying:
        raise ValueError(f"{where} copies weights between trials, and model_config {varying[0]!r} varies over the "
                         f"grid: the trials' networks differ. Run one experiment per network, or use asha or median")
    if any(is_discover(model_config.get(k)) for k in ("graph", "value_graph")):
        raise ValueError(f"{where} copies weights between trials, and with graph: discover each trial finds its own "
                         f"graph, so their networks may differ: discover once (rllib graph discover --out) and give "
                         f"the file, or use asha or median")
    if not out:
        raise ValueError(f"{where} mutates the grid-searched config keys, and the grid searches none but the seed "
                         f"(give e.g. lr: {{grid_search: [0.0001, 0.001]}})")
    return out
