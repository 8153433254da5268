"""The joint-action contract: one ``Discrete`` index for a ``MultiDiscrete(nvec)`` action, and the constraint
that limits how many components may leave their default value at once.

RLlib's DQN gathers one integer action per step and tree search expands one branch per joint action; the
factored structure still lives in the components. :class:`JointActionCodec` is the one place that says how a
joint index maps to components (C order, the first component most significant, the valid joint actions only
where an :class:`ActionConstraint` holds); the env wrapper, the factored Q's combine matrix and the tree search
all use it.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
from gymnasium import spaces


@dataclass(frozen=True)
class ActionConstraint:
    """At most ``max_nondefault`` components differ from their ``default`` value (RDDL's
    ``max-nondef-actions``: SysAdmin reboots one computer a step). An env states it as ``action_constraint``."""

    default: tuple[int, ...]
    max_nondefault: int

    def __post_init__(self):
        object.__setattr__(self, "default", tuple(int(d) for d in self.default))
        if not 0 <= int(self.max_nondefault) < len(self.default):
            raise ValueError(f"ActionConstraint max_nondefault must be in [0, {len(self.default)}) for "
                             f"{len(self.default)} components (at {len(self.default)} it constrains nothing), got "
                             f"{self.max_nondefault!r}")
        object.__setattr__(self, "max_nondefault", int(self.max_nondefault))

    def to_dict(self) -> dict:
        return {"default": list(self.default), "max_nondefault": self.max_nondefault}

    @classmethod
    def of(cls, value) -> "ActionConstraint | None":
        """From an ActionConstraint, its dict, or None."""
        if value is None or isinstance(value, cls):
            return value
        if not isinstance(value, dict) or set(value) != {"default", "max_nondefault"}:
            raise ValueError(f"an action constraint is a dict with 'default' and 'max_nondefault', got {value!r}")
        return cls(value["default"], value["max_nondefault"])

    def allows(self, action) -> bool:
        return int(np.sum(np.asarray(action) != np.asarray(self.default))) <= self.max_nondefault


class JointActionCodec:
    """Joint index <-> component actions, in C order (``np.ravel_multi_index``), the first component most
    significant; with a ``constraint``, the valid joint actions only, in the same order."""

    def __init__(self, nvec, constraint: ActionConstraint | None = None):
        self.nvec = tuple(int(n) for n in np.atleast_1d(nvec))
        if not self.nvec or any(n < 1 for n in self.nvec):
            raise ValueError(f"A joint action needs components of at least one value each, got {list(self.nvec)}")
        self.constraint = ActionConstraint.of(constraint)
        self._valid = None if self.constraint is None else _valid_joint_actions(self.nvec, self.constraint)
        self.size = int(np.prod(self.nvec, dtype=object)) if self._valid is None else len(self._valid)

    def decode(self, joint) -> np.ndarray:
        """Joint index (or array of them) -> component actions, ``(..., n_components)`` int64."""
        if self._valid is not None:
            return self._valid[np.asarray(joint, dtype=np.int64)]
        return np.stack(np.unravel_index(np.asarray(joint, dtype=np.int64), self.nvec), axis=-1).astype(np.int64)

    def encode(self, components):
        """Component actions ``(..., n_components)`` -> joint index (an int for one action)."""
        c = np.asarray(components, dtype=np.int64)
        joint = np.ravel_multi_index(tuple(np.moveaxis(c, -1, 0)), self.nvec)
        if self._valid is not None:
            full = np.ravel_multi_index(tuple(self._valid.T), self.nvec)  # ascending: C order is kept
            position = np.searchsorted(full, joint)
            if np.any(full[np.minimum(position, len(full) - 1)] != joint):
                raise ValueError(f"action {c.tolist()} breaks the constraint: at most "
                                 f"{self.constraint.max_nondefault} components off their defaults")
            joint = position
        return int(joint) if c.ndim == 1 else joint

    def table(self) -> np.ndarray:
        """Every joint action's components, ``(size, n_components)`` int64: row j is ``decode(j)``."""
        return self.decode(np.arange(self.size))


#: The most valid joint actions a constrained codec lists.
MAX_LISTED = 2 ** 20


def _valid_joint_actions(nvec, constraint: ActionConstraint) -> np.ndarray:
    """The joint actions with at most ``max_nondefault`` components off their defaults, in C order."""
    if len(constraint.default) != len(nvec):
        raise ValueError(f"the action constraint has {len(constraint.default)} defaults for {len(nvec)} components")
    count = [1] + [0] * constraint.max_nondefault  # count[r]: joint actions with r components off their defaults
    for n in nvec:
        count = [count[0]] + [count[r] + count[r - 1] * (n - 1) for r in range(1, len(count))]
    if sum(count) > MAX_LISTED:
        raise ValueError(f"{sum(count):,} valid joint actions (at most {constraint.max_nondefault} of {len(nvec)} "
                         f"components off their defaults), over the {MAX_LISTED:,} a joint action lists")
    rows = [list(constraint.default)]
    for r in range(1, constraint.max_nondefault + 1):
        for chosen in itertools.combinations(range(len(nvec)), r):
            others = [[v for v in range(nvec[k]) if v != constraint.default[k]] for k in chosen]
            for values in itertools.product(*others):
                row = list(constraint.default)
                for k, v in zip(chosen, values):
                    row[k] = v
                rows.append(row)
    table = np.array(rows, dtype=np.int64)
    return table[np.argsort(np.ravel_multi_index(tuple(table.T), nvec))]


def value_offsets(nvec) -> np.ndarray:
    """Where each component's values start when the components' values lie side by side (``sum n_k`` of them,
    as a MultiDiscrete action's logits and the factored Q's outputs do): ``[0, n_0, n_0 + n_1, ..., sum n_k]``."""
    return np.concatenate([[0], np.cumsum([int(n) for n in np.atleast_1d(nvec)])]).astype(np.int64)


def value_layout(nvec) -> list[list[int]]:
    """For each component, the positions of its values among the ``sum n_k`` side by side."""
    offsets = value_offsets(nvec)
    return [list(range(offsets[k], offsets[k + 1])) for k in range(len(offsets) - 1)]


class JointDiscreteAction(gym.ActionWrapper, gym.utils.RecordConstructorArgs):
    """A MultiDiscrete env with one ``Discrete(prod(nvec))`` action (the valid joint actions only, where the env
    has an ``action_constraint``); its graphs stay over the components."""

    def __init__(self, env: gym.Env):
        gym.utils.RecordConstructorArgs.__init__(self)
        super().__init__(env)
        if not isinstance(env.action_space, spaces.MultiDiscrete) or env.action_space.nvec.ndim != 1:
            raise ValueError(f"JointDiscreteAction needs a 1-D MultiDiscrete action space, got {env.action_space}")
        self.codec = JointActionCodec(env.action_space.nvec, getattr(env.unwrapped, "action_constraint", None))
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


def with_joint_action(entry_point: str, joint_action: bool = False, **kwargs) -> gym.Env:
    """The gymnasium entry point of this package's ids: the env ``entry_point`` names, in a JointDiscreteAction
    where ``joint_action`` is true, so that ``gym.make(id, joint_action=True)`` works as the env_config key does."""
    if not isinstance(joint_action, bool):
        raise ValueError(f"joint_action must be true or false, got {joint_action!r}")
    env = gym.envs.registration.load_env_creator(entry_point)(**kwargs)
    return JointDiscreteAction(env) if joint_action else env
