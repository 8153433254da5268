"""UCT tree search (Kocsis & Szepesvári 2006) over a joint discrete action, with a model of the environment.

Selection is UCB1: Q(a) + c * sqrt(ln N / N(a)), untried actions first. A rollout's return is the discounted sum
of the model's rewards to the search depth or a predicted termination, plus, where ``leaf_steps`` is set, the
discounted rewards of that many uniformly random joint actions from the leaf (a value at the leaf, as UCT's random
default policy gives). A leaf's value is drawn once, as the child it starts from is, and kept for every later visit;
an expanded node's leaves are valued together, one batched model call a step for all its children, and a wave's
leaves likewise. :func:`search_drawn` draws both anew at every visit instead, for a model whose outcome is a draw.

The search asks its :class:`SearchModel` for as little as it uses, in as few calls as it can:

- **Waves.** While the root has untried actions, rollouts that try them pass only through fresh nodes, whose
  first action is a random untried one too: their paths do not depend on each other's returns, so they run
  together, one batched model call per level for the whole wave. Drawn at once, they are the same draws
  sequential UCT makes. Once every root action is tried, rollouts run one at a time, as UCB needs.
- **A child on demand.** A node first reached in a wave is expanded, every child in one call (a learned model
  predicts them block by block, :meth:`TransitionModel.children`) and kept for every later visit, only where the
  rollouts after the wave could come back to it once per child. Otherwise it is asked for the one child its path
  takes, in the wave's batch, and for each later child as a later path takes it: so where the wave is the whole
  search (Table 1's 200 rollouts over 8 cartpoles' 256 actions), or most of it (50 rollouts over GameOfLife-10's
  31), no node below the root predicts, or values past the leaf, children no rollout visits. A node first
  reached in a rollout of its own is expanded. The root is expanded at once. A model that costs per call, not per
  row (``SearchModel.per_call``: the ordinary NN), has a node asked child by child expanded when a rollout after
  the wave comes back to it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

#: model(obs (B, n_obs), actions (B, n_components)) -> next obs (B, n_obs), reward (B,), terminated (B,)
Model = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class SearchModel:
    """What the search asks of a model.

    ``expand(obs (n_obs,))``: every joint action's (next obs ``(A, n_obs)``, reward ``(A,)``, terminated ``(A,)``).
    ``step(obs (B, n_obs), joints (B,))``: one child each of B nodes, joint actions given by index.
    ``per_call``: the model costs about the same for a row as for a node's every child (one dense network on a
    CPU), so a node that a rollout comes back to after a wave asked it child by child is expanded then, and all
    its leaves valued, in one call a step: asked child by child, each later visit would cost the same calls again.
    Otherwise (a factored model, whose blocks run on each row; a simulator) such a node goes on child by child.
    Either way every child and leaf value is drawn once and kept, so the search is the same, in distribution.
    """

    expand: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]
    step: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]
    per_call: bool = False


def simulator(model: Model, joint_actions: np.ndarray) -> SearchModel:
    """A batched model of component actions (a simulator's ``simulate``, say) as the search asks it."""
    return SearchModel(expand=lambda obs: model(np.repeat(obs[None], len(joint_actions), 0), joint_actions),
                       step=lambda obs, joints: model(obs, joint_actions[joints]))


class Node:
    __slots__ = ("obs", "visits", "n", "w", "next_obs", "rewards", "dones", "known", "children", "leaf")

    def __init__(self, obs: np.ndarray, n_actions: int):
        self.obs, self.visits = obs, 0
        self.n, self.w = np.zeros(n_actions), np.zeros(n_actions)
        self.next_obs = self.rewards = self.dones = None  # every child's, once expanded
        self.known: dict[int, tuple] = {}  # (next obs, reward, terminated) of the children asked for before that
        self.children: dict[int, Node] = {}
        self.leaf: dict[int, float] = {}  # each action's value past the search depth, once drawn

    def outcome(self, action: int) -> tuple | None:
        if self.next_obs is not None:
            return self.next_obs[action], self.rewards[action], self.dones[action]
        return self.known.get(action)


def search(obs: np.ndarray, model: SearchModel, n_actions: int, rollouts: int, depth: int, gamma: float,
           ucb_constant: float, rng: np.random.Generator, leaf_steps: int = 0) -> tuple[int, Node]:
    """The joint action (an index among the ``n_actions``) to take from ``obs``: the root's most visited, then
    best valued; and the root."""
    root = Node(obs, n_actions)
    root.next_obs, root.rewards, root.dones = model.expand(obs)
    left = rollouts
    while left:
        wave = min(left, max(1, n_actions - root.visits))
        if wave == 1:
            paths = [_rollout(root, model, depth, ucb_constant, rng)]
        else:  # a fresh node whole only where the rollouts after the wave could try each of its children
            paths = _descend(root, _untried(root, wave, rng), model, depth, ucb_constant, rng,
                             whole=left - wave + 1 >= n_actions)
        leaves = _leaf_values(paths, model, n_actions, depth, leaf_steps, gamma, rng)
        for path, ret in zip(paths, leaves):
            _back_up([(node, action, node.outcome(action)[1]) for node, action in path], ret, gamma)
        left -= wave
    return _best(root, rng), root


def search_drawn(obs: np.ndarray, model: SearchModel, n_actions: int, rollouts: int, depth: int, gamma: float,
                 ucb_constant: float, rng: np.random.Generator, leaf_steps: int = 0) -> tuple[int, Node]:
    """:func:`search` for a model whose outcome is a draw (a stochastic simulator), each visit drawing its action's
    outcome and its leaf's value anew: a node stands for the actions that lead to it, not for one drawn state, and
    its values average over the draws (open-loop UCT). :func:`search` keeps each child's first draw instead, so that
    with a simulator every later visit ranks the action by that one draw. Rollouts run in the same waves, one
    batched ``step`` a level; no node is expanded whole."""
    root = Node(obs, n_actions)
    left = rollouts
    while left:
        wave = min(left, max(1, n_actions - root.visits))
        actions = _untried(root, wave, rng) if wave > 1 else [_ucb(root, ucb_constant, rng)]
        paths = [[] for _ in actions]  # (node, action, reward) per level
        nodes, states, live = [root] * wave, np.repeat(obs[None], wave, 0), list(range(wave))
        ends = []  # (path index, the next state past its leaf) of the paths that reached the depth
        for level in range(depth):
            next_obs, rewards, dones = model.step(states, np.array([actions[k] for k in live]))
            going = []
            for row, k in enumerate(live):
                paths[k].append((nodes[k], actions[k], float(rewards[row])))
                if dones[row]:
                    continue
                if level == depth - 1:
                    ends.append((k, next_obs[row]))
                    continue
                child = nodes[k].children.get(actions[k]) or nodes[k].children.setdefault(actions[k],
                                                                                          Node(None, n_actions))
                nodes[k], actions[k] = child, _ucb(child, ucb_constant, rng)
                going.append((k, next_obs[row]))
            live = [k for k, _ in going]
            if not live:
                break
            states = np.stack([state for _, state in going])
        values = np.zeros(wave)
        if leaf_steps and ends:
            value = _random_steps(model, np.stack([state for _, state in ends]), n_actions, leaf_steps, gamma, rng)
            values[[k for k, _ in ends]] = value
        for path, ret in zip(paths, values):
            _back_up(path, ret, gamma)
        left -= wave
    return _best(root, rng), root


def _back_up(path: list[tuple[Node, int, float]], ret: float, gamma: float) -> None:
    """A rollout's discounted return, from the value past its leaf ``ret``, into each (node, action, reward) of its
    path."""
    for node, action, reward in reversed(path):
        ret = reward + gamma * ret
        node.visits += 1
        node.n[action] += 1
        node.w[action] += ret


def _best(root: Node, rng: np.random.Generator) -> int:
    """The root's most visited action, ties broken by value, then at random."""
    return int(_random_argmax(np.where(root.n == root.n.max(), root.w / np.maximum(root.n, 1), -np.inf), rng))


def _random_steps(model: SearchModel, obs: np.ndarray, n_actions: int, steps: int, gamma: float, rng) -> np.ndarray:
    """The discounted rewards of ``steps`` uniformly random joint actions from each row of ``obs``, to a predicted
    termination: the value past a leaf."""
    value, live, discount = np.zeros(len(obs)), np.ones(len(obs), bool), 1.0
    for _ in range(steps):
        obs, rewards, dones = model.step(obs, rng.integers(n_actions, size=len(obs)))
        value += discount * np.where(live, rewards, 0.0)
        live &= ~np.asarray(dones, bool)
        discount *= gamma
    return value


def _leaf_values(paths: list[list], model: SearchModel, n_actions: int, depth: int, steps: int, gamma: float,
                 rng) -> np.ndarray:
    """Each path's value past its leaf: the discounted rewards of ``steps`` random joint actions from the leaf's
    next state, for the paths that reached the search depth without a predicted termination (0 for the others).
    A leaf not valued yet is valued now, with every other leaf of its node where the node is expanded."""
    values = np.zeros(len(paths))
    if not steps:
        return values
    ends = [(k, *path[-1]) for k, path in enumerate(paths) if len(path) == depth and not path[-1][0].outcome(
        path[-1][1])[2]]
    todo, seen = [], set()  # (node, action) pairs to value now, each once
    for _, node, action in ends:
        if action not in node.leaf:
            wanted = ([a for a in range(n_actions) if not node.dones[a] and a not in node.leaf]
                      if node.next_obs is not None else [action])
            todo += [(node, a) for a in wanted if (id(node), a) not in seen]
            seen.update((id(node), a) for a in wanted)
    if todo:
        value = _random_steps(model, np.stack([node.outcome(a)[0] for node, a in todo]), n_actions, steps, gamma, rng)
        for (node, a), v in zip(todo, value):
            node.leaf[a] = float(v)
    for k, node, action in ends:
        values[k] = node.leaf[action]
    return values


def _rollout(root: Node, model: SearchModel, depth: int, c: float, rng) -> list:
    """One rollout's path of (node, action), as sequential UCT makes it: each node expanded when first needed, or
    asked for its one child where a wave asked it so before."""
    node, path = root, []
    for level in range(depth):
        action = _ucb(node, c, rng)
        _ask(model, [(node, action)], whole=True)  # a no-op where known (_ask: when a node asked singly expands)
        path.append((node, action))
        next_obs, _, done = node.outcome(action)
        if done or level == depth - 1:
            break
        node = node.children.get(action) or node.children.setdefault(action, Node(next_obs, len(node.n)))
    return path


def _descend(root: Node, first: list[int], model: SearchModel, depth: int, c: float, rng,
             whole: bool) -> list[list]:
    """A wave: one path of (node, action) per first action, level by level, each level's missing children asked
    for in one call: all of each node first visited (``whole``), or the one child its path takes."""
    paths = [[(root, action)] for action in first]
    live = paths
    for level in range(depth):
        _ask(model, [path[-1] for path in live], whole)
        if level == depth - 1:
            break
        going = []
        for path in live:
            node, action = path[-1]
            next_obs, _, done = node.outcome(action)
            if not done:
                child = node.children.get(action) or node.children.setdefault(action, Node(next_obs, len(node.n)))
                path.append((child, _ucb(child, c, rng)))
                going.append(path)
        live = going
    return paths


def _ask(model: SearchModel, pairs: list[tuple[Node, int]], whole: bool) -> None:
    """Make each (node, action)'s outcome known: a node not asked before expanded (``whole``), or its one child
    asked, all of those in one step. A node once asked child by child goes on so, its known children kept, but for
    a model that costs per call (``SearchModel.per_call``), which expands it, keeping them."""
    ask = []
    for node, action in pairs:
        if node.next_obs is None and action not in node.known:
            if whole and (not node.known or model.per_call):
                expanded = model.expand(node.obs)
                if node.known:  # the children drawn before stay as drawn
                    expanded = tuple(np.array(v) for v in expanded)
                    for a, outcome in node.known.items():
                        for values, value in zip(expanded, outcome):
                            values[a] = value
                node.next_obs, node.rewards, node.dones = expanded
                node.known = {}
            else:
                ask.append((node, action))
    if ask:
        next_obs, rewards, dones = model.step(np.stack([node.obs for node, _ in ask]),
                                              np.array([action for _, action in ask]))
        for k, (node, action) in enumerate(ask):
            node.known[action] = (next_obs[k], rewards[k], dones[k])


def _untried(node: Node, k: int, rng: np.random.Generator) -> list[int]:
    """``k`` of the node's untried actions, in random order: the draws of ``k`` sequential untried-first picks."""
    untried = np.flatnonzero(node.n == 0)
    return [int(a) for a in untried[rng.permutation(len(untried))[:k]]]


def _ucb(node: Node, c: float, rng: np.random.Generator) -> int:
    if node.visits < len(node.n):  # an untried action is left (each visit tried one)
        return _random_pick(np.flatnonzero(node.n == 0), rng)
    return _random_argmax(node.w / node.n + c * np.sqrt(np.log(node.visits) / node.n), rng)


def _random_argmax(values: np.ndarray, rng: np.random.Generator) -> int:
    """argmax with ties broken at random (the actions of a node often tie under a short horizon)."""
    return _random_pick(np.flatnonzero(values == values.max()), rng)


def _random_pick(indices: np.ndarray, rng: np.random.Generator) -> int:
    return int(indices[rng.integers(len(indices))])  # uniform, as rng.choice, at a fraction of its cost
