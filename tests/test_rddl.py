"""The IPPC domains through pyRDDLGym: spaces, graphs read from the RDDL, action constraints, the constrained greedy."""

from __future__ import annotations

import itertools
import math
import re

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env

import rllib_factored  # noqa: F401  (registers the envs)
from rllib_factored.envs import make_env
from rllib_factored.envs.joint_action import ActionConstraint, JointActionCodec
from rllib_factored.networks import ComponentValues

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")
SYSADMIN = {"domain": "SysAdmin_MDP_ippc2011", "instance": 1}


def rddl(**config):
    return gym.make("rllib_factored/RDDL-v0", **config).unwrapped


def test_sysadmin_next_running_reads_itself_its_reboot_and_the_computers_connected_to_it():
    env = rddl(**SYSADMIN)
    graph = env.factored_graph("transition")
    connected = {k for k, v in env._non_fluents.items() if k.startswith("CONNECTED___") and v}
    for c in range(1, 11):
        into = {f"running___c{j}" for j in range(1, 11) if f"CONNECTED___c{j}__c{c}" in connected}
        expected = {f"running___c{c}", f"reboot___c{c}"} | into
        assert set(graph.parents[f"next_running___c{c}"]) == expected, c
    assert any(len(graph.parents[f"next_running___c{c}"]) > 2 for c in range(1, 11))  # the neighbours are read
    # the reward splits into its terms: running(c) and the reboot cost of c, each reading its own fluent
    assert graph.n_rewards == 20 and {tuple(graph.parents[r]) for r in graph.rewards} == \
        {(f"running___c{c}",) for c in range(1, 11)} | {(f"reboot___c{c}",) for c in range(1, 11)}


@pytest.mark.parametrize("domain", ["SysAdmin_MDP_ippc2011", "Traffic_MDP_ippc2014", "AcademicAdvising_MDP_ippc2014",
                                    "GameOfLife_MDP_ippc2011", "Elevators_MDP_ippc2011", "SkillTeaching_MDP_ippc2014",
                                    "CrossingTraffic_MDP_ippc2014", "Reservoir_ippc2023", "PowerGen_ippc2023"])
def test_domains_pass_check_env_and_their_reward_components_sum_to_the_reward(domain):
    env = rddl(domain=domain, instance=1)
    check_env(env)
    graph = env.factored_graph("transition")
    assert graph.n_obs == env.observation_space.shape[0] and graph.n_rewards >= 1
    assert graph.mask().sum() < graph.mask().size  # the file's graph is sparser than dense
    env.reset(seed=3)
    for _ in range(200):
        _, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert info["reward_components"].shape == (graph.n_rewards,)
        assert np.isclose(info["reward_components"].sum(), reward, atol=1e-3 * max(1.0, abs(reward)))
        if terminated or truncated:
            env.reset()


def test_a_users_own_files_and_the_projects_raised_limit_instance():
    from rddlrepository.core.manager import RDDLRepoManager

    problem = RDDLRepoManager(rebuild=False).get_problem("SysAdmin_MDP_ippc2011")
    own = rddl(domain=problem.get_domain(), instance=problem.get_instance("1"))
    assert own.factored_graph("transition") == rddl(**SYSADMIN).factored_graph("transition")
    assert rddl(domain="SysAdmin_MDP_ippc2011", instance="1-half").action_constraint.max_nondefault == 5


def test_bad_domains_and_instances_are_named():
    with pytest.raises(ValueError, match="'SysAdmin_ippc2011' is neither a file nor a rddlrepository problem"):
        rddl(domain="SysAdmin_ippc2011")
    with pytest.raises(ValueError, match=re.escape("'instance' '99': SysAdmin_MDP_ippc2011 has instances")):
        rddl(domain="SysAdmin_MDP_ippc2011", instance=99)
    with pytest.raises(ValueError, match="is a POMDP"):
        rddl(domain="SysAdmin_POMDP_ippc2011", instance=1)
    with pytest.raises(ValueError, match="no file"):
        rddl(domain="/nowhere/domain.rddl", instance="/nowhere/instance.rddl")


