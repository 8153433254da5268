"""One ``Discrete(prod(nvec))`` joint action in place of a ``MultiDiscrete(nvec)`` one, for DQN and MCTS.

RLlib's DQN gathers one integer action per step and tree search expands one branch per joint action; the
factored structure still lives in the components, so the wrapper keeps the env's graphs (over components)
and says how joint indices map to them: C order, the first component most significant.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces


class JointDiscreteAction(gym.ActionWrapper):
    def __init__(self, env: gym.Env):
        super().__init__(env)
        if not isinstance(env.action_space, spaces.MultiDiscrete) or env.action_space.nvec.ndim != 1:
            raise ValueError(f"JointDiscreteAction needs a 1-D MultiDiscrete action space, got {env.action_space}")
        self.nvec = tuple(int(n) for n in env.action_space.nvec)
        self.action_space = spaces.Discrete(int(np.prod(self.nvec)))

    def action(self, action) -> np.ndarray:
        """Joint index -> component actions."""
        return np.array(np.unravel_index(int(action), self.nvec), dtype=np.int64)

    def reverse_action(self, action) -> int:
        """Component actions -> joint index."""
        return int(np.ravel_multi_index(tuple(np.asarray(action, dtype=np.int64)), self.nvec))

    def factored_graph(self, kind: str = "policy"):
        """The wrapped env's graph: its action groups index the components of the joint action."""
        return self.env.unwrapped.factored_graph(kind)
