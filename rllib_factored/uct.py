"""UCT tree search (Kocsis & Szepesvári 2006) over a joint discrete action, with a model of the environment.

A node keeps its statistics as arrays over all joint actions; expanding a node asks the model for every child
at once (one call of ``expand``: a learned model predicts them block by block, :meth:`TransitionModel.children`;
:func:`expand_with` makes one of a batched simulator), so a search of R rollouts to depth D makes at most R * D
model calls whatever the number of joint actions. Selection is UCB1: Q(a) + c * sqrt(ln N / N(a)), untried actions first. A rollout's
return is the discounted sum of the model's rewards to the search depth or a predicted termination.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

#: model(obs (B, n_obs), actions (B, n_components)) -> next obs (B, n_obs), reward (B,), terminated (B,)
Model = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]
#: expand(obs (n_obs,)) -> every joint action's next obs (A, n_obs), reward (A,), terminated (A,)
Expand = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]


def expand_with(model: Model, joint_actions: np.ndarray) -> Expand:
    """A batched model (a simulator's ``simulate``, say) asked for every joint action of a node in one call."""
    return lambda obs: model(np.repeat(obs[None], len(joint_actions), 0), joint_actions)


class Node:
    __slots__ = ("obs", "visits", "n", "w", "next_obs", "rewards", "dones", "children")

    def __init__(self, obs: np.ndarray, n_actions: int):
        self.obs, self.visits = obs, 0
        self.n, self.w = np.zeros(n_actions), np.zeros(n_actions)
        self.next_obs = self.rewards = self.dones = None
        self.children: dict[int, Node] = {}


def search(obs: np.ndarray, expand: Expand, n_actions: int, rollouts: int, depth: int, gamma: float,
           ucb_constant: float, rng: np.random.Generator) -> tuple[int, Node]:
    """The joint action (an index among the ``n_actions``) to take from ``obs``: the root's most visited, then
    best valued; and the root."""
    root = Node(obs, n_actions)
    for _ in range(rollouts):
        node, path = root, []
        for level in range(depth):
            if node.next_obs is None:
                node.next_obs, node.rewards, node.dones = expand(node.obs)
            action = _ucb(node, ucb_constant, rng)
            path.append((node, action))
            if node.dones[action] or level == depth - 1:
                break
            node = node.children.get(action) or node.children.setdefault(
                action, Node(node.next_obs[action], n_actions))
        ret = 0.0
        for parent, action in reversed(path):
            ret = parent.rewards[action] + gamma * ret
            parent.visits += 1
            parent.n[action] += 1
            parent.w[action] += ret
    return int(_random_argmax(np.where(root.n == root.n.max(), root.w / np.maximum(root.n, 1), -np.inf), rng)), root


def _ucb(node: Node, c: float, rng: np.random.Generator) -> int:
    if node.visits < len(node.n):  # an untried action is left (each visit tried one)
        return _random_pick(np.flatnonzero(node.n == 0), rng)
    return _random_argmax(node.w / node.n + c * np.sqrt(np.log(node.visits) / node.n), rng)


def _random_argmax(values: np.ndarray, rng: np.random.Generator) -> int:
    """argmax with ties broken at random (the actions of a node often tie under a short horizon)."""
    return _random_pick(np.flatnonzero(values == values.max()), rng)


def _random_pick(indices: np.ndarray, rng: np.random.Generator) -> int:
    return int(indices[rng.integers(len(indices))])  # uniform, as rng.choice, at a fraction of its cost
