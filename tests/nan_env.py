"""An env of the tests' own that emits a NaN (or any value) as its reward or observation at one step
(tests/test_faults.py), in a module of its own so that Ray's workers import it by name."""

import gymnasium as gym
import numpy as np


class NaNAt(gym.Env):
    """Rewards the action, observes 0.1 x the step; at step ``at`` puts ``value`` (NaN) into ``where``."""

    observation_space = gym.spaces.Box(-np.inf, np.inf, (3,), np.float32)
    action_space = gym.spaces.Discrete(2)

    def __init__(self, config):
        self.at, self.where, self.value = config["at"], config["where"], float(config.get("value", np.nan))

    def reset(self, *, seed=None, options=None):
        self.t = 0
        return np.zeros(3, np.float32), {}

    def step(self, action):
        self.t += 1
        obs, reward = np.full(3, 0.1 * self.t, np.float32), float(action)
        if self.t == self.at:
            obs[1] = self.value if self.where == "obs" else obs[1]
            reward = self.value if self.where == "reward" else reward
        return obs, reward, False, self.t >= 20, {}