def test_no_invalid_action_reaches_the_simulator():
    """10,000 uniformly random steps under max-nondef-actions 1: each repaired to a valid one (pyRDDLGym raises on
    any other), and what ran is reported."""
    env = rddl(**SYSADMIN)
    env.reset(seed=0)
    repaired = 0
    for _ in range(10_000):
        action = env.action_space.sample()
        _, _, terminated, truncated, info = env.step(action)
        executed = info["executed_action"]
        assert env.action_constraint.allows(executed)
        repaired += not np.array_equal(executed, action)
        assert all(executed[k] == action[k] for k in np.flatnonzero(executed))  # kept components keep their value
        if terminated or truncated:
            env.reset()
    assert repaired > 9_000  # a random action of 10 bits is almost never within one reboot


def test_the_ordinary_joint_action_lists_only_the_valid_joint_actions():
    assert make_env("rllib_factored/RDDL-v0", {**SYSADMIN, "joint_action": True}).action_space.n == 11
    half = make_env("rllib_factored/RDDL-v0", {"domain": "SysAdmin_MDP_ippc2011", "instance": "1-half",
                                                "joint_action": True})
    assert half.action_space.n == sum(math.comb(10, r) for r in range(6))  # 638 of 1,024
    table = half.codec.table()
    assert all(half.unwrapped.action_constraint.allows(row) for row in table)
    assert np.array_equal(half.codec.encode(table), np.arange(len(table)))


@pytest.mark.parametrize("nvec, m", [((2, 2, 2, 2), 1), ((3, 2, 4), 2), ((2,) * 6, 3), ((3, 3, 3), 1)])
def test_the_constrained_greedy_is_the_best_valid_joint_action(nvec, m):
    """Brute force: over every valid joint action, the additive Q's best is the one the per-component rule picks."""
    generator = torch.Generator().manual_seed(0)
    default = tuple(int(torch.randint(0, n, (), generator=generator)) for n in nvec)
    constraint = ActionConstraint(default, m)
    values = ComponentValues(nvec, constraint)
    table = torch.as_tensor(JointActionCodec(nvec, constraint).table())
    for _ in range(50):
        q = torch.randn(8, sum(nvec), generator=generator)
        greedy = values.greedy(q)
        best = torch.stack([values.of(q, row.expand(8, -1)) for row in table], -1).max(-1).values
        torch.testing.assert_close(values.of(q, greedy), best)
        assert all(constraint.allows(a) for a in greedy.numpy())
        explored = values.explore(greedy, 0.9)
        assert all(constraint.allows(a) for a in explored.numpy())
    assert not all(constraint.allows(a) for a in itertools.product(*map(range, nvec)))  # it does constrain


def test_a_policy_gradient_module_is_refused_where_the_env_limits_concurrent_actions():
    from ray.rllib.algorithms.ppo import PPOConfig

    from rllib_factored import with_factored_model

    config = PPOConfig().environment("rllib_factored/RDDL-v0", env_config=SYSADMIN)
    with pytest.raises(ValueError, match="allows at most 1 action components off their defaults"):
        with_factored_model(config)


