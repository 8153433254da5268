"""The new-stack RLModules: what each output depends on, the critics, the additive Q, errors, checkpoints."""

import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
import torch
from ray.rllib.algorithms.dqn.dqn import DQNConfig
from ray.rllib.algorithms.ppo import PPOConfig
from ray.rllib.core.columns import Columns
from ray.rllib.core.rl_module.rl_module import RLModule, RLModuleSpec

import rllib_factored  # noqa: F401
from rllib_factored import with_factored_model
from rllib_factored.algorithms.rl_modules import FactoredDQNModule, FactoredPPOModule
from rllib_factored.envs import make_env

CARTS = {"env_id": "rllib_factored/MultiCartPole-v0", "env_config": {"num_cartpoles": 3}}


def build(module_class, env_id, env_config, inference_only=False, **model_config):
    """The module with_factored_model gives the env's config, built as RLlib builds it (spaces, auto-included keys)."""
    env = make_env(env_id, env_config)
    algo_config = PPOConfig() if module_class is FactoredPPOModule else DQNConfig().training(dueling=False)
    if model_config.get("critic") == "none":
        algo_config.training(use_critic=False)
    with_factored_model(algo_config.environment(env_id, env_config=env_config),
                        **{"fcnet_hiddens": [16, 16], **model_config})
    return module_spec(algo_config, env, inference_only).build(), env


def module_spec(config, env, inference_only=False):
    spec = config.rl_module_spec
    spec.observation_space, spec.action_space, spec.inference_only = env.observation_space, env.action_space, inference_only
    spec.model_config = config.model_config
    return spec


def jacobian_support(fn, n_in, n=64):
    x = torch.randn(n, n_in, requires_grad=True)
    out = fn(x)
    rows = []
    for i in range(out.shape[1]):
        (g,) = torch.autograd.grad(out[:, i].sum(), x, retain_graph=True)
        rows.append((g != 0).any(0))
    return torch.stack(rows).numpy()


@pytest.mark.parametrize("mode", ["masked", "independent", "shared"])
def test_ppo_logits_follow_the_policy_graph(mode):
    module, env = build(FactoredPPOModule, **CARTS, mode=mode)
    support = jacobian_support(lambda x: module.forward_train({Columns.OBS: x})[Columns.ACTION_DIST_INPUTS], 12)
    expected = np.repeat(env.unwrapped.factored_graph("policy").mask(), 2, axis=0)  # two logits per cartpole
    assert np.array_equal(support, expected.astype(bool))


def test_ppo_gaussian_means_and_log_stds_follow_each_joint():
    module, env = build(FactoredPPOModule, "rllib_factored/AntBullet-v0", {})
    support = jacobian_support(lambda x: module.forward_train({Columns.OBS: x})[Columns.ACTION_DIST_INPUTS], 28)
    mask = env.unwrapped.factored_graph("policy").mask().astype(bool)
    assert np.array_equal(support[:8], mask) and np.array_equal(support[8:], mask)  # means, then log-stds
    dist = module.get_train_action_dist_cls().from_logits(module.forward_train(
        {Columns.OBS: torch.randn(5, 28)})[Columns.ACTION_DIST_INPUTS])
    assert dist.sample().shape == (5, 8)


def test_ppo_dense_is_the_ordinary_mlp():
    module, _ = build(FactoredPPOModule, **CARTS, dense=True)
    support = jacobian_support(lambda x: module.forward_train({Columns.OBS: x})[Columns.ACTION_DIST_INPUTS], 12)
    assert support.all() and len(module.pi.blocks) == 1


def test_ppo_critics():
    ordinary, _ = build(FactoredPPOModule, **CARTS)
    factored, env = build(FactoredPPOModule, **CARTS, critic="factored")
    none, _ = build(FactoredPPOModule, **CARTS, critic="none")
    obs = torch.randn(7, 12)
    assert ordinary.compute_values({Columns.OBS: obs}).shape == (7,)
    assert factored.vf.net.n_outputs == 3  # one value per cartpole's reward, summed
    parts = jacobian_support(lambda x: factored.vf.net(x), 12)
    assert np.array_equal(parts, env.unwrapped.factored_graph("value").mask().astype(bool))
    assert torch.equal(none.compute_values({Columns.OBS: obs}), torch.zeros(7))
    inference, _ = build(FactoredPPOModule, **CARTS, inference_only=True)
    assert inference.vf is None and ordinary.get_non_inference_attributes() == ["vf"]


