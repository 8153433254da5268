"""The envs run inside RLlib's remote env runners by id: the ids resolve in the Ray worker, not just here."""

import pytest
from ray.rllib.algorithms.ppo import PPOConfig

import rllib_factored  # noqa: F401


@pytest.mark.parametrize("env_config, actions", [({"n_bits": 3}, "MultiDiscrete"),
                                                 ({"n_bits": 3, "joint_action": True}, "Discrete")])
def test_bitflip_samples_in_a_remote_env_runner(ray_session, env_config, actions):
    config = (PPOConfig().environment("rllib_factored/BitFlip-v0", env_config=env_config)
              .env_runners(num_env_runners=1, rollout_fragment_length=64)
              .training(train_batch_size=128, minibatch_size=64, num_epochs=1)
              .debugging(seed=0))
    algo = config.build_algo()
    try:
        runner = algo.env_runner_group.foreach_env_runner(
            lambda r: type(r.env.unwrapped.single_action_space).__name__, local_env_runner=False)
        assert runner == [actions]
        metrics = algo.train()["env_runners"]
        assert metrics["num_env_steps_sampled"] == 128 and metrics["num_episodes"] > 0
        assert metrics["episode_len_max"] <= 9  # BitFlip-3 truncates after 3n steps
    finally:
        algo.stop()
