"""A seeded run interrupted after iteration k and resumed, against the same run uninterrupted.

RLlib checkpoints no random state and no running episode, so a resumed PPO or DQN run cannot be the
uninterrupted run number for number (FactoredMCTS, which holds all of its state, is: tests/test_mcts.py). What
it must be: the same weights and counters at k, FastDQN's replay as it was, and new episodes after k rather than
a replay of iteration 1's, the same on every resume from that checkpoint.
"""

import numpy as np
import pytest
from ray.rllib.algorithms.ppo import PPOConfig

import rllib_factored
from rllib_factored.algorithms.fast_dqn import FastDQNConfig
from rllib_factored.core import upstream

pytestmark = pytest.mark.slow


def ppo(reseed: bool):
    config = (PPOConfig().environment("rllib_factored/BitFlip-v0", env_config={"n_bits": 8})
              .env_runners(num_env_runners=0).training(train_batch_size=200, minibatch_size=100, num_epochs=1)
              .debugging(seed=0))
    config = rllib_factored.with_factored_model(config)
    return (upstream.reseeding_after_restore(config) if reseed else config).build_algo()


def fast_dqn():
    config = (FastDQNConfig().environment("rllib_factored/BitFlip-v0", env_config={"n_bits": 8, "joint_action": True})
              .env_runners(num_env_runners=0).reporting(min_sample_timesteps_per_iteration=100)
              .training(num_steps_sampled_before_learning_starts=50, dueling=False, train_batch_size=16,
                        training_intensity=16)
              .debugging(seed=0))
    return rllib_factored.with_factored_model(config).build_algo()


def first_observations(algo, n=3):
    """The first observations of the next ``n`` episodes the algorithm's env runner samples."""
    episodes = algo.env_runner.sample(num_episodes=n)
    return np.array([e.get_observations(0) for e in episodes])


def weights(algo):
    return {k: v.copy() for k, v in algo.get_module().get_state(inference_only=False).items()}


def test_rllib_replays_iteration_one_after_a_restore_and_the_reseed_hook_makes_it_new(ray_session, tmp_path):
    fresh = ppo(reseed=False)
    iteration_one = first_observations(fresh)  # what a new algorithm samples first: iteration 1's resets
    fresh.train()
    checkpoint = fresh.save(str(tmp_path / "ckpt"))
    at_k = weights(fresh)
    fresh.stop()

    plain = ppo(reseed=False)
    plain.restore(checkpoint)  # what Tune calls on --resume
    np.testing.assert_array_equal(first_observations(plain), iteration_one)  # RLlib's: the same resets again
    plain.stop()

    runs = []
    for _ in range(2):
        resumed = ppo(reseed=True)
        resumed.restore(checkpoint)
        assert resumed.iteration == 1
        for key, value in at_k.items():
            np.testing.assert_array_equal(weights(resumed)[key], value)
        runs.append(first_observations(resumed))
        resumed.stop()
    assert not np.array_equal(runs[0], iteration_one)
    np.testing.assert_array_equal(runs[0], runs[1])  # a resume is itself repeatable


def test_fast_dqn_resumes_with_its_replay_and_new_episodes(ray_session, tmp_path):
    whole = fast_dqn()
    whole.train(), whole.train()
    checkpoint = whole.save(str(tmp_path / "ckpt"))
    replay = whole.local_replay_buffer
    at_k = {k: v[:replay.size].copy() for k, v in replay.columns.items()}
    rng_at_k = replay.rng.bit_generator.state
    steps_at_k = whole.metrics.peek(("env_runners", "num_env_steps_sampled_lifetime"))
    after = whole.train()
    whole.stop()

    resumed = fast_dqn()
    resumed.restore(checkpoint)
    restored = resumed.local_replay_buffer
    assert restored.size == len(at_k["obs"]) >= 200 and restored.rng.bit_generator.state == rng_at_k
    for key, value in at_k.items():
        np.testing.assert_array_equal(restored.columns[key][:restored.size], value)
    result = resumed.train()
    assert result["num_env_steps_sampled_lifetime"] == after["num_env_steps_sampled_lifetime"] == steps_at_k + 100
    new_rows = restored.columns["obs"][len(at_k["obs"]):restored.size]
    # the first reset after the restore is not iteration 1's first reset again
    assert len(new_rows) == 100 and not np.array_equal(new_rows[0], at_k["obs"][0])
    resumed.stop()
