"""rllib-factored: factored graphs for deep RL on Ray RLlib.

Importing the package registers the paper's environments with gymnasium and RLlib (``rllib_factored.envs``),
the old stack's models with RLlib's ModelCatalog and this library's trainers with Tune by name (``FastDQN``,
``FactoredMCTS``: ``tune.Tuner("FactoredMCTS", ...)``, going on from a trial's newest whole checkpoint:
:mod:`rllib_factored.core.resumable`), as :mod:`rllib_factored.core.registry` lists them, in this
process and again after every ``ray.init()``.
"""

from ray.rllib.models import ModelCatalog
from ray.tune import register_trainable

from rllib_factored import envs
from rllib_factored.core import registry, upstream
from rllib_factored.graphs.graph import FactoredGraph, TransitionGraph, transition_graph, value_graph
from rllib_factored.models.nn import FactoredMLP
from rllib_factored.run import trial
from rllib_factored.run.wiring import with_factored_model


def register_with_ray() -> None:
    """Registers the env creators, the old-stack models and the trainers with RLlib and Tune."""
    envs.register_envs()
    for model in registry.MODELS:
        ModelCatalog.register_custom_model(model.catalog_name, registry.load(model.catalog_model))
    for name, trainer in registry.TRAINERS.items():
        register_trainable(name, trial.trainable(registry.load(trainer.trainable)))


register_with_ray()
upstream.on_every_ray_init(register_with_ray)

__all__ = ["FactoredGraph", "FactoredMLP", "TransitionGraph", "envs", "register_with_ray", "with_factored_model",
           "transition_graph", "value_graph"]
