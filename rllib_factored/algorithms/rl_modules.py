"""RLlib new-API-stack RLModules whose networks are Factored NNs (model_config keys: rllib_factored.models.model_config).

    config = PPOConfig().environment("rllib_factored/MultiCartPole-v0", env_config={"num_cartpoles": 4})
    rllib_factored.with_factored_model(config, mode="shared", fcnet_hiddens=[64, 64],
                                       dense=tune.grid_search([False, True]))

``with_factored_model`` resolves the env's graphs into model_config on the driver, so a module needs no env to
build or to restore. ``dense: true`` is the ordinary-NN baseline through the same module.
"""

from __future__ import annotations

from typing import Any

import torch
from ray.rllib.algorithms.dqn.default_dqn_rl_module import QF_PREDS
from ray.rllib.algorithms.dqn.torch.default_dqn_torch_rl_module import DefaultDQNTorchRLModule
from ray.rllib.core.columns import Columns
from ray.rllib.core.learner.utils import make_target_network
from ray.rllib.core.rl_module.apis import InferenceOnlyAPI, ValueFunctionAPI
from ray.rllib.core.rl_module.torch import TorchRLModule
from ray.rllib.utils.schedules.scheduler import Scheduler
from ray.rllib.utils.torch_utils import convert_to_torch_tensor

from rllib_factored.models.model_config import FactoredModelConfig
from rllib_factored.models.networks import (
    ComponentValues,
    FactoredQ,
    action_dist_cls,
    component_epsilon,
    critic_network,
    policy_network,
)


class _MatchingState:
    """A state that does not fit the module is an error, not a partial load into random weights.

    RLlib's ``TorchRLModule.set_state`` loads with ``strict=False`` (an inference-only module receives the
    learner's full state) and complains about missing keys only for inference-only modules. Here every key the
    module has must be in the state, but for one case RLlib makes itself: an inference-only state (the learner's
    weights without its critic or target network, which is what an env runner is sent) into a full module, which a
    user's ``MultiRLModuleSpec`` gives every env runner; the state then holds none of those attributes and the
    module does not use them there. The only extra keys allowed are the non-inference attributes that this module
    does not hold.
    """

    def set_state(self, state) -> None:
        missing, unexpected = self.load_state_dict(convert_to_torch_tensor(state), strict=False)
        non_inference = set(self.get_non_inference_attributes())
        if missing and all(k.split(".")[0] in non_inference for k in missing) and \
                not any(k.split(".")[0] in non_inference for k in state):
            missing = []  # an inference-only state: RLlib's own, to an env runner's full module
        extra = [k for k in unexpected if k.split(".")[0] not in non_inference]
        if missing or extra:
            raise ValueError(f"{type(self).__name__}: the state does not fit this module (another mode, graph or "
                             f"network?): missing {sorted(missing)[:6]}, unexpected {sorted(extra)[:6]}")


class _NoIdleModeSwitches:
    """A switch to the train/eval mode the module is already in returns at once; an inference-only module (an
    env runner's copy, never trained) is built in eval mode.

    No layer of these networks acts differently in training and in evaluation (no dropout, no batch norm), yet
    RLlib's ``TorchRLModule`` calls ``train()`` before every ``forward_train`` and ``eval()`` then ``train()``
    around every ``forward_exploration``: each a walk over every submodule, about 0.45 ms an env step of
    FastDQN on CPU, more than the Q network's forward. A real switch still reaches every submodule.
    """

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        if self.inference_only:
            self.eval()

    def train(self, mode: bool = True):
        return self if self.training == mode else super().train(mode)


class FactoredPPOModule(_MatchingState, _NoIdleModeSwitches, TorchRLModule, ValueFunctionAPI, InferenceOnlyAPI):
    """PPO: a factored policy pi(a|s) = prod_k pi(a^k | s^k) and an ordinary, factored or no critic."""

    def setup(self):
        if self.model_config.get("vf_share_layers"):
            raise ValueError("FactoredPPOModule keeps policy and critic apart: set vf_share_layers=False")
        self.factored = FactoredModelConfig.from_model_config(self.model_config, "PPO")
        self.pi = policy_network(self.factored, self.observation_space, self.action_space)
        self.action_dist_cls = action_dist_cls(self.action_space)
        self.vf = None if self.inference_only else critic_network(self.factored, self.observation_space)

    def _forward(self, batch: dict[str, Any], **kwargs) -> dict[str, Any]:
        return {Columns.ACTION_DIST_INPUTS: self.pi(batch[Columns.OBS])}

    def compute_values(self, batch: dict[str, Any], embeddings: Any = None) -> torch.Tensor:
        obs = batch[Columns.OBS]
        if self.vf is None:  # critic "none": no baseline (run PPO with use_critic=False)
            return torch.zeros(obs.shape[:-1], device=obs.device)
        return self.vf(obs)

    def get_non_inference_attributes(self) -> list[str]:
        return ["vf"] if self.factored.critic != "none" else []