@pytest.mark.parametrize("dense", [False, True])
def test_dqn_q_is_a_sum_over_components(dense):
    module, env = build(FactoredDQNModule, "rllib_factored/BitFlip-v0", {"n_bits": 3, "joint_action": True},
                        dense=dense)
    obs = torch.randn(64, 6, requires_grad=True)
    q = module.compute_q_values({Columns.OBS: obs})["qf_preds"]
    assert q.shape == (64, 8)
    # flipping bit 0 only (joint 0 -> 4): with an additive Q the difference depends on bit 0 and its target only
    (g,) = torch.autograd.grad((q[:, 4] - q[:, 0]).sum(), obs)
    touched = (g != 0).any(0).numpy()
    if dense:
        assert touched.all()
    else:
        assert touched.tolist() == [True, False, False, True, False, False]
        assert torch.allclose(q[:, 7] - q[:, 3], q[:, 4] - q[:, 0], atol=1e-5)  # the same bit-0 term
    module.make_target_networks()
    torch.testing.assert_close(module.forward_target({Columns.OBS: obs})["qf_preds"], q)


@pytest.mark.parametrize("mode", ["masked", "independent"])
def test_dqn_branching_heads_see_the_whole_state_the_factored_heads_their_parents(mode):
    """On the MultiDiscrete action, dense is action branching: Q = sum_k Q_k(s, a_k), each head over every input,
    where the factored Q_k reads only its component's parents."""
    values = {}
    for dense in (False, True):
        module, env = build(FactoredDQNModule, "rllib_factored/BitFlip-v0", {"n_bits": 3}, dense=dense, mode=mode)
        support = jacobian_support(lambda x: module.compute_q_values({Columns.OBS: x})["qf_preds"], 6)
        assert support.shape == (6, 6)  # two values for each of the three bits, side by side
        values[dense] = support
    parents = np.repeat(env.unwrapped.factored_graph("policy").mask(), 2, axis=0).astype(bool)
    assert np.array_equal(values[False], parents) and values[True].all()


def test_errors_name_the_key():
    with pytest.raises(ValueError, match=r"model_config: unknown key\(s\) \['hidden'\]; did you mean 'fcnet_hiddens'"):
        build(FactoredPPOModule, **CARTS, hidden=[8])
    with pytest.raises(ValueError, match="'mode' must be one of"):
        build(FactoredPPOModule, **CARTS, mode="fused")
    with pytest.raises(ValueError, match="'dense' must be true or false, got 'yes'"):
        build(FactoredPPOModule, **CARTS, dense="yes")
    with pytest.raises(ValueError, match="set vf_share_layers=False"):
        build(FactoredPPOModule, **CARTS, vf_share_layers=True)
    with pytest.raises(ValueError, match="FactoredMultiCartPole has no 'foo' factored graph|has no 'foo' factored graph"):
        build(FactoredPPOModule, **CARTS, graph="foo")
    box, two = gym.spaces.Box(-1, 1, (4,)), gym.spaces.Discrete(2)
    with pytest.raises(ValueError, match="'graph' is missing"):
        RLModuleSpec(module_class=FactoredPPOModule, observation_space=box, action_space=two, model_config={}).build()
    with pytest.raises(ValueError, match="'graph' is the graph kind 'policy': a module takes the graph itself"):
        RLModuleSpec(module_class=FactoredPPOModule, observation_space=box, action_space=two,
                     model_config={"graph": "policy"}).build()
    with pytest.raises(ValueError, match="'critic: none' but PPO's 'use_critic' is true"):
        with_factored_model(PPOConfig().environment(CARTS["env_id"], env_config=CARTS["env_config"]), critic="none")
    with pytest.raises(ValueError, match="'use_critic' is false but model_config 'critic' is 'factored'"):
        with_factored_model(PPOConfig().environment(CARTS["env_id"], env_config=CARTS["env_config"])
                       .training(use_critic=False), critic="factored")
    with pytest.raises(ValueError, match="8 inputs but for the env's spaces there are 12"):
        build(FactoredPPOModule, **CARTS, graph={"inputs": {"a": list(range(8))}, "outputs": {"x": [0, 1, 2]},
                                                 "parents": {"x": ["a"]}})
    with pytest.raises(ValueError, match="set config.training\\(dueling=False\\)"):
        build(FactoredDQNModule, "rllib_factored/BitFlip-v0", {"joint_action": True}, dueling=True)
    with pytest.raises(ValueError, match="'action_nvec' \\[2, 2\\] has 4 joint actions, but the action space is"):
        build(FactoredDQNModule, "rllib_factored/BitFlip-v0", {"n_bits": 3, "joint_action": True},
              action_nvec=[2, 2])
    with pytest.raises(ValueError, match=r"\['critic'\] are not for DQN's factored module"):
        build(FactoredDQNModule, "rllib_factored/BitFlip-v0", {"joint_action": True}, critic="factored")


