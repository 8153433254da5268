"""A learned environment model: a FactoredMLP over the env's transition graph (paper §5, Fig. 2b).

Input: observation ‖ action components. Output, in the :class:`~rllib_factored.graphs.graph.TransitionGraph`'s
layout: the next observation, the reward components, and a termination logit, or one per part of a termination
in parts (any or all of which end an episode, :meth:`TransitionModel.termination_logit`). A next-state group is learned as a
change from the current one where the graph has its identity edge ``next_g <- g``, and as a level where it does
not (:meth:`~rllib_factored.graphs.graph.TransitionGraph.carried`): a prediction then reads its graph parents only.
Inputs and targets are standardised per entry with statistics of the training data, which keeps every output's
parents as the graph says (a per-entry affine map mixes nothing). ``graph.dense()`` gives the ordinary-NN
baseline.

:meth:`TransitionModel.children` predicts every child of a search node at once, each block of the network
evaluated only at the distinct values of its own action parents among the joint actions (:meth:`expansion`,
made once): a block that reads one cartpole's push runs on 2 rows, not on all 256 joint actions. The dense
model is one block that reads every action, so it keeps its cost.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from rllib_factored.envs.access import env_graph
from rllib_factored.graphs.graph import TransitionGraph
from rllib_factored.models.nn import DEFAULT_MODE, BlockRows, FactoredMLP
from rllib_factored.models.transitions import Transitions


class TransitionModel(nn.Module):
    def __init__(self, graph: TransitionGraph, hidden_sizes=(100, 100), mode: str = DEFAULT_MODE):
        super().__init__()
        if not isinstance(graph, TransitionGraph):
            raise ValueError(f"A transition model needs a TransitionGraph (rllib_factored.graphs.graph.transition_graph), "
                             f"got {type(graph).__name__}")
        self.n_obs, self.n_values = graph.n_obs, graph.n_obs + graph.n_rewards  # the regressed outputs come first
        self.ends_when = graph.ends_when
        self.net = FactoredMLP(graph, hidden_sizes, mode=mode, activation="relu")
        self.register_buffer("carried", torch.as_tensor(graph.carried(), dtype=torch.float32), persistent=False)
        for name, size in (("in_mean", graph.n_inputs), ("in_std", graph.n_inputs),
                           ("out_mean", self.n_values), ("out_std", self.n_values)):
            self.register_buffer(name, torch.zeros(size) if "mean" in name else torch.ones(size))

    def set_normalisation(self, inputs: np.ndarray, targets: np.ndarray) -> None:
        """Per-entry mean and std of the inputs and of the (next obs ‖ reward) targets, as learned."""
        x = torch.as_tensor(inputs)
        self.in_mean.copy_(x.mean(0)), self.in_std.copy_(x.std(0).clamp_min(1e-3))
        mean, std = self.target_scale(inputs, targets)
        self.out_mean.copy_(mean), self.out_std.copy_(std)

    def target_scale(self, inputs, targets) -> tuple[torch.Tensor, torch.Tensor]:
        """Per-entry mean and std of the (next obs ‖ reward) targets of these transitions, as learned."""
        t = self._targets(torch.as_tensor(inputs), torch.as_tensor(targets))[:, :-1]
        return t.mean(0), t.std(0).clamp_min(1e-3)

    def forward(self, inputs: torch.Tensor) -> torch.Tensor:
        """Raw network outputs in normalised units: (next obs, as learned ‖ rewards) and the termination logits."""
        return self.net((inputs - self.in_mean) / self.in_std)

    def termination_logit(self, out: torch.Tensor) -> torch.Tensor:
        """The logit of "the episode ends" from raw outputs ``(N, n_out)``: the one termination output, or, for a
        termination in parts with logits l_k, the parts' noisy OR, P(end) = 1 - prod_k sigmoid(-l_k), whose logit is
        log(expm1(sum_k softplus(l_k))); or their product, P(end) = prod_k sigmoid(l_k), the same by De Morgan
        (not any part fails to end). Only the combination is observed: the parts train through it."""
        logits = out[:, self.n_values:]
        if logits.shape[1] == 1:
            return logits[:, 0]
        sign = 1.0 if self.ends_when == "any" else -1.0
        survive = F.softplus(sign * logits).sum(1).clamp_min(1e-6)  # any: -log P(no part ends)
        return sign * (survive + torch.log(-torch.expm1(-survive)))

    def loss(self, inputs: torch.Tensor, targets: torch.Tensor, scale=None) -> torch.Tensor:
        """MSE on the standardised next state (as learned) and rewards, plus BCE on termination.

        ``scale`` (a ``target_scale``, frozen) fixes the units of the MSE, so that losses compare across
        iterations and trials; by default they are the model's current normalisation (what it trains on).
        """
        out, t = self(inputs), self._targets(inputs, targets)
        values = out[:, :self.n_values]
        if scale is None:
            regression = F.mse_loss(values, (t[:, :-1] - self.out_mean) / self.out_std)
        else:
            mean, std = scale
            predicted = values * self.out_std + self.out_mean
            regression = F.mse_loss((predicted - mean) / std, (t[:, :-1] - mean) / std)
        return regression + F.binary_cross_entropy_with_logits(self.termination_logit(out), t[:, -1])

    @torch.no_grad()
    def predict(self, inputs: torch.Tensor):
        """(next obs, total reward, terminated) in env units."""
        next_obs, rewards, logit = self.predict_outputs(inputs)
        return next_obs, rewards.sum(1), logit > 0

    @torch.no_grad()
    def predict_outputs(self, inputs: torch.Tensor):
        """(next obs, reward components, termination logit) in env units: what to score a model by, in the same
        units whichever next-state groups its graph learns as changes."""
        return self._decode(inputs, self(inputs))

    def expansion(self, joint_actions: torch.Tensor) -> BlockRows:
        """Where each block must run to predict every child of a node: the joint actions ``(A, n_components)``
        with distinct values of the block's action parents (the observation is the same for all children)."""
        return self.net.block_rows(torch.cat([joint_actions.new_zeros(len(joint_actions), self.n_obs),
                                              joint_actions], 1))

    @torch.no_grad()
    def children(self, obs: torch.Tensor, joint_actions: torch.Tensor, plan: BlockRows):
        """:meth:`predict` for every joint action from ``obs`` ``(n_obs,)``, at the cost of the rows ``plan``
        (:meth:`expansion` of these joint actions) names: (next obs ``(A, n_obs)``, reward ``(A,)``,
        terminated ``(A,)``)."""
        inputs = torch.cat([obs.expand(len(joint_actions), -1), joint_actions], 1)
        next_obs, rewards, logit = self._decode(inputs, self.net.forward_at((inputs - self.in_mean) / self.in_std,
                                                                            plan))
        return next_obs, rewards.sum(1), logit > 0

    def _decode(self, inputs: torch.Tensor, out: torch.Tensor):
        values = out[:, :self.n_values] * self.out_std + self.out_mean
        return (inputs[:, :self.n_obs] * self.carried + values[:, :self.n_obs], values[:, self.n_obs:],
                self.termination_logit(out))

    def _targets(self, inputs: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
        learned = targets[:, :self.n_obs] - inputs[:, :self.n_obs] * self.carried
        return torch.cat([learned, targets[:, self.n_obs:]], dim=1)


def transition_row(obs, action, next_obs, info, terminated) -> tuple[np.ndarray, np.ndarray]:
    """One (model input, model target) pair in the transition graph's layout."""
    return (np.concatenate([obs, np.atleast_1d(action)]).astype(np.float32),
            np.concatenate([next_obs, info["reward_components"], [float(terminated)]]).astype(np.float32))


def random_transitions(env_id: str, n: int, seed: int, **env_kwargs):
    """``n`` random-action transitions of ``env_id``: (its transition graph, inputs, targets), in the layout of
    :class:`rllib_factored.models.transitions.Transitions`, which collects them."""
    data = Transitions.collect(env_id, n, env_kwargs, seed=seed)
    return env_graph(env_id, env_kwargs, "transition"), data.inputs, data.targets
