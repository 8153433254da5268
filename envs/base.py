"""What every factored env adds to a gymnasium env: ``factored_graph(kind)``."""

from __future__ import annotations

from rllib_factored.graph import FactoredGraph


class FactoredEnv:
    """Mixin: ``factored_graph(kind)`` returns the graph ``_<kind>_graph()`` builds, for the kinds listed.

    ``policy``      observation -> action components (PPO's policy, DQN's decomposed Q).
    ``transition``  observation ‖ action -> next observation ‖ reward components ‖ done (MCTS's model).
    """

    graph_kinds: tuple[str, ...] = ("policy", "transition")

    def factored_graph(self, kind: str = "policy") -> FactoredGraph:
        if kind not in self.graph_kinds:
            raise ValueError(f"{type(self).__name__} has no {kind!r} factored graph; "
                             f"its kinds are {list(self.graph_kinds)}")
        return getattr(self, f"_{kind}_graph")()