class FactoredDQNModule(_MatchingState, _NoIdleModeSwitches, DefaultDQNTorchRLModule):
    """DQN with Q(s, a) = sum_k Q_k(s^k, a^k), RLlib's double-Q and target network; ``dueling=False`` (an
    additive Q has no separate value stream) and ``num_atoms=1``.

    On a ``MultiDiscrete`` action (the env's own; no wrapper) nothing joint is built: Q outputs each component's
    values, the greedy action is each component's argmax, and
    :class:`~rllib_factored.algorithms.learners.FactoredDQNLearner` trains on the summed Q, so a step costs
    O(sum n_k) however many joint actions there are. Exploration is per component, at the rate
    :func:`~rllib_factored.models.networks.component_epsilon` that makes the whole action greedy as often as
    RLlib's joint epsilon-greedy would, or with model_config ``exploration: joint`` the whole action at once, as
    RLlib's epsilon-greedy explores a joint action. On a joint ``Discrete(prod n_k)`` action (``env_config joint_action:
    true``, up to :data:`~rllib_factored.models.networks.MAX_JOINT_Q_VALUES`) Q outputs every joint action's value:
    the paper's form, and the ordinary-NN baseline's (``dense``).
    """

    def setup(self):
        import gymnasium as gym

        if self.model_config.get("dueling"):
            raise ValueError("FactoredDQNModule's Q is a sum over action components: set "
                             "config.training(dueling=False)")
        if self.model_config.get("num_atoms", 1) != 1:
            raise ValueError("FactoredDQNModule learns expected Q values: set config.training(num_atoms=1)")
        self.uses_dueling, self.num_atoms = False, 1
        self.uses_double_q = bool(self.model_config.get("double_q"))
        self.epsilon_schedule = Scheduler(fixed_value_or_schedule=self.model_config["epsilon"],
                                          framework=self.framework)
        self.factored = FactoredModelConfig.from_model_config(self.model_config, "DQN")
        space = self.action_space
        if isinstance(space, gym.spaces.MultiDiscrete) and space.nvec.ndim == 1:
            nvec = tuple(int(n) for n in space.nvec)
            if self.factored.action_nvec is not None and tuple(self.factored.action_nvec) != nvec:
                raise ValueError(f"model_config 'action_nvec' {list(self.factored.action_nvec)} is not the action "
                                 f"space's {list(nvec)}")
            self.action_values = ComponentValues(nvec, self.factored.action_constraint)
            self.q = FactoredQ(self.factored, self.observation_space, nvec, joint=False)
        elif isinstance(space, gym.spaces.Discrete):
            self.action_values = None
            self.q = FactoredQ(self.factored, self.observation_space, self.factored.component_sizes(int(space.n)))
        else:
            raise ValueError(f"FactoredDQNModule takes a Discrete or 1-D MultiDiscrete action, got {space}")
        self._component_epsilon = (None, None)

    def get_non_inference_attributes(self) -> list[str]:
        return ["_target_q"]

    def make_target_networks(self) -> None:
        self._target_q = make_target_network(self.q)

    def get_target_network_pairs(self):
        return [(self.q, self._target_q)]

    def forward_target(self, batch: dict[str, Any]) -> dict[str, Any]:
        return {QF_PREDS: self._target_q(batch[Columns.OBS])}

    def compute_q_values(self, batch: dict[str, Any]) -> dict[str, Any]:
        return {QF_PREDS: self.q(batch[Columns.OBS])}

    def _forward_inference(self, batch: dict[str, Any]) -> dict[str, Any]:
        if self.action_values is None:
            return super()._forward_inference(batch)
        return {Columns.ACTIONS: self.action_values.greedy(self.q(batch[Columns.OBS]))}

    def _forward_exploration(self, batch: dict[str, Any], t: int) -> dict[str, Any]:
        if self.action_values is None:
            return super()._forward_exploration(batch, t)
        greedy = self.action_values.greedy(self.q(batch[Columns.OBS]))
        self.epsilon_schedule.update(t)
        epsilon = float(self.epsilon_schedule.get_current_value())
        if self.factored.exploration == "joint":
            return {Columns.ACTIONS: self.action_values.explore(greedy, epsilon, joint=True)}
        if self._component_epsilon[0] != epsilon:
            self._component_epsilon = (epsilon, component_epsilon(epsilon, self.action_values.sizes))
        return {Columns.ACTIONS: self.action_values.explore(greedy, self._component_epsilon[1])}

    def get_initial_state(self) -> dict:
        return {}