@pytest.mark.parametrize("instance, dense", [("1", False), ("1-half", False), ("1-half", True)])
def test_the_dqn_modules_acting_keeps_to_the_constraint(instance, dense):
    """The module with_factored_model builds for SysAdmin: 10,000 exploring and greedy actions, every one valid, and
    exploration does move components off their defaults."""
    from ray.rllib.core.columns import Columns

    from rllib_factored import with_factored_model
    from rllib_factored.fast_dqn import FastDQNConfig

    env_config = {"domain": "SysAdmin_MDP_ippc2011", "instance": instance}
    env = make_env("rllib_factored/RDDL-v0", env_config)
    config = with_factored_model(FastDQNConfig().environment("rllib_factored/RDDL-v0", env_config=env_config)
                                 .training(dueling=False, epsilon=[[0, 1.0]]), fcnet_hiddens=[16], dense=dense)
    spec = config.rl_module_spec
    spec.observation_space, spec.action_space, spec.model_config = env.observation_space, env.action_space, config.model_config
    module = spec.build()
    constraint = env.unwrapped.action_constraint
    assert module.action_values.constraint == constraint
    obs = torch.as_tensor(np.stack([env.observation_space.sample() for _ in range(5_000)]))
    explored = module.forward_exploration({Columns.OBS: obs}, t=0)[Columns.ACTIONS].numpy()
    greedy = module.forward_inference({Columns.OBS: obs})[Columns.ACTIONS].numpy()
    assert all(constraint.allows(a) for a in np.concatenate([explored, greedy]))
    moved = (explored != np.array(constraint.default)).sum(1)
    assert moved.max() == constraint.max_nondefault and moved.min() == 0


def test_factored_mcts_expands_only_the_valid_joint_actions():
    from rllib_factored.factored_mcts import FactoredMCTS, MCTSConfig

    cfg = MCTSConfig.from_dict({"env": "rllib_factored/RDDL-v0",
                                "env_config": {"domain": "SysAdmin_MDP_ippc2011", "instance": "1-half"}})
    env, codec, graph = FactoredMCTS.env_and_graph(cfg)
    assert codec.size == 638 and all(env.unwrapped.action_constraint.allows(a) for a in codec.table())
    assert graph == env.unwrapped.factored_graph("transition")


def test_the_noop_action_is_every_fluent_at_its_rddl_default():
    """What the IPPC's noop baseline plays (benchmarks/studies/rddl_scores.py): discrete or real."""
    sysadmin = rddl(**SYSADMIN)
    np.testing.assert_array_equal(sysadmin.noop_action, sysadmin.action_constraint.default)
    assert sysadmin.action_space.contains(sysadmin.noop_action) and not sysadmin.noop_action.any()
    powergen = rddl(domain="PowerGen_ippc2023", instance="1")
    assert powergen.noop_action.dtype == np.float32 and powergen.action_space.contains(powergen.noop_action)
    powergen.reset(seed=0)
    _, _, _, _, info = powergen.step(powergen.noop_action)
    np.testing.assert_array_equal(info["executed_action"], powergen.noop_action)


def test_the_transition_model_learns_a_fluent_the_file_overwrites():
    """PowerGen's ``prevProd'(?p) = curProd(?p)``: the file's graph has no edge from prevProd to its next value, so
    the model learns that value as a level (from the action) rather than as a change (which would read prevProd).
    Learned as a change it was no better than the mean (relative error 1.02); as a level, 0.004."""
    from rllib_factored.transition_model import TransitionModel, random_transitions

    graph, x, y = random_transitions("rllib_factored/RDDL-v0", 1500, seed=0, domain="PowerGen_ippc2023", instance="1")
    overwritten = [graph.inputs[g][0] for g in ("prevProd___p1", "prevProd___p2")]
    assert not graph.carried()[overwritten].any() and graph.carried()[graph.inputs["temperature"]].all()
    torch.manual_seed(0)
    model = TransitionModel(graph, (64, 64))
    model.set_normalisation(x[:1000], y[:1000])
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-3)
    generator = torch.Generator().manual_seed(0)
    xt, yt = torch.as_tensor(x[:1000]), torch.as_tensor(y[:1000])
    for _ in range(1500):
        batch = torch.randint(0, 1000, (64,), generator=generator)
        loss = model.loss(xt[batch], yt[batch])
        optimizer.zero_grad(), loss.backward(), optimizer.step()
    predicted, _, _ = model.predict(torch.as_tensor(x[1000:]))
    truth = y[1000:, overwritten]
    relative = ((predicted.numpy()[:, overwritten] - truth) ** 2).mean(0) / truth.var(0)
    assert (relative < 0.05).all(), relative
