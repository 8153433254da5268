"""A user's own env, as ``rllib graph --env lights_env:Lights-v0`` meets it: two lights, each toggled by its own
switch, paid for being on; it never terminates. Nothing in rllib_factored knows it or its graph."""

import gymnasium as gym
import numpy as np


class Lights(gym.Env):
    def __init__(self):
        self.observation_space = gym.spaces.Box(0, 1, (2,), np.float32)
        self.action_space = gym.spaces.MultiDiscrete([2, 2])

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        self.state = self.np_random.integers(0, 2, 2).astype(np.float32)
        return self.state.copy(), {}

    def step(self, action):
        self.state = np.abs(self.state - np.asarray(action, np.float32))
        return self.state.copy(), float(self.state.sum()), False, False, {"reward_components": self.state.copy()}


if "Lights-v0" not in gym.registry:
    gym.register("Lights-v0", entry_point="lights_env:Lights", max_episode_steps=50)


class DictLights(Lights):
    """The same lights, observed as a Dict: not a Box, which the graph tools log transitions over."""

    def __init__(self):
        super().__init__()
        self.observation_space = gym.spaces.Dict({"lights": gym.spaces.Box(0, 1, (2,), np.float32)})

    def reset(self, seed=None, options=None):
        obs, info = super().reset(seed=seed)
        return {"lights": obs}, info

    def step(self, action):
        obs, *rest = super().step(action)
        return {"lights": obs}, *rest


if "DictLights-v0" not in gym.registry:
    gym.register("DictLights-v0", entry_point="lights_env:DictLights", max_episode_steps=50)
