"""The ModelCatalog models on RLlib's old API stack: PPO with factored_policy, DQN with factored_q."""

import numpy as np
import pytest
import torch
from ray.rllib.algorithms.dqn import DQNConfig
from ray.rllib.algorithms.ppo import PPOConfig

from rllib_factored import with_factored_model
from rllib_factored.algorithms.catalog_models import FactoredPolicyModel, FactoredQModel
from rllib_factored.algorithms.fast_dqn import FastDQNConfig

OLD = dict(enable_rl_module_and_learner=False, enable_env_runner_and_connector_v2=False)
BITS = ("rllib_factored/BitFlip-v0", {"n_bits": 4, "joint_action": True})


pytestmark = [pytest.mark.slow, pytest.mark.usefixtures("ray_session")]


def test_old_stack_ppo_with_the_factored_policy_model_learns():
    env, env_config = "rllib_factored/MultiCartPole-v0", {"num_cartpoles": 2}
    config = (PPOConfig().api_stack(**OLD).environment(env, env_config=env_config).env_runners(num_env_runners=0)
              .training(train_batch_size=1000, minibatch_size=128, num_epochs=8, lr=3e-3)
              .debugging(seed=0))
    with_factored_model(config, fcnet_hiddens=[32, 32], mode="shared")
    assert config.model["custom_model"] == "factored_policy" and "outputs" in config.model["custom_model_config"]["graph"]
    algo = config.build_algo()
    try:
        model = algo.get_policy().model
        assert isinstance(model, FactoredPolicyModel)
        obs = torch.randn(16, 8, requires_grad=True)
        logits, _ = model({"obs": obs, "obs_flat": obs})
        (grad,) = torch.autograd.grad(logits[:, 0:2].sum(), obs)  # cartpole 0's two logits
        assert (grad[:, 4:] == 0).all() and (grad[:, :4] != 0).any()
        returns = [algo.train()["env_runners"]["episode_return_mean"] for _ in range(5)]
        assert np.mean(returns[-2:]) > returns[0] + 4, returns
    finally:
        algo.stop()


def dqn_config(config_class, **training):
    return with_factored_model(plain_dqn_config(config_class, **training), fcnet_hiddens=[32, 32])


def plain_dqn_config(config_class, **training):
    env, env_config = BITS
    config = (config_class().api_stack(**OLD).environment(env, env_config=env_config).env_runners(num_env_runners=0)
              .training(train_batch_size=64, lr=1e-3, target_network_update_freq=10,
                        num_steps_sampled_before_learning_starts=64,
                        replay_buffer_config={"type": "MultiAgentPrioritizedReplayBuffer", "capacity": 10000},
                        **training)
              .reporting(min_sample_timesteps_per_iteration=100)
              .debugging(seed=0))
    return config


def test_rllib_old_stack_dqn_still_crashes_while_building():
    """ray-project/ray#60491, which FastDQN works around. When this fails, RLlib fixed it: drop the workaround."""
    with pytest.raises(TypeError, match="argument of type 'ABCMeta' is not iterable"):
        dqn_config(DQNConfig, hiddens=[], dueling=False).build_algo()


def test_old_stack_fast_dqn_with_the_factored_q_model_trains():
    algo = dqn_config(FastDQNConfig).build_algo()  # with_factored_model sets hiddens=[] and dueling=False
    try:
        model = algo.get_policy().model
        assert isinstance(model, FactoredQModel)
        q, _ = model({"obs": torch.zeros(1, 8), "obs_flat": torch.zeros(1, 8)})
        assert q.shape == (1, 16)
        before = [p.detach().clone() for p in model.parameters()]
        result = algo.train()
        assert result["num_env_steps_sampled_lifetime"] >= 100
        assert any(not torch.equal(a, b) for a, b in zip(before, model.parameters()))  # it trained
    finally:
        algo.stop()


def test_with_factored_model_sets_what_the_factored_q_needs_and_warns_over_a_users_value():
    config = dqn_config(FastDQNConfig)  # RLlib's defaults: hiddens [256], dueling on
    assert config.hiddens == [] and config.dueling is False
    with pytest.warns(UserWarning, match=r"hiddens=\[128\] replaced by \[\], which the factored Q"):
        config = dqn_config(FastDQNConfig, hiddens=[128])
    assert config.hiddens == []


@pytest.mark.parametrize("training", [{"dueling": False}, {"hiddens": [], "dueling": True}])
def test_old_stack_dqn_set_by_hand_needs_hiddens_and_dueling_off(training):
    config = plain_dqn_config(FastDQNConfig, model={"custom_model": "factored_q", "custom_model_config": {}}, **training)
    with pytest.raises(ValueError, match=r"set config.training\(hiddens=\[\], dueling=False\)"):
        config.build_algo()
