"""What every factored env adds to a gymnasium env: ``factored_graph(kind)``."""

from __future__ import annotations

from rllib_factored.graphs.graph import FactoredGraph, value_graph


class FactoredEnv:
    """Mixin: ``factored_graph(kind)`` returns the graph ``_<kind>_graph()`` builds, for the kinds listed.

    ``policy``      observation -> action components (PPO's policy, DQN's decomposed Q).
    ``transition``  observation ‖ action -> next observation ‖ reward components ‖ done (MCTS's model).
    ``value``       observation -> one value per reward component (PPO's factored critic), derived from
                    ``transition`` by :func:`rllib_factored.graphs.graph.value_graph`.
    """

    graph_kinds: tuple[str, ...] = ("policy", "transition", "value")

    def factored_graph(self, kind: str = "policy") -> FactoredGraph:
        if kind not in self.graph_kinds:
            raise ValueError(f"{type(self).__name__} has no {kind!r} factored graph; "
                             f"its kinds are {list(self.graph_kinds)}")
        return getattr(self, f"_{kind}_graph")()

    def _value_graph(self) -> FactoredGraph:
        return value_graph(self._transition_graph())
