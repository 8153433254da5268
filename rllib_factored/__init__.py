"""rllib-factored: factored graphs for deep RL on Ray RLlib.

Importing the package registers the paper's environments with gymnasium and RLlib (``rllib_factored.envs``)
and the old stack's models with RLlib's ModelCatalog (``rllib_factored.catalog_models``).
"""

from rllib_factored.graph import FactoredGraph, transition_graph, value_graph
from rllib_factored.nn import FactoredMLP
from rllib_factored import envs  # noqa: E402  (registers the environments)
from rllib_factored.catalog_models import register_models

register_models()

__all__ = ["FactoredGraph", "FactoredMLP", "envs", "transition_graph", "value_graph"]