@pytest.mark.parametrize("module_class, env_id, env_config", [
    (FactoredPPOModule, "rllib_factored/MultiCartPole-v0", {"num_cartpoles": 2}),
    (FactoredDQNModule, "rllib_factored/BitFlip-v0", {"n_bits": 3, "joint_action": True}),
    (FactoredDQNModule, "rllib_factored/BitFlip-v0", {"n_bits": 40})])  # MultiDiscrete: 2^40 joint actions
def test_module_checkpoint_round_trip(tmp_path, module_class, env_id, env_config):
    module, env = build(module_class, env_id, env_config, mode="shared")
    obs = torch.randn(4, env.observation_space.shape[0])
    module.save_to_path(tmp_path / "module")
    restored = RLModule.from_checkpoint(tmp_path / "module")
    assert type(restored) is module_class and restored.factored == module.factored
    before, after = module.forward_inference({Columns.OBS: obs}), restored.forward_inference({Columns.OBS: obs})
    for key in before:
        torch.testing.assert_close(before[key], after[key])


RESTORE = """
import sys, torch
from ray.rllib.core.columns import Columns
from ray.rllib.core.rl_module.rl_module import RLModule
from ray.tune.registry import ENV_CREATOR, _global_registry
assert not _global_registry.contains(ENV_CREATOR, "test/OnlyInTheParent-v0")
module = RLModule.from_checkpoint(sys.argv[1])
obs = torch.load(sys.argv[2])
torch.save(module.forward_inference({Columns.OBS: obs})[Columns.ACTION_DIST_INPUTS], sys.argv[3])
"""


def test_a_module_restores_in_a_fresh_process_where_its_env_is_not_registered(tmp_path):
    """The graph travels in model_config: the env that defined it need not exist where the module is used."""
    from ray.tune.registry import register_env

    register_env("test/OnlyInTheParent-v0", lambda config: make_env(CARTS["env_id"], config))
    config = PPOConfig().environment("test/OnlyInTheParent-v0", env_config={"num_cartpoles": 3})
    with_factored_model(config, mode="shared", fcnet_hiddens=[8], critic="factored")
    module = module_spec(config, make_env(CARTS["env_id"], {"num_cartpoles": 3})).build()
    module.save_to_path(tmp_path / "module")
    obs = torch.randn(5, 12)
    torch.save(obs, tmp_path / "obs.pt")
    subprocess.run([sys.executable, "-c", RESTORE, str(tmp_path / "module"), str(tmp_path / "obs.pt"),
                    str(tmp_path / "out.pt")], check=True, timeout=300)
    expected = module.forward_inference({Columns.OBS: obs})[Columns.ACTION_DIST_INPUTS]
    torch.testing.assert_close(torch.load(tmp_path / "out.pt"), expected)


def test_a_state_that_does_not_fit_the_module_is_refused():
    masked, _ = build(FactoredPPOModule, **CARTS, mode="masked")
    shared, _ = build(FactoredPPOModule, **CARTS, mode="shared")
    with pytest.raises(ValueError, match="the state does not fit this module"):
        shared.set_state(masked.get_state())  # RLlib's own set_state would load it partly, silently
    inference, _ = build(FactoredPPOModule, **CARTS, mode="masked", inference_only=True)
    inference.set_state(masked.get_state())  # the learner's full state into an env runner's module: the critic is extra
    obs = torch.randn(3, 12)
    torch.testing.assert_close(inference.forward_inference({Columns.OBS: obs})[Columns.ACTION_DIST_INPUTS],
                               masked.forward_inference({Columns.OBS: obs})[Columns.ACTION_DIST_INPUTS])


@pytest.mark.parametrize("module_class", [FactoredDQNModule, FactoredPPOModule])
def test_mode_switches_reach_every_submodule_and_inference_only_modules_start_in_eval(module_class):
    env_id, env_config = ("rllib_factored/BitFlip-v0", {"n_bits": 3}) if module_class is FactoredDQNModule \
        else (CARTS["env_id"], CARTS["env_config"])
    module, _ = build(module_class, env_id, env_config)
    modes = lambda m: {sub.training for sub in m.modules()}  # noqa: E731
    assert modes(module) == {True}
    module.train()  # the mode it is in: nothing to do, nothing changes
    assert modes(module) == {True}
    module.eval()
    assert modes(module) == {False}
    module.train()
    assert modes(module) == {True}
    runner_copy, _ = build(module_class, env_id, env_config, inference_only=True)
    assert modes(runner_copy) == {False}
