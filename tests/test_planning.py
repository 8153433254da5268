"""Planning on the RDDL domains: the true model (the env's own simulate), the value past a leaf, FactoredMCTS's
``model`` key."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import rllib_factored  # noqa: F401  (registers the envs)
from rllib_factored.algorithms.factored_mcts import FactoredMCTS, MCTSConfig
from rllib_factored.algorithms.uct import search, simulator
from rllib_factored.envs.joint_action import JointActionCodec

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")
SYSADMIN = {"domain": "SysAdmin_MDP_ippc2011", "instance": 1}


def rddl(**config):
    return gym.make("rllib_factored/RDDL-v0", **config).unwrapped


def sysadmin_actions(env):
    return JointActionCodec(tuple(env.action_space.nvec), env.action_constraint).table()


def test_simulate_is_a_step_from_the_rows_state():
    """The reward reads the state and the action only, so it is the step's exactly; a rebooted computer runs next
    (the file's KronDelta)."""
    env = rddl(**SYSADMIN)
    table = sysadmin_actions(env)
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    rows, actions, rewards = [], [], []
    for _ in range(40):
        action = table[rng.integers(len(table))]
        rows.append(obs), actions.append(action)
        obs, reward, *_ = env.step(action)
        rewards.append(reward)
    rows, actions = np.array(rows), np.array(actions)
    next_obs, simulated, done = env.simulate(rows, actions)
    np.testing.assert_allclose(simulated, rewards)
    assert next_obs.shape == rows.shape and not done.any()
    assert (next_obs[actions == 1] == 1).all()


def test_simulate_draws_its_own_coins_and_leaves_the_episode_as_it_was():
    plain, searched = rddl(**SYSADMIN), rddl(**SYSADMIN)
    table = sysadmin_actions(plain)
    trajectories = []
    for env, simulates in ((plain, False), (searched, True)):
        obs, _ = env.reset(seed=3)
        seen = []
        for t in range(30):
            if simulates:
                env.simulate(np.repeat(obs[None], len(table), 0), table)
            obs, reward, *_ = env.step(table[t % len(table)])
            seen.append((obs.copy(), reward))
        trajectories.append(seen)
    for (a, r), (b, s) in zip(*trajectories):
        np.testing.assert_array_equal(a, b)
        assert r == s
    # and the simulator's coins are seeded by reset: the same seed, the same samples
    draws = []
    for _ in range(2):
        obs, _ = searched.reset(seed=5)
        draws.append(searched.simulate(np.repeat(obs[None], 50, 0), np.zeros((50, len(table[0])), np.int64))[0])
    np.testing.assert_array_equal(*draws)
    assert len({row.tobytes() for row in draws[0]}) > 1  # 50 draws from one state differ: it samples


def test_simulate_takes_a_grid_domain_and_an_enumerated_state():
    """GameOfLife's fluent is a 3 x 3 array; a one-hot enumerated fluent goes back to its index and out again."""
    env = rddl(domain="GameOfLife_MDP_ippc2011", instance=1)
    obs, _ = env.reset(seed=0)
    table = JointActionCodec(tuple(env.action_space.nvec), env.action_constraint).table()
    next_obs, reward, _ = env.simulate(np.repeat(obs[None], len(table), 0), table)
    assert next_obs.shape == (len(table), len(obs)) and set(np.unique(next_obs)) <= {0.0, 1.0}
    _, step_reward, *_ = env.step(table[0])
    assert reward[0] == pytest.approx(step_reward)


def test_a_value_past_the_leaf_finds_the_reward_the_depth_does_not_reach():
    """Action 0 pays nothing now and leads to a state where every action pays 1; action 1 pays 0.1 now and leads
    nowhere. At depth 1 the search sees only the 0.1; with 3 random steps past the leaf it sees the 1s."""
    joint = np.array([[0], [1]], np.float32)

    def model(obs, actions):
        good = obs[:, 0] > 0
        reward = np.where(good, 1.0, np.where(actions[:, 0] == 1, 0.1, 0.0))
        next_obs = np.where((good | (actions[:, 0] == 0))[:, None], 1.0, 0.0).astype(np.float32)
        next_obs[(~good) & (actions[:, 0] == 1)] = -1.0  # a dead end: never good again
        return next_obs, reward, np.zeros(len(obs), bool)

    start = np.zeros(1, np.float32)
    picks = {leaf: search(start, simulator(model, joint), 2, 20, 1, 0.9, 1.0, np.random.default_rng(0), leaf)[0]
             for leaf in (0, 3)}
    assert picks == {0: 1, 3: 0}


def test_factored_mcts_searches_with_the_simulator_from_its_first_step_and_learns_nothing():
    trainer = FactoredMCTS(config={"env": "rllib_factored/RDDL-v0", "env_config": SYSADMIN, "model": "simulator",
                                   "rollouts": 12, "leaf_steps": 2, "env_steps_per_iteration": 40,
                                   "metrics_num_episodes_for_smoothing": 1, "seed": 0})
    result = trainer.train()
    trainer.stop()
    assert trainer.model is None and np.isnan(result["model_loss_held_out"])
    assert result["num_env_steps_sampled_lifetime"] == 40 and result["env_runners"]["num_episodes"] == 1
    assert np.isfinite(result["search_time_per_step_s"])  # every step searched: no warmup
    assert result["env_runners"]["episode_return_mean"] == trainer.returns[-1]


def test_a_domain_of_one_action_fluent_is_searched_and_its_search_balances_cartpole():
    """CartPole's RDDL file has one action fluent, so a MultiDiscrete([2]) action, not Discrete: the search's joint
    action reaches it as one component (it reached it as an int, which the env could not take). With the
    simulator, 16 rollouts to depth 6 keep the pole up for all of the first episode's 200 steps (random: about 22)."""
    trainer = FactoredMCTS(config={"env": "rllib_factored/RDDL-v0",
                                   "env_config": {"domain": "CartPole_Discrete_gym", "instance": "0"},
                                   "model": "simulator", "env_steps_per_iteration": 200, "rollouts": 16,
                                   "search_depth": 6, "seed": 0})
    try:
        assert isinstance(trainer.env.action_space, gym.spaces.MultiDiscrete) and len(trainer.nvec) == 1
        result = trainer.train()
        assert result["env_runners"]["num_episodes"] == 1 and result["env_runners"]["episode_return_mean"] == 200
    finally:
        trainer.stop()


def test_the_true_model_refuses_a_learned_models_keys_and_an_env_without_simulate():
    with pytest.raises(ValueError, match="'dense' shapes a learned model, and 'model' is simulator"):
        MCTSConfig.from_dict({"model": "simulator", "dense": True})
    with pytest.raises(ValueError, match="'model' must be one of"):
        MCTSConfig.from_dict({"model": True})
    with pytest.raises(ValueError, match="BitFlip-v0 has no simulate"):
        FactoredMCTS.check_config(MCTSConfig.from_dict({"env": "rllib_factored/BitFlip-v0", "model": "simulator"}))
