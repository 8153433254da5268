"""The torch networks behind the RLlib models, shared by the new-stack RLModules and the old-stack ModelV2s.

- the policy: a FactoredMLP over the policy graph, with each action variable expanded to its distribution
  inputs (n logits for a categorical component; a mean and a log-std for a continuous one, laid out as
  RLlib's TorchDiagGaussian wants them: all means, then all log-stds);
- the critic: ``ordinary`` (one MLP on the whole observation), ``factored`` (one value per reward component,
  summed) or none;
- the Q-function: Q(s, a) = sum_k Q_k(s^k, a^k) over the joint ``Discrete(prod n_k)`` action, or, for the
  ordinary-NN baseline (``dense``), one MLP with a Q value per joint action, as in the paper.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import torch
from torch import nn

from rllib_factored.envs.joint_action import JointActionCodec
from rllib_factored.graph import FactoredGraph
from rllib_factored.model_config import FactoredModelConfig
from rllib_factored.nn import FactoredMLP


def observation_size(space: gym.Space) -> int:
    if not isinstance(space, gym.spaces.Box) or len(space.shape) != 1:
        raise ValueError(f"Factored models need a 1-D Box observation space, got {space}")
    return space.shape[0]


def action_layout(space: gym.Space) -> list[list[int]]:
    """For each action variable, the indices of its distribution inputs."""
    if isinstance(space, gym.spaces.Discrete):
        return [list(range(int(space.n)))]
    if isinstance(space, gym.spaces.MultiDiscrete) and space.nvec.ndim == 1:
        offsets = np.concatenate([[0], np.cumsum(space.nvec)])
        return [list(range(offsets[k], offsets[k + 1])) for k in range(len(space.nvec))]
    if isinstance(space, gym.spaces.Box) and len(space.shape) == 1:
        n = space.shape[0]
        return [[k, n + k] for k in range(n)]
    if isinstance(space, gym.spaces.MultiBinary):
        raise ValueError(f"RLlib has no distribution for MultiBinary actions ({space}): "
                         f"expose MultiDiscrete([2] * {space.n}) instead")
    raise ValueError(f"Factored policies support Discrete, 1-D MultiDiscrete and 1-D Box actions, got {space}")


def action_dist_cls(space: gym.Space):
    """RLlib's own distribution for the action space (the class RLlib's catalog would pick)."""
    from ray.rllib.core.distribution.torch.torch_distribution import (TorchCategorical, TorchDiagGaussian,
                                                                      TorchMultiCategorical)

    action_layout(space)  # the same errors for unsupported spaces
    if isinstance(space, gym.spaces.Discrete):
        return TorchCategorical
    if isinstance(space, gym.spaces.MultiDiscrete):
        return TorchMultiCategorical.get_partial_dist_cls(space=space, input_lens=[int(n) for n in space.nvec])
    return TorchDiagGaussian


def policy_network(config: FactoredModelConfig, obs_space: gym.Space, action_space: gym.Space) -> FactoredMLP:
    layout = action_layout(action_space)
    graph = config.policy_graph().check_sizes(observation_size(obs_space), len(layout), "for the env's spaces")
    return FactoredMLP(graph.expand_outputs(layout), config.fcnet_hiddens, config.mode, config.fcnet_activation)


class Critic(nn.Module):
    """V(s) = sum over the outputs of a FactoredMLP: one output for ``ordinary``, one per reward component for
    ``factored``."""

    def __init__(self, net: FactoredMLP):
        super().__init__()
        self.net = net

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.net(obs).sum(-1)


def critic_network(config: FactoredModelConfig, obs_space: gym.Space) -> Critic | None:
    if config.critic == "none":
        return None
    n = observation_size(obs_space)
    if config.critic == "ordinary":
        graph = FactoredGraph({"observation": list(range(n))}, {"value": [0]}, {"value": ["observation"]})
    else:
        graph = config.critic_graph()
        graph.check_sizes(n, graph.n_outputs, "for the observation space")
    hidden = config.critic_hiddens if config.critic_hiddens is not None else config.fcnet_hiddens
    return Critic(FactoredMLP(graph, hidden, config.mode, config.fcnet_activation))


class FactoredQ(nn.Module):
    """Q values of every joint action, ``(B, n_obs) -> (B, prod n_k)``, joint actions in
    :class:`~rllib_factored.envs.joint_action.JointActionCodec` order."""

    def __init__(self, config: FactoredModelConfig, obs_space: gym.Space, nvec: tuple[int, ...]):
        super().__init__()
        n_obs, n_joint = observation_size(obs_space), int(np.prod(nvec))
        graph = config.policy_graph().check_sizes(n_obs, len(nvec), "for the env's spaces")
        if config.dense:  # the paper's ordinary DQN: one Q value per joint action, from every input
            graph = FactoredGraph(graph.inputs, {"q": list(range(n_joint))}, {"q": list(graph.inputs)})
            self.register_buffer("combine", None)
        else:  # one Q value per value of each component, summed over the components of a joint action
            offsets = np.concatenate([[0], np.cumsum(nvec)])
            graph = graph.expand_outputs([list(range(offsets[k], offsets[k + 1])) for k in range(len(nvec))])
            combine = torch.zeros(n_joint, int(offsets[-1]))
            combine.scatter_(1, torch.as_tensor(JointActionCodec(nvec).table() + offsets[:-1]), 1.0)
            self.register_buffer("combine", combine, persistent=False)
        self.net = FactoredMLP(graph, config.fcnet_hiddens, config.mode, config.fcnet_activation)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        q = self.net(obs)
        return q if self.combine is None else q @ self.combine.t()
