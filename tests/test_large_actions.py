"""Factored DQN on a MultiDiscrete action: nothing joint is enumerated, and it is the joint path's DQN exactly.

The component path (the env's MultiDiscrete action, per-component values, FactoredDQNLearner) and the joint path
(``joint_action: true``, a Q value per joint action through the combine matrix, RLlib's own loss) hold the same
network: with the same weights they must give the same Q values, greedy actions and loss.
"""

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env
from ray.rllib.core.columns import Columns
from test_rl_modules import build, jacobian_support

from rllib_factored import with_factored_model
from rllib_factored.algorithms.fast_dqn import FastDQNConfig
from rllib_factored.algorithms.rl_modules import FactoredDQNModule
from rllib_factored.envs import make_env
from rllib_factored.envs.joint_action import JointActionCodec
from rllib_factored.models.networks import ComponentValues, component_epsilon


def test_component_values_read_greedy_actions_maxima_and_joint_q_without_enumerating():
    nvec = (2, 3, 4)
    values = ComponentValues(nvec)
    q = torch.randn(5, sum(nvec))
    table = torch.as_tensor(JointActionCodec(nvec).table())  # every joint action, as components
    joint = torch.stack([values.of(q, a.expand(5, -1)) for a in table], 1)  # (5, 24) by enumeration
    best = table[joint.argmax(1)]
    assert torch.equal(values.greedy(q), best)
    torch.testing.assert_close(values.of(q, values.greedy(q)), joint.max(1).values)


def test_component_epsilon_makes_the_whole_action_greedy_as_often_as_joint_epsilon_greedy():
    for nvec, epsilon in [((2,) * 8, 0.3), ((2, 3, 5), 0.9), ((2,) * 64, 0.05), ((4,), 0.5)]:
        e = component_epsilon(epsilon, nvec)
        n_joint = float(np.prod(np.asarray(nvec, float)))
        assert np.prod([1 - e * (1 - 1 / n) for n in nvec]) == pytest.approx(1 - epsilon * (1 - 1 / n_joint))
    assert component_epsilon(0.0, (2, 2)) == pytest.approx(0.0) and component_epsilon(1.0, (2, 2)) == pytest.approx(1)
    assert component_epsilon(0.5, (4,)) == pytest.approx(0.5)  # one component: RLlib's epsilon itself


def test_per_component_exploration_samples_at_that_rate():
    module, env = build(FactoredDQNModule, "rllib_factored/BitFlip-v0", {"n_bits": 6}, epsilon=[[0, 0.4]])
    torch.manual_seed(0)
    obs = torch.as_tensor(np.stack([env.reset(seed=0)[0]] * 20000))
    greedy = module.forward_inference({Columns.OBS: obs})[Columns.ACTIONS]
    explored = module.forward_exploration({Columns.OBS: obs}, t=0)[Columns.ACTIONS]
    assert explored.shape == (20000, 6) and explored.dtype == torch.long
    whole = (explored == greedy).all(1).float().mean().item()
    assert whole == pytest.approx(1 - 0.4 * (1 - 2 ** -6), abs=0.015)
    # per component: the exploring rows are spread, about one bit off in four; most leave several bits greedy
    off = (explored != greedy).sum(1)
    assert (off[off > 0] < 6).float().mean().item() > 0.99


def test_joint_exploration_draws_the_whole_action_at_the_joint_epsilon():
    module, env = build(FactoredDQNModule, "rllib_factored/BitFlip-v0", {"n_bits": 6}, epsilon=[[0, 0.4]],
                        exploration="joint")
    torch.manual_seed(0)
    obs = torch.as_tensor(np.stack([env.reset(seed=0)[0]] * 20000))
    greedy = module.forward_inference({Columns.OBS: obs})[Columns.ACTIONS]
    explored = module.forward_exploration({Columns.OBS: obs}, t=0)[Columns.ACTIONS]
    assert (explored == greedy).all(1).float().mean().item() == pytest.approx(1 - 0.4 * (1 - 2 ** -6), abs=0.015)
    # the whole action at once: a row that explores is a uniformly random joint action (each of the 64 about
    # as often), where per-component exploration leaves most of its bits greedy
    off = (explored != greedy).sum(1).float()
    assert off.mean().item() == pytest.approx(0.4 * 3, abs=0.06)  # 40% of rows explore, 3 of 6 bits off each
    codes = (explored[(explored != greedy).any(1)] * 2 ** torch.arange(6)).sum(1)
    assert torch.bincount(codes, minlength=64).float().std().item() < 0.2 * len(codes) / 64


