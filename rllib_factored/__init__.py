"""rllib-factored: factored graphs for deep RL on Ray RLlib.

Importing the package registers the paper's environments with gymnasium and RLlib (``rllib_factored.envs``)
and the old stack's models with RLlib's ModelCatalog (``rllib_factored.catalog_models``).
"""

from rllib_factored.graph import FactoredGraph, transition_graph, value_graph
from rllib_factored.nn import FactoredMLP
import ray._private.worker

from rllib_factored import envs
from rllib_factored.catalog_models import register_models


def register_with_ray() -> None:
    """Registers the env creators and old-stack models with RLlib (Tune's registry)."""
    envs.register_envs()
    register_models()


register_with_ray()
# Tune's registry lives in the Ray session it was flushed to: register again in every later ray.init(), as Tune
# itself does for values registered before ray.init().
ray._private.worker._post_init_hooks.append(register_with_ray)

__all__ = ["FactoredGraph", "FactoredMLP", "envs", "register_with_ray", "transition_graph", "value_graph"]
