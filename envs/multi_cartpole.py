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
from rllib_factored.graph import FactoredGraph, transition_graph

_PHYSICS = ("gravity", "masscart", "masspole", "total_mass", "length", "polemass_length", "force_mag", "tau",
            "kinematics_integrator", "theta_threshold_radians", "x_threshold")


class MultiCartPoleEnv(FactoredEnv, gym.Env):
    metadata = {"render_modes": []}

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
        self.state = None  # (d, 4) float64, like CartPole's
        self.upright = None  # (d,) bool

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.state = self.np_random.uniform(-0.05, 0.05, size=(self.num_cartpoles, 4))
        self.upright = np.ones(self.num_cartpoles, dtype=bool)
        return self.state.astype(np.float32).ravel(), {}

    def step(self, action):
        action = np.asarray(action)
        x, x_dot, theta, theta_dot = self.state.T
        force = np.where(action == 1, self.force_mag, -self.force_mag)
        costheta, sintheta = np.cos(theta), np.sin(theta)
        temp = (force + self.polemass_length * np.square(theta_dot) * sintheta) / self.total_mass
        thetaacc = (self.gravity * sintheta - costheta * temp) / (
            self.length * (4.0 / 3.0 - self.masspole * np.square(costheta) / self.total_mass))
        xacc = temp - self.polemass_length * thetaacc * costheta / self.total_mass
        if self.kinematics_integrator == "euler":
            x, x_dot = x + self.tau * x_dot, x_dot + self.tau * xacc
            theta, theta_dot = theta + self.tau * theta_dot, theta_dot + self.tau * thetaacc
        else:
            x_dot = x_dot + self.tau * xacc
            x = x + self.tau * x_dot
            theta_dot = theta_dot + self.tau * thetaacc
            theta = theta + self.tau * theta_dot
        moved = np.stack([x, x_dot, theta, theta_dot], axis=1)
        rewards = np.where(self.upright, 1.0 / self.num_cartpoles, 0.0)
        self.state = np.where(self.upright[:, None], moved, self.state)  # a fallen cartpole stays where it fell
        self.upright &= ~((np.abs(self.state[:, 0]) > self.x_threshold)
                          | (np.abs(self.state[:, 2]) > self.theta_threshold_radians))
        terminated = not self.upright.any()
        return (self.state.astype(np.float32).ravel(), float(rewards.sum()), terminated, False,
                {"reward_components": rewards})

    # ---------------------------------------------------------------- factored graphs (appendix A.1)
    def _groups(self):
        d = range(self.num_cartpoles)
        return {f"cart{k}": list(range(4 * k, 4 * k + 4)) for k in d}, {f"push{k}": [k] for k in d}

    def _policy_graph(self) -> FactoredGraph:
        obs, act = self._groups()
        return FactoredGraph(obs, act, {f"push{k}": [f"cart{k}"] for k in range(self.num_cartpoles)})

    def _transition_graph(self) -> FactoredGraph:
        obs, act = self._groups()
        d = range(self.num_cartpoles)
        return transition_graph(obs, act,
                                next_parents={f"cart{k}": [f"cart{k}", f"push{k}"] for k in d},
                                reward_parents={f"reward{k}": [f"cart{k}"] for k in d},
                                done_parents=[*obs, *act])
