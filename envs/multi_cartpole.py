"""Multi-CartPole (paper §8.1): d independent copies of gymnasium's CartPole-v1, stepped together in numpy.

Observation: the d cartpole states (x, x_dot, theta, theta_dot) side by side; action ``MultiDiscrete([2]*d)``
(0 push left, 1 push right). Each cartpole earns 1/d on every step it starts upright, CartPole-v1's own rule
(including the step on which it falls), so with d = 1 this *is* CartPole-v1. A fallen cartpole freezes where
it fell and earns 0; the episode terminates when all have fallen. The per-cartpole terms are in
``info["reward_components"]``. Episode length is the registry's ``max_episode_steps`` (200 by default; the
paper also uses 1000).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.envs.classic_control.cartpole import CartPoleEnv

from rllib_factored.envs.base import FactoredEnv
from rllib_factored.graphs.graph import FactoredGraph, transition_graph

_PHYSICS = ("gravity", "masscart", "masspole", "total_mass", "length", "polemass_length", "force_mag", "tau",
            "kinematics_integrator", "theta_threshold_radians", "x_threshold")


class MultiCartPoleEnv(FactoredEnv, gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(self, num_cartpoles: int = 2, render_mode: str | None = None):
        if int(num_cartpoles) < 1:
            raise ValueError(f"MultiCartPole num_cartpoles must be >= 1, got {num_cartpoles!r}")
        self.num_cartpoles = d = int(num_cartpoles)
        reference = CartPoleEnv()  # the constants and thresholds are CartPole-v1's own
        for name in _PHYSICS:
            setattr(self, name, getattr(reference, name))
        self.observation_space = spaces.Box(np.tile(reference.observation_space.low, d),
                                            np.tile(reference.observation_space.high, d), dtype=np.float32)
        self.action_space = spaces.MultiDiscrete([2] * d)
        self.render_mode = render_mode
        self._forces = np.array([-self.force_mag, self.force_mag])
        self._limits = np.array([[self.x_threshold], [self.theta_threshold_radians]])
        self.state = None  # (4, d) float64: CartPole's state, one column per cartpole
        self._painter = None  # a CartPole-v1 that draws each cartpole, made on the first render
        self.upright = None  # (d,) bool

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.state = self.np_random.uniform(-0.05, 0.05, size=(self.num_cartpoles, 4)).T.copy()
        self.upright = np.ones(self.num_cartpoles, dtype=bool)
        return self._obs(), {}

    def step(self, action):
        upright = np.count_nonzero(self.upright)  # reductions cost ~1 us here: count, don't .all()/.sum()
        rewards = self.upright / self.num_cartpoles
        moved = self._dynamics(self.state, action)
        if upright < self.num_cartpoles:  # a fallen cartpole stays where it fell
            moved[:, ~self.upright] = self.state[:, ~self.upright]
        self.state = moved
        self.upright = self.upright & self._within(moved)
        terminated = not np.count_nonzero(self.upright)
        return self._obs(), upright / self.num_cartpoles, terminated, False, {"reward_components": rewards}

    def _dynamics(self, state: np.ndarray, action) -> np.ndarray:
        """CartPole-v1's arithmetic, term for term, on rows (x, x_dot, theta, theta_dot) of any number of columns."""
        x, x_dot, theta, theta_dot = state
        force = self._forces[np.asarray(action)]
        costheta, sintheta = np.cos(theta), np.sin(theta)
        temp = (force + self.polemass_length * (theta_dot * theta_dot) * sintheta) / self.total_mass
        thetaacc = (self.gravity * sintheta - costheta * temp) / (
            self.length * (4.0 / 3.0 - self.masspole * (costheta * costheta) / self.total_mass))
        xacc = temp - self.polemass_length * thetaacc * costheta / self.total_mass
        if self.kinematics_integrator == "euler":
            return state + self.tau * np.array((x_dot, xacc, theta_dot, thetaacc))
        v = state[1::2] + self.tau * np.array((xacc, thetaacc))
        return np.array((x + self.tau * v[0], v[0], theta + self.tau * v[1], v[1]))

    def _within(self, state: np.ndarray) -> np.ndarray:
        within = np.abs(state[::2]) <= self._limits
        return within[0] & within[1]

    def _obs(self):
        return self.state.T.astype(np.float32, order="C").ravel()

    def render(self):
        """The cartpoles side by side (four to a row), each drawn by gymnasium's own CartPole renderer."""
        if self.render_mode != "rgb_array":
            return None
        if self._painter is None:
            from gymnasium.envs.classic_control.cartpole import CartPoleEnv

            self._painter = CartPoleEnv(render_mode="rgb_array")
            self._painter.screen_width, self._painter.screen_height = 300, 200
        frames = []
        for k in range(self.num_cartpoles):
            self._painter.state = self.state[:, k]
            frames.append(self._painter.render())
        columns = min(4, self.num_cartpoles)
        frames += [np.full_like(frames[0], 255)] * (-len(frames) % columns)
        return np.concatenate([np.concatenate(frames[i:i + columns], 1) for i in range(0, len(frames), columns)], 0)

    def close(self):
        if self._painter is not None:
            self._painter.close()
            self._painter = None

    def simulate(self, obs: np.ndarray, actions: np.ndarray):
        """The true dynamics as a batched model (``rllib_factored.algorithms.uct.Model``): B observations and component
        actions -> next observations, rewards, terminations, by this env's own rules. A cartpole counts as
        fallen when its observation is past the thresholds."""
        b, d = len(obs), self.num_cartpoles
        state = obs.reshape(b * d, 4).T.astype(np.float64)
        upright = self._within(state)
        moved = self._dynamics(state, np.asarray(actions).reshape(b * d).astype(np.int64))
        moved[:, ~upright] = state[:, ~upright]
        still = (upright & self._within(moved)).reshape(b, d)
        rewards = upright.reshape(b, d).sum(1) / d
        return moved.T.astype(np.float32).reshape(b, -1), rewards, ~still.any(1)

    # ---------------------------------------------------------------- factored graphs (appendix A.1)
    def _groups(self):
        d = range(self.num_cartpoles)
        return {f"cart{k}": list(range(4 * k, 4 * k + 4)) for k in d}, {f"push{k}": [k] for k in d}

    def _policy_graph(self) -> FactoredGraph:
        obs, act = self._groups()
        d = range(self.num_cartpoles)
        return FactoredGraph(obs, act, {f"push{k}": [f"cart{k}"] for k in d},
                             sharing={"push": [f"push{k}" for k in d]})

    def _transition_graph(self) -> FactoredGraph:
        obs, act = self._groups()
        d = range(self.num_cartpoles)
        # the episode ends when every cartpole is down (a termination in parts, one a cartpole, all of them); a
        # fallen one stays where it fell, past a threshold, so whether cartpole k is down after a step reads cartpole
        # k and push k, as its next state does: the two are one block (one sharing class)
        down = {f"down{k}": [f"cart{k}", f"push{k}"] for k in d} if len(d) > 1 else {}
        return transition_graph(obs, act,
                                next_parents={f"cart{k}": [f"cart{k}", f"push{k}"] for k in d},
                                reward_parents={f"reward{k}": [f"cart{k}"] for k in d},
                                done_parents=down or ["cart0", "push0"], ends_when="all",
                                sharing={"next_cart": [f"next_cart{k}" for k in d] + list(down),
                                         "reward": [f"reward{k}" for k in d]})
