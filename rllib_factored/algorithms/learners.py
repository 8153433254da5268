"""The DQN learner for a factored Q over a MultiDiscrete action: RLlib's loss on the summed Q.

RLlib's ``DQNTorchLearner`` picks Q(s, a) out of one value per joint action. With Q(s, a) = sum_k Q_k(s, a_k)
over a MultiDiscrete action there are only the components' values; this learner forms the paper's update (1)
from them, in O(sum n_k): Q(s, a) is the sum of the chosen components' values, and the target's
max_a' Q(s', a') is the sum of each component's maximum (double Q: each component's argmax under the online
net, scored by the target net). It hands both to RLlib's own loss as a one-action Q, so the Huber/MSE choice,
importance weights, loss masks, TD errors for the priorities and metrics are RLlib's. Any other module, and a
factored Q over a joint ``Discrete`` action, go to RLlib's loss unchanged. The optimizer step is RLlib's, with
one finiteness test of all the gradients instead of two per tensor (:func:`upstream.apply_finite_gradients`).
"""

from __future__ import annotations

import torch
from ray.rllib.algorithms.dqn.dqn_learner import QF_NEXT_PREDS, QF_PREDS, QF_TARGET_NEXT_PREDS
from ray.rllib.algorithms.dqn.torch.dqn_torch_learner import DQNTorchLearner
from ray.rllib.core.columns import Columns

from rllib_factored.core import upstream


class FactoredDQNLearner(DQNTorchLearner):
    def compute_loss_for_module(self, *, module_id, config, batch, fwd_out):
        values = getattr(self.module[module_id].unwrapped(), "action_values", None)
        if values is None:
            return super().compute_loss_for_module(module_id=module_id, config=config, batch=batch, fwd_out=fwd_out)
        chooser = fwd_out[QF_NEXT_PREDS] if config.double_q else fwd_out[QF_TARGET_NEXT_PREDS]
        q = values.of(fwd_out[QF_PREDS], batch[Columns.ACTIONS]).unsqueeze(-1)
        q_next = values.of(fwd_out[QF_TARGET_NEXT_PREDS], values.greedy(chooser.detach())).unsqueeze(-1)
        one_action = {QF_PREDS: q, QF_TARGET_NEXT_PREDS: q_next, QF_NEXT_PREDS: torch.zeros_like(q_next)}
        batch = {**batch, Columns.ACTIONS: torch.zeros(q.shape[0], dtype=torch.long, device=q.device)}
        return super().compute_loss_for_module(module_id=module_id, config=config, batch=batch, fwd_out=one_action)

    def apply_gradients(self, gradients_dict) -> None:
        if not upstream.apply_finite_gradients(self, gradients_dict):
            super().apply_gradients(gradients_dict)
