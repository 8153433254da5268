"""rllib-factored: factored graphs for deep RL on Ray RLlib.

Importing the package registers the paper's environments with gymnasium and RLlib (``rllib_factored.envs``),
the old stack's models with RLlib's ModelCatalog (``rllib_factored.catalog_models``) and this library's
trainers with Tune by name (``FastDQN``, ``FactoredMCTS``: ``tune.Tuner("FactoredMCTS", ...)``), in this
process and again after every ``ray.init()``.
"""

from rllib_factored.graph import FactoredGraph, TransitionGraph, transition_graph, value_graph
from rllib_factored.nn import FactoredMLP
from rllib_factored import envs, upstream
from rllib_factored.catalog_models import register_models
from rllib_factored.model_config import with_factored_model

TRAINERS = {"FastDQN": "rllib_factored.fast_dqn:FastDQN", "FactoredMCTS": "rllib_factored.factored_mcts:FactoredMCTS"}


def register_with_ray() -> None:
    """Registers the env creators, the old-stack models and the trainers with RLlib and Tune."""
    import importlib

    from ray.tune import register_trainable

    envs.register_envs()
    register_models()
    for name, target in TRAINERS.items():
        module, _, attr = target.partition(":")
        register_trainable(name, getattr(importlib.import_module(module), attr))


register_with_ray()
upstream.on_every_ray_init(register_with_ray)

__all__ = ["FactoredGraph", "FactoredMLP", "TransitionGraph", "envs", "register_with_ray", "with_factored_model",
           "transition_graph", "value_graph"]