@pytest.mark.parametrize("mode", ["masked", "shared"])
def test_the_component_and_joint_paths_give_the_same_q_greedy_actions_and_loss(ray_session, mode):
    n_bits = 4
    algos = {}
    for joint in (True, False):
        config = (FastDQNConfig().environment("rllib_factored/BitFlip-v0",
                                              env_config={"n_bits": n_bits, "joint_action": joint})
                  .env_runners(num_env_runners=0).training(dueling=False, double_q=True).debugging(seed=0))
        algos[joint] = with_factored_model(config, mode=mode, fcnet_hiddens=[16]).build_algo()
    learners = {joint: algo.learner_group._learner for joint, algo in algos.items()}
    modules = {joint: learner.module["default_policy"] for joint, learner in learners.items()}
    with torch.no_grad():  # a target net unlike the online one, so that double Q's choice matters
        for p in modules[True]._target_q.parameters():
            p.add_(0.3 * torch.randn_like(p))
    modules[False].load_state_dict(modules[True].state_dict())  # the same networks, keys and all

    rng = np.random.default_rng(0)
    obs, next_obs = (torch.as_tensor(rng.integers(0, 2, (32, 2 * n_bits)), dtype=torch.float32) for _ in range(2))
    components = torch.as_tensor(rng.integers(0, 2, (32, n_bits)))
    codec = JointActionCodec((2,) * n_bits)
    joint_index = torch.as_tensor(codec.encode(components.numpy()))
    q_joint = modules[True].compute_q_values({Columns.OBS: obs})["qf_preds"]
    q_parts = modules[False].compute_q_values({Columns.OBS: obs})["qf_preds"]
    values = modules[False].action_values
    table = torch.as_tensor(codec.table())
    torch.testing.assert_close(torch.stack([values.of(q_parts, a.expand(32, -1)) for a in table], 1), q_joint)
    greedy = {j: m.forward_inference({Columns.OBS: obs})[Columns.ACTIONS] for j, m in modules.items()}
    assert torch.equal(table[greedy[True]], greedy[False])

    batch = {Columns.OBS: obs, Columns.NEXT_OBS: next_obs, Columns.REWARDS: torch.randn(32),
             Columns.TERMINATEDS: torch.as_tensor(rng.random(32) < 0.2), "weights": torch.ones(32),
             "n_step": torch.ones(32)}
    losses = {}
    for joint, learner in learners.items():
        module_batch = {**batch, Columns.ACTIONS: joint_index if joint else components}
        fwd = modules[joint].forward_train(module_batch)
        losses[joint] = learner.compute_loss_for_module(
            module_id="default_policy", config=learner.config.get_config_for_module("default_policy"),
            batch=module_batch, fwd_out=fwd)
    torch.testing.assert_close(losses[False], losses[True])
    for algo in algos.values():
        algo.stop()


def test_gradients_of_each_component_reach_only_its_parents():
    module, env = build(FactoredDQNModule, "rllib_factored/BitFlip-v0", {"n_bits": 5}, mode="shared")
    support = jacobian_support(lambda x: module.compute_q_values({Columns.OBS: x})["qf_preds"], 10)
    expected = np.repeat(env.unwrapped.factored_graph("policy").mask(), 2, axis=0).astype(bool)  # 2 values a bit
    assert np.array_equal(support, expected)
    # and through the summed Q of a joint action: bit k's choice moves Q only through bit k and its target
    x = torch.randn(16, 10, requires_grad=True)
    q = module.compute_q_values({Columns.OBS: x})["qf_preds"]
    a, b = torch.zeros(16, 5, dtype=torch.long), torch.zeros(16, 5, dtype=torch.long)
    b[:, 3] = 1
    (g,) = torch.autograd.grad((module.action_values.of(q, b) - module.action_values.of(q, a)).sum(), x)
    assert (g != 0).any(0).nonzero().flatten().tolist() == [3, 8]


def test_a_64_bit_module_builds_and_acts_in_size_linear_in_the_components():
    module, env = build(FactoredDQNModule, "rllib_factored/BitFlip-v0", {"n_bits": 64}, mode="shared")
    assert sum(p.numel() for p in module.q.parameters()) < 5_000  # one shared block, not 2^64 outputs
    obs = torch.as_tensor(np.stack([env.reset(seed=s)[0] for s in range(8)]))
    assert module.compute_q_values({Columns.OBS: obs})["qf_preds"].shape == (8, 128)
    assert module.forward_exploration({Columns.OBS: obs}, t=0)[Columns.ACTIONS].shape == (8, 64)


@pytest.mark.parametrize("env_id, env_config", [("rllib_factored/BitFlip-v0", {"n_bits": 64}),
                                                ("rllib_factored/MultiCartPole-v0", {"num_cartpoles": 16}),
                                                ("rllib_factored/MultiCartPole-v0", {"num_cartpoles": 32})])
def test_the_large_envs_pass_gymnasiums_checker_as_multidiscrete(env_id, env_config):
    env = make_env(env_id, env_config)
    assert isinstance(env.action_space, gym.spaces.MultiDiscrete) and len(env.action_space.nvec) >= 16
    check_env(env.unwrapped, skip_render_check=True)
    module, _ = build(FactoredDQNModule, env_id, env_config, mode="shared")
    assert module.action_values is not None


@pytest.mark.slow
def test_fast_dqn_learns_multidiscrete_bitflip_16(ray_session):
    config = (FastDQNConfig().environment("rllib_factored/BitFlip-v0", env_config={"n_bits": 16})
              .env_runners(num_env_runners=0, rollout_fragment_length=1)
              .reporting(min_sample_timesteps_per_iteration=1000)
              .training(num_steps_sampled_before_learning_starts=500, dueling=False, double_q=True, lr=1e-3,
                        train_batch_size=32, training_intensity=32, target_network_update_freq=500,
                        epsilon=[[0, 1.0], [2000, 0.02]])
              .debugging(seed=0))
    algo = with_factored_model(config, mode="shared", fcnet_hiddens=[64]).build_algo()
    returns = [algo.train()["env_runners"]["episode_return_mean"] for _ in range(3)]
    algo.stop()
    # a random policy flips half the bits each step and scores below 0; the optimum is the wrong bits, ~8
    assert returns[0] < 2 and returns[-1] > 5, returns
