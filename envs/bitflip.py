"""BitFlip (paper §8.2, after Andrychowicz et al. 2017): flip bits until they match a target.

Observation: current bits ‖ target bits (floats in {0, 1}). Action: ``MultiDiscrete([2] * n)``, 1 = flip
bit i. Reward per bit: -1 for a flip, +2 more if the flipped bit now equals its target (so +1); the
per-bit terms are in ``info["reward_components"]``. Terminates when current == target, truncates after
3n steps; an episode never starts solved.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from rllib_factored.envs.base import FactoredEnv
from rllib_factored.graphs.graph import FactoredGraph, transition_graph


class BitFlipEnv(FactoredEnv, gym.Env):
    metadata = {"render_modes": ["ansi", "rgb_array"], "render_fps": 4}

    def __init__(self, n_bits: int = 4, render_mode: str | None = None):
        if int(n_bits) < 1:
            raise ValueError(f"BitFlip n_bits must be >= 1, got {n_bits!r}")
        self.n_bits = n = int(n_bits)
        self.max_steps = 3 * n
        self.render_mode = render_mode
        self.observation_space = spaces.Box(0.0, 1.0, (2 * n,), np.float32)
        self.action_space = spaces.MultiDiscrete([2] * n)
        self._bits = self._target = None
        self._t = 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self._bits = self.np_random.integers(0, 2, self.n_bits, dtype=np.int8)
        self._target = self._bits
        while np.array_equal(self._target, self._bits):
            self._target = self.np_random.integers(0, 2, self.n_bits, dtype=np.int8)
        self._t = 0
        return self._obs(), {}

    def step(self, action):
        flips = np.asarray(action, dtype=np.int8)
        self._bits = self._bits ^ flips
        rewards = np.where(flips == 1, np.where(self._bits == self._target, 1.0, -1.0), 0.0)
        self._t += 1
        terminated = bool(np.array_equal(self._bits, self._target))
        truncated = not terminated and self._t >= self.max_steps
        return self._obs(), float(rewards.sum()), terminated, truncated, {"reward_components": rewards}

    def render(self):
        if self.render_mode == "ansi":
            return "".join(map(str, self._bits)) + " -> " + "".join(map(str, self._target))
        if self.render_mode == "rgb_array":  # top row the bits (green where right, red where wrong), below the target
            cell = 16
            right = self._bits == self._target
            top = np.where(right[:, None], [60, 180, 75], [220, 50, 50]) * np.where(self._bits, 1.0, 0.45)[:, None]
            bottom = np.where(self._target[:, None] == 1, [235, 235, 235], [40, 40, 40])
            rows = np.stack([top, bottom]).astype(np.uint8)  # (2, n, 3)
            image = rows.repeat(cell, 0).repeat(cell, 1)
            image[:, ::cell] = image[::cell] = 0  # grid lines
            return np.ascontiguousarray(image)

    def _obs(self):
        return np.concatenate([self._bits, self._target]).astype(np.float32)

    # ---------------------------------------------------------------- factored graphs (appendix A.2)
    def _groups(self):
        n = self.n_bits
        return ({**{f"bit{i}": [i] for i in range(n)}, **{f"target{i}": [n + i] for i in range(n)}},
                {f"flip{i}": [i] for i in range(n)})

    def _policy_graph(self) -> FactoredGraph:
        obs, act = self._groups()
        n = range(self.n_bits)
        return FactoredGraph(obs, act, {f"flip{i}": [f"bit{i}", f"target{i}"] for i in n},
                             sharing={"flip": [f"flip{i}" for i in n]})

    def _transition_graph(self) -> FactoredGraph:
        obs, act = self._groups()
        n = range(self.n_bits)
        return transition_graph(
            obs, act,
            next_parents={**{f"bit{i}": [f"bit{i}", f"flip{i}"] for i in n}, **{f"target{i}": [f"target{i}"] for i in n}},
            reward_parents={f"reward{i}": [f"bit{i}", f"target{i}", f"flip{i}"] for i in n},
            done_parents=[*obs, *act],
            sharing={"next_bit": [f"next_bit{i}" for i in n], "next_target": [f"next_target{i}" for i in n],
                     "reward": [f"reward{i}" for i in n]})


def optimal_return(n_bits: int) -> float:
    """BitFlip's optimal return: the expected number of wrong bits of an episode's start (never all right)."""
    return n_bits / 2 / (1 - 2.0 ** -n_bits)
