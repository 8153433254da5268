"""The torch networks behind the RLlib models, shared by the new-stack RLModules and the old-stack ModelV2s.

- the policy: a FactoredMLP over the policy graph, with each action variable expanded to its distribution
  inputs (n logits for a categorical component; a mean and a log-std for a continuous one, laid out as
  RLlib's TorchDiagGaussian wants them: all means, then all log-stds);
- the critic: ``ordinary`` (one MLP on the whole observation), ``factored`` (one value per reward component,
  summed) or none;
- the Q-function: Q(s, a) = sum_k Q_k(s^k, a^k). Over a ``MultiDiscrete`` action it outputs each component's
  values side by side (``sum n_k`` of them; :class:`ComponentValues` takes greedy actions, maxima and the Q of
  a joint action from them in O(sum n_k)); with ``dense`` every Q_k sees the whole state, Q = sum_k Q_k(s, a^k):
  action branching (Tavakoli et al. 2018; DecQN), the factored Q without the graph's masking. Over the joint
  ``Discrete(prod n_k)`` action of a small space it outputs every joint action's value, and so does the
  ordinary-NN baseline (``dense``), as in the paper.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import torch
from torch import nn

from rllib_factored.envs.joint_action import ActionConstraint, JointActionCodec, value_layout, value_offsets
from rllib_factored.graphs.graph import FactoredGraph
from rllib_factored.models.model_config import FactoredModelConfig
from rllib_factored.models.nn import FactoredMLP


def observation_size(space: gym.Space) -> int:
    if not isinstance(space, gym.spaces.Box) or len(space.shape) != 1:
        raise ValueError(f"Factored models need a 1-D Box observation space, got {space}")
    return space.shape[0]


def action_layout(space: gym.Space) -> list[list[int]]:
    """For each action variable, the indices of its distribution inputs."""
    if isinstance(space, gym.spaces.Discrete):
        return [list(range(int(space.n)))]
    if isinstance(space, gym.spaces.MultiDiscrete) and space.nvec.ndim == 1:
        return value_layout(space.nvec)
    if isinstance(space, gym.spaces.Box) and len(space.shape) == 1:
        n = space.shape[0]
        return [[k, n + k] for k in range(n)]
    if _is_composite(space):  # RLlib's TorchMultiDistribution: the categorical inputs, then the Gaussian's
        discrete, real = space.spaces
        offset, n = int(np.sum(discrete.nvec)), real.shape[0]
        return value_layout(discrete.nvec) + [[offset + k, offset + n + k] for k in range(n)]
    if isinstance(space, gym.spaces.MultiBinary):
        raise ValueError(f"RLlib has no distribution for MultiBinary actions ({space}): "
                         f"expose MultiDiscrete([2] * {space.n}) instead")
    raise ValueError(f"Factored policies support Discrete, 1-D MultiDiscrete, 1-D Box and Tuple((MultiDiscrete, "
                     f"Box)) actions, got {space}")


def _is_composite(space: gym.Space) -> bool:
    """A discrete and a real part in one action, ``Tuple((MultiDiscrete, Box))`` (an RDDL domain with both)."""
    return (isinstance(space, gym.spaces.Tuple) and len(space.spaces) == 2
            and isinstance(space.spaces[0], gym.spaces.MultiDiscrete) and space.spaces[0].nvec.ndim == 1
            and isinstance(space.spaces[1], gym.spaces.Box) and len(space.spaces[1].shape) == 1)


def action_dist_cls(space: gym.Space):
    """RLlib's own distribution for the action space (the class RLlib's catalog would pick)."""
    from ray.rllib.core.distribution.torch.torch_distribution import (
        TorchCategorical,
        TorchDiagGaussian,
        TorchMultiCategorical,
    )

    action_layout(space)  # the same errors for unsupported spaces
    if _is_composite(space):  # one head per component, combined as RLlib combines a composite action's parts
        from ray.rllib.core.models.catalog import Catalog

        return Catalog._get_dist_cls_from_action_space(space, framework="torch")
    if isinstance(space, gym.spaces.Discrete):
        return TorchCategorical
    if isinstance(space, gym.spaces.MultiDiscrete):
        return TorchMultiCategorical.get_partial_dist_cls(space=space, input_lens=[int(n) for n in space.nvec])
    return TorchDiagGaussian


def policy_network(config: FactoredModelConfig, obs_space: gym.Space, action_space: gym.Space) -> FactoredMLP:
    layout = action_layout(action_space)
    spaces = "for the env's spaces" + (f" of policy {config.policy!r}" if config.policy else "")
    graph = config.policy_graph().check_sizes(observation_size(obs_space), len(layout), spaces)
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


#: The most joint actions a Q-function enumerates (its outputs, or the factored Q's combine matrix's rows).
MAX_JOINT_Q_VALUES = 2 ** 16


class FactoredQ(nn.Module):
    """Q values, ``(B, n_obs) -> (B, n_out)``. ``joint``: every joint action's value, ``n_out = prod n_k``, in
    :class:`~rllib_factored.envs.joint_action.JointActionCodec` order. Otherwise each component's values side by
    side, ``n_out = sum n_k``, for :class:`ComponentValues` (no joint action is ever enumerated)."""

    def __init__(self, config: FactoredModelConfig, obs_space: gym.Space, nvec: tuple[int, ...], joint: bool = True):
        super().__init__()
        n_obs = observation_size(obs_space)
        graph = config.policy_graph().check_sizes(n_obs, len(nvec), "for the env's spaces")
        codec = JointActionCodec(nvec, config.action_constraint if joint else None)
        n_joint = codec.size  # the valid joint actions only, under a constraint
        if joint and n_joint > MAX_JOINT_Q_VALUES:
            sizes = f"{nvec[0]}^{len(nvec)}" if len(set(nvec)) == 1 else " x ".join(map(str, nvec))
            raise ValueError(f"A Q value per joint action: {sizes} = {n_joint:,} joint actions, "
                             f"over the {MAX_JOINT_Q_VALUES:,} this builds"
                             + (". The ordinary NN cannot go this far; on the env's MultiDiscrete action (no "
                                "joint_action wrapper) the factored Q (dense: false) and the branching Q (dense: true) "
                                "can" if config.dense else
                                ": give the factored Q the env's MultiDiscrete action (no joint_action wrapper), "
                                "whose cost grows with the sum of the components' sizes"))
        if not joint:  # dense: action branching (one trunk over the whole state, a Q head per component)
            graph = graph.expand_outputs(value_layout(nvec))
            self.register_buffer("combine", None)
        elif config.dense:  # the paper's ordinary DQN: one Q value per joint action, from every input
            graph = FactoredGraph(graph.inputs, {"q": list(range(n_joint))}, {"q": list(graph.inputs)})
            self.register_buffer("combine", None)
        else:  # one Q value per value of each component, summed over the components of a joint action
            offsets = value_offsets(nvec)
            graph = graph.expand_outputs(value_layout(nvec))
            combine = torch.zeros(n_joint, int(offsets[-1]))
            combine.scatter_(1, torch.as_tensor(codec.table() + offsets[:-1]), 1.0)
            self.register_buffer("combine", combine, persistent=False)
        self.net = FactoredMLP(graph, config.fcnet_hiddens, config.mode, config.fcnet_activation)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        q = self.net(obs)
        return q if self.combine is None else q @ self.combine.t()


class ComponentValues(nn.Module):
    """Reads a factored Q's per-component values ``(B, sum n_k)`` without enumerating joint actions: with
    Q(s, a) = sum_k Q_k(s, a_k), the greedy joint action is each component's argmax, max_a Q(s, a) is the sum of
    the components' maxima, and the Q of a joint action is the sum of its components' values.

    Under an :class:`~rllib_factored.envs.joint_action.ActionConstraint` (at most m components off their
    defaults) the additive Q keeps the greedy exact: each component's gain is its best non-default value less its
    default's, and the greedy joint action moves the (at most m) components of the largest positive gains. The
    learner's max and double Q take the same greedy."""

    def __init__(self, nvec, constraint: ActionConstraint | None = None):
        super().__init__()
        nvec = [int(n) for n in nvec]
        width, offsets = max(nvec), value_offsets(nvec)
        # (K, max n_k) positions into the values with a -inf column appended, so components of any sizes line up
        index = np.full((len(nvec), width), offsets[-1])
        for k, n in enumerate(nvec):
            index[k, :n] = np.arange(offsets[k], offsets[k] + n)
        self.register_buffer("index", torch.as_tensor(index), persistent=False)
        self.register_buffer("nvec", torch.as_tensor(nvec), persistent=False)
        self.sizes = tuple(nvec)
        self.constraint = ActionConstraint.of(constraint)
        default = self.constraint.default if self.constraint is not None else [0] * len(nvec)
        self.register_buffer("default", torch.as_tensor(default, dtype=torch.long), persistent=False)

    def by_component(self, q: torch.Tensor) -> torch.Tensor:
        """``(B, K, max n_k)``, -inf where a component has fewer values."""
        padded = torch.cat([q, q.new_full((*q.shape[:-1], 1), float("-inf"))], -1)
        return padded[..., self.index]

    def greedy(self, q: torch.Tensor) -> torch.Tensor:
        values = self.by_component(q)
        if self.constraint is None:
            return values.argmax(-1)
        default = self.default.expand(values.shape[:-1])
        at_default = values.gather(-1, default.unsqueeze(-1)).squeeze(-1)
        others = values.scatter(-1, default.unsqueeze(-1), float("-inf"))
        best, choice = others.max(-1)
        gain = best - at_default
        top = gain.topk(self.constraint.max_nondefault, -1).indices
        move = torch.zeros_like(gain, dtype=torch.bool).scatter(-1, top, True) & (gain > 0)
        return torch.where(move, choice, default)

    def explore(self, greedy: torch.Tensor, rate: float, joint: bool = False) -> torch.Tensor:
        """Per-component epsilon-greedy at ``rate`` (``joint``: each row's whole action at once, a uniformly random
        joint action at ``rate``); under a constraint, where more than m components end off their defaults, a
        uniformly random m of them keep their values and the others return to the default."""
        random = (torch.rand(greedy.shape, device=greedy.device) * self.nvec).long()
        draws = torch.rand((*greedy.shape[:-1], 1) if joint else greedy.shape, device=greedy.device)
        action = torch.where(draws < rate, random, greedy)
        if self.constraint is None:
            return action
        off = action != self.default
        priority = torch.where(off, torch.rand(off.shape, device=off.device), torch.full_like(off, -1.0, dtype=torch.float))
        keep = torch.zeros_like(off).scatter(-1, priority.topk(self.constraint.max_nondefault, -1).indices, True)
        return torch.where(off & keep, action, self.default.expand_as(action))

    def of(self, q: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """Q(s, a) for joint actions given by their components ``(B, K)``."""
        return self.by_component(q).gather(-1, actions.long().unsqueeze(-1)).squeeze(-1).sum(-1)


def component_epsilon(epsilon: float, nvec) -> float:
    """The per-component exploration rate e for which per-component epsilon-greedy takes the greedy joint action
    as often as joint epsilon-greedy with ``epsilon`` does: prod_k (1 - e (1 - 1/n_k)) = 1 - epsilon (1 - 1/N),
    N = prod_k n_k (a random draw can land on the greedy value, in a component and in the joint). Closed form
    where the components are alike, else bisection; called on the acting path as the schedule moves."""
    if epsilon <= 0 or epsilon >= 1:
        return float(min(max(epsilon, 0.0), 1.0))
    log_n = np.log(np.asarray(nvec, float))
    target = np.log1p(-epsilon * -np.expm1(-log_n.sum()))
    if np.all(log_n == log_n[0]):  # (1 - e (1 - 1/n))^K = 1 - epsilon (1 - 1/N)
        return float(-np.expm1(target / len(log_n)) / -np.expm1(-log_n[0]))
    low, high = 0.0, 1.0
    for _ in range(60):
        mid = (low + high) / 2
        if np.log1p(-mid * -np.expm1(-log_n)).sum() > target:
            low = mid
        else:
            high = mid
    return (low + high) / 2
