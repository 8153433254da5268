"""The same Factored NNs for RLlib's old API stack, registered in ModelCatalog when rllib_factored is imported
(under the names :mod:`rllib_factored.core.registry` gives them).

    config.api_stack(enable_rl_module_and_learner=False, enable_env_runner_and_connector_v2=False)
    rllib_factored.with_factored_model(config, mode="shared")                  # PPO: "factored_policy"
    rllib_factored.with_factored_model(FastDQNConfig()...training(hiddens=[], dueling=False))  # "factored_q"

``with_factored_model`` sets ``model={"custom_model": ..., "custom_model_config": {...}}``, graphs resolved;
``custom_model_config`` takes the keys of :mod:`rllib_factored.models.model_config`. Old-stack DQN puts its own
layers on top of a custom model unless ``hiddens=[]`` and ``dueling=False``; with those, ``factored_q``'s
output is the Q table. Use :class:`rllib_factored.algorithms.fast_dqn.FastDQN`, which also avoids RLlib 2.60's
old-stack DQN build crash (ray-project/ray#60491).
"""

from __future__ import annotations

import gymnasium as gym
import torch
from ray.rllib.models.torch.torch_modelv2 import TorchModelV2
from torch import nn

from rllib_factored.models.model_config import FactoredModelConfig
from rllib_factored.models.networks import FactoredQ, critic_network, policy_network


class FactoredPolicyModel(TorchModelV2, nn.Module):
    """Action-distribution inputs from the factored policy; ``value_function()`` from the chosen critic."""

    def __init__(self, obs_space, action_space, num_outputs, model_config, name, **kwargs):
        TorchModelV2.__init__(self, obs_space, action_space, num_outputs, model_config, name)
        nn.Module.__init__(self)
        config = FactoredModelConfig.from_model_config(model_config.get("custom_model_config"), "PPO")
        self.pi = policy_network(config, obs_space, action_space)
        if num_outputs != self.pi.n_outputs:
            raise ValueError(f"RLlib asks {name!r} for {num_outputs} outputs, but the factored policy for "
                             f"{action_space} gives {self.pi.n_outputs}")
        self.vf = critic_network(config, obs_space)
        self._obs = None

    def forward(self, input_dict, state, seq_lens):
        self._obs = input_dict["obs_flat"].float()
        return self.pi(self._obs), state

    def value_function(self) -> torch.Tensor:
        if self.vf is None:
            return torch.zeros(self._obs.shape[0], device=self._obs.device)
        return self.vf(self._obs)


class FactoredQModel(TorchModelV2, nn.Module):
    """The Q table of the joint action, Q(s, a) = sum_k Q_k(s^k, a^k), for old-stack DQN with hiddens=[]."""

    def __init__(self, obs_space, action_space, num_outputs, model_config, name, **kwargs):
        TorchModelV2.__init__(self, obs_space, action_space, num_outputs, model_config, name)
        nn.Module.__init__(self)
        if not isinstance(action_space, gym.spaces.Discrete):
            raise ValueError(f"DQN needs one Discrete action, got {action_space}: wrap the env with "
                             f"env_config={{'joint_action': True}}")
        if num_outputs != action_space.n:
            raise ValueError(f"DQN asks {name!r} for {num_outputs} outputs, not one Q value per action "
                             f"({action_space.n}): set config.training(hiddens=[], dueling=False)")
        config = FactoredModelConfig.from_model_config(model_config.get("custom_model_config"), "DQN")
        self.q = FactoredQ(config, obs_space, config.component_sizes(int(action_space.n)))

    def forward(self, input_dict, state, seq_lens):
        return self.q(input_dict["obs_flat"].float()), state

