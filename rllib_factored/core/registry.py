"""One registry: this library's trainers, its factored model for each kind of algorithm, and the names RLlib and
Tune know them by. Everything that names a trainer, a module or a ModelCatalog model reads it from here.

An RLlib algorithm needs no entry: its config class says which factored model it takes (a ``DQNConfig``, and so
FastDQN, the Q model; any other, PPO, APPO, IMPALA, ..., the policy model). A trainer of this library's own is
one line in :data:`TRAINERS`. Classes are named by ``"module:Class"`` paths, as RLlib's own algorithm registry
and gymnasium's entry points do, so that naming one does not import every trainer.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass


@dataclass(frozen=True)
class FactoredModel:
    """The factored model of one kind of algorithm, on both API stacks."""

    kind: str  # the keys of FactoredModelConfig it reads: "PPO" (policy and critic) or "DQN" (Q)
    module: str  # the new stack's RLModule
    catalog_name: str  # the old stack's ModelCatalog name (model={"custom_model": ...})
    catalog_model: str  # the ModelV2 registered under it
    learner: str | None = None  # the new stack's learner the module needs, where RLlib's own is not enough


POLICY = FactoredModel("PPO", "rllib_factored.algorithms.rl_modules:FactoredPPOModule", "factored_policy",
                       "rllib_factored.algorithms.catalog_models:FactoredPolicyModel")
Q = FactoredModel("DQN", "rllib_factored.algorithms.rl_modules:FactoredDQNModule", "factored_q",
                  "rllib_factored.algorithms.catalog_models:FactoredQModel", learner="rllib_factored.algorithms.learners:FactoredDQNLearner")
MODELS = (POLICY, Q)


@dataclass(frozen=True)
class Trainer:
    """A trainer of this library's, registered with Tune under its name (``tune.Tuner("FactoredMCTS")``)."""

    trainable: str
    dict_config: str | None = None  # configured by a plain dict that this class checks, not an AlgorithmConfig


TRAINERS = {
    "FastDQN": Trainer("rllib_factored.algorithms.fast_dqn:FastDQN"),
    "FactoredMCTS": Trainer("rllib_factored.algorithms.factored_mcts:FactoredMCTS",
                            dict_config="rllib_factored.algorithms.factored_mcts:MCTSConfig"),
}


def load(target: str, where: str = "rl_module"):
    """The object a ``"package.module:Class"`` path names; a ValueError naming ``where`` if there is none."""
    module_name, _, attr = target.replace(":", ".").rpartition(".")
    try:
        return getattr(importlib.import_module(module_name), attr)
    except (ImportError, AttributeError, ValueError):
        raise ValueError(f"{where}: cannot import {target!r} (write 'package.module:Class')") from None


def algorithm_class(run: str):
    """The trainable for ``run:``, imported when asked (``Tuner("PPO")`` would import every algorithm RLlib has)."""
    if run in TRAINERS:
        return load(TRAINERS[run].trainable)
    from ray.rllib.algorithms.registry import ALGORITHMS

    if run not in ALGORITHMS:
        raise ValueError(f"Unknown 'run' {run!r}: RLlib's algorithms are {sorted(ALGORITHMS)}, "
                         f"this library's trainers {sorted(TRAINERS)}")
    return ALGORITHMS[run]()[0]


def dict_config_class(run: str):
    """The config class of a trainer configured by a plain dict (FactoredMCTS's MCTSConfig), or None."""
    trainer = TRAINERS.get(run)
    return load(trainer.dict_config) if trainer is not None and trainer.dict_config else None


#: The RLlib config classes whose algorithms take each factored model (subclasses included: FastDQN, APPO, BC).
TAKES = {Q: ("ray.rllib.algorithms.dqn:DQNConfig",),
         POLICY: ("ray.rllib.algorithms.ppo:PPOConfig", "ray.rllib.algorithms.impala:IMPALAConfig",
                  "ray.rllib.algorithms.marwil:MARWILConfig")}


def factored_model(config) -> FactoredModel:
    """The factored model an AlgorithmConfig takes, by its class (as the algorithm's own default module is
    chosen); a ValueError for an algorithm neither fits (SAC's module is a policy and two Q-functions)."""
    for model, classes in TAKES.items():
        if isinstance(config, tuple(load(c) for c in classes)):
            return model
    name = getattr(config.algo_class, "__name__", type(config).__name__)
    takes = ", ".join(c.rpartition(":")[2].removesuffix("Config") for m in MODELS for c in TAKES[m])
    raise ValueError(f"'rl_module: factored' has no module for {name!r}: the factored models are for {takes} "
                     f"and their subclasses")


def model_named(catalog_name: str | None) -> FactoredModel | None:
    """The factored model registered in ModelCatalog as ``catalog_name``, or None for any other."""
    return next((m for m in MODELS if m.catalog_name == catalog_name), None)


def module_model(module_class) -> FactoredModel | None:
    """The factored model whose RLModule this class is (or a subclass of), or, given a name as a Tune result
    stores it, is named as; None for any other module."""
    if module_class is None or isinstance(module_class, str):
        return next((m for m in MODELS if m.module.rpartition(":")[2] == module_class), None)
    if not isinstance(module_class, type):
        return None
    return next((m for m in MODELS if issubclass(module_class, load(m.module))), None)


def is_factored_module(module_class) -> bool:
    return module_model(module_class) is not None
