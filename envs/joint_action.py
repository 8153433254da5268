"""The joint-action contract: one ``Discrete(prod(nvec))`` index for a ``MultiDiscrete(nvec)`` action.

RLlib's DQN gathers one integer action per step and tree search expands one branch per joint action; the
factored structure still lives in the components. :class:`JointActionCodec` is the one place that says how a
joint index maps to components (C order, the first component most significant); the env wrapper, the
factored Q's combine matrix and the tree search all use it.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces


class JointActionCodec:
    """Joint index <-> component actions, in C order (``np.ravel_multi_index``), the first component most
    significant."""

    def __init__(self, nvec):
        self.nvec = tuple(int(n) for n in np.atleast_1d(nvec))
        if not self.nvec or any(n < 1 for n in self.nvec):
            raise ValueError(f"A joint action needs components of at least one value each, got {list(self.nvec)}")
        self.size = int(np.prod(self.nvec, dtype=object))  # exact, also past 2**63

    def decode(self, joint) -> np.ndarray:
        """Joint index (or array of them) -> component actions, ``(..., n_components)`` int64."""
        return np.stack(np.unravel_index(np.asarray(joint, dtype=np.int64), self.nvec), axis=-1).astype(np.int64)

    def encode(self, components):
        """Component actions ``(..., n_components)`` -> joint index (an int for one action)."""
        c = np.asarray(components, dtype=np.int64)
        joint = np.ravel_multi_index(tuple(np.moveaxis(c, -1, 0)), self.nvec)
        return int(joint) if c.ndim == 1 else joint

    def table(self) -> np.ndarray:
        """Every joint action's components, ``(size, n_components)`` int64: row j is ``decode(j)``."""
        return self.decode(np.arange(self.size))


def value_offsets(nvec) -> np.ndarray:
    """Where each component's values start when the components' values lie side by side (``sum n_k`` of them,
    as a MultiDiscrete action's logits and the factored Q's outputs do): ``[0, n_0, n_0 + n_1, ..., sum n_k]``."""
    return np.concatenate([[0], np.cumsum([int(n) for n in np.atleast_1d(nvec)])]).astype(np.int64)


def value_layout(nvec) -> list[list[int]]:
    """For each component, the positions of its values among the ``sum n_k`` side by side."""
    offsets = value_offsets(nvec)
    return [list(range(offsets[k], offsets[k + 1])) for k in range(len(offsets) - 1)]


class JointDiscreteAction(gym.ActionWrapper):
    """A MultiDiscrete env with one ``Discrete(prod(nvec))`` action; its graphs stay over the components."""

    def __init__(self, env: gym.Env):
        super().__init__(env)
        if not isinstance(env.action_space, spaces.MultiDiscrete) or env.action_space.nvec.ndim != 1:
            raise ValueError(f"JointDiscreteAction needs a 1-D MultiDiscrete action space, got {env.action_space}")
        self.codec = JointActionCodec(env.action_space.nvec)
        self.nvec = self.codec.nvec
        self.action_space = spaces.Discrete(self.codec.size)

    def action(self, action) -> np.ndarray:
        """Joint index -> component actions."""
        return self.codec.decode(int(action))

    def reverse_action(self, action) -> int:
        """Component actions -> joint index."""
        return self.codec.encode(action)

    def factored_graph(self, kind: str = "policy"):
        """The wrapped env's graph: its action groups index the components of the joint action."""
        return self.env.unwrapped.factored_graph(kind)
