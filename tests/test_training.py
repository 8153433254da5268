"""Real, short, seeded RLlib trainings with the factored modules: returns must rise."""

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from ray.rllib.algorithms.ppo import PPOConfig
from ray.rllib.core.rl_module.rl_module import RLModule

from rllib_factored import with_factored_model
from rllib_factored.algorithms.fast_dqn import FastDQNConfig
from rllib_factored.algorithms.rl_modules import FactoredPPOModule

pytestmark = [pytest.mark.slow, pytest.mark.usefixtures("ray_session")]


def ppo_results(env, env_config, iterations, lr=1e-3, batch=1000, **model_config):
    config = (PPOConfig().environment(env, env_config=env_config)
              .env_runners(num_env_runners=0)
              .training(train_batch_size=batch, minibatch_size=128, num_epochs=8, lr=lr,
                        use_critic=model_config.get("critic") != "none")
              .debugging(seed=0))
    with_factored_model(config, fcnet_hiddens=[32, 32], mode="shared", **model_config)
    algo = config.build_algo()
    try:
        return [algo.train() for _ in range(iterations)]
    finally:
        algo.stop()


def ppo(env, env_config, iterations, **kwargs):
    return [r["env_runners"]["episode_return_mean"] for r in ppo_results(env, env_config, iterations, **kwargs)]


def random_return(env_id, env_config, episodes=300) -> float:
    """A seeded random policy's mean return: what a learner that learns nothing scores."""
    env = gym.make(env_id, **env_config)
    env.action_space.seed(0)
    total = 0.0
    for seed in range(episodes):
        env.reset(seed=seed)
        done = False
        while not done:
            _, reward, terminated, truncated, _ = env.step(env.action_space.sample())
            total, done = total + reward, terminated or truncated
    return total / episodes


def test_factored_ppo_multicartpole_2_return_rises_far_past_a_random_policys():
    returns = ppo("rllib_factored/MultiCartPole-v0", {"num_cartpoles": 2}, 6, lr=3e-3)
    assert np.mean(returns[-2:]) > returns[0] + 15, returns
    assert np.mean(returns[-2:]) > 1.5 * random_return("rllib_factored/MultiCartPole-v0", {"num_cartpoles": 2}), returns


def test_factored_ppo_bitflip_4_return_rises_far_past_a_random_policys():
    # a random policy scores 1.25 here (its episode's start is often one flip from the goal), the optimum ~2.13
    returns = ppo("rllib_factored/BitFlip-v0", {"n_bits": 4}, 8, lr=3e-3)
    assert np.mean(returns[-3:]) > random_return("rllib_factored/BitFlip-v0", {"n_bits": 4}) + 0.5, returns
    assert np.mean(returns[-3:]) > returns[0] + 0.5, returns


@pytest.mark.parametrize("critic", ["factored", "none"])
def test_ppo_critic_variants_train(critic):
    results = ppo_results("rllib_factored/MultiCartPole-v0", {"num_cartpoles": 2}, 6, lr=3e-3, critic=critic)
    returns = [r["env_runners"]["episode_return_mean"] for r in results]
    assert np.mean(returns[-2:]) > returns[0] + 10, returns
    assert np.mean(returns[-2:]) > 1.3 * random_return("rllib_factored/MultiCartPole-v0", {"num_cartpoles": 2}), returns
    explained = [r["learners"]["default_policy"]["vf_explained_var"] for r in results]
    if critic == "factored":  # the sum of per-cartpole values learns to predict the return
        assert explained[-1] > 0.2 and explained[-1] > explained[0] + 0.1, explained
    else:  # no critic: PPO runs with use_critic=False, not against an untrained value head
        assert all(e == 0 for e in explained), explained


def test_factored_ppo_trains_a_gaussian_policy_on_pybullet_ant():
    (result,) = ppo_results("rllib_factored/AntBullet-v0", {}, 1, batch=256)
    learner = result["learners"]["default_policy"]
    assert result["env_runners"]["num_env_steps_sampled"] == 256
    assert np.isfinite(learner["policy_loss"]) and learner["entropy"] > 0


def dqn_returns(dense):
    env, env_config = "rllib_factored/BitFlip-v0", {"n_bits": 4, "joint_action": True}
    config = (FastDQNConfig().environment(env, env_config=env_config)
              .env_runners(num_env_runners=0, rollout_fragment_length=8)
              .training(train_batch_size=128, lr=1e-3, gamma=0.99, dueling=False, target_network_update_freq=10,
                        num_steps_sampled_before_learning_starts=256, training_intensity=128,
                        epsilon=[(0, 0.3), (2000, 0.05)])
              .reporting(min_sample_timesteps_per_iteration=400)
              .debugging(seed=0))
    with_factored_model(config, fcnet_hiddens=[64, 64, 64], mode="shared", dense=dense)
    algo = config.build_algo()
    try:
        return [algo.train()["env_runners"]["episode_return_mean"] for _ in range(8)]
    finally:
        algo.stop()


def test_factored_dqn_learns_bitflip_4_and_beats_the_ordinary_nn():
    factored, ordinary = dqn_returns(dense=False), dqn_returns(dense=True)
    # the optimum flips every wrong bit at once: about 2.1 on average for 4 bits
    assert np.mean(factored[-3:]) > 1.9 and factored[-1] > factored[0] + 0.8, factored
    assert np.mean(factored[-3:]) > np.mean(ordinary[-3:]) + 0.5, (factored, ordinary)


def test_one_tune_grid_search_compares_factored_and_ordinary(tmp_path):
    from ray import tune
    from ray.rllib.algorithms.ppo import PPO

    env, env_config = "rllib_factored/BitFlip-v0", {"n_bits": 3}
    config = (PPOConfig().environment(env, env_config=env_config).env_runners(num_env_runners=0)
              .training(train_batch_size=200, minibatch_size=100, num_epochs=1))
    with_factored_model(config, fcnet_hiddens=[8], dense=tune.grid_search([False, True]))
    results = tune.Tuner(PPO, param_space=config, run_config=tune.RunConfig(
        storage_path=str(tmp_path), stop={"training_iteration": 1}, verbose=0,
        checkpoint_config=tune.CheckpointConfig(checkpoint_at_end=True))).fit()
    assert not results.errors and len(results) == 2
    assert sorted(r.config["_model_config"]["dense"] for r in results) == [False, True]
    for r in results:  # each trial trained the module its grid point asked for
        path = Path(r.checkpoint.path) / "learner_group" / "learner" / "rl_module" / "default_policy"
        module = RLModule.from_checkpoint(path)
        assert isinstance(module, FactoredPPOModule)
        assert module.pi.graph.is_dense() == r.config["_model_config"]["dense"]
