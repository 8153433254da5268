"""The IPPC domains through pyRDDLGym: spaces, graphs read from the RDDL, action constraints, the constrained greedy."""

from __future__ import annotations

import itertools
import math
import re
import sys
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
from conftest import REPO
from gymnasium.utils.env_checker import check_env

import rllib_factored  # noqa: F401  (registers the envs)
from rllib_factored.envs import make_env
from rllib_factored.envs.joint_action import ActionConstraint, JointActionCodec
from rllib_factored.envs.rddl import try_instance
from rllib_factored.graphs.graph import FactoredGraph, UnreachedActionWarning
from rllib_factored.models.networks import ComponentValues

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")
SYSADMIN = {"domain": "SysAdmin_MDP_ippc2011", "instance": 1}
OWN = Path(__file__).resolve().parent / "rddl"
sys.path.insert(0, str(REPO / "benchmarks" / "studies"))
from rddl_domains import ippc_domains  # noqa: E402  (the study's list of domains, one home)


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
    """The module with_factored_model builds for SysAdmin: 40,000 exploring and greedy actions, every one valid, and
    exploration moves from none to the most components allowed off their defaults. At epsilon 1 each of the 10
    components is random, so an exploring action is all defaults once in 1,024: 20,000 draws miss it with a chance
    of 3e-9 (5,000 did with 0.8%). The draws are seeded, in a forked RNG that leaves the suite's as it was."""
    from ray.rllib.core.columns import Columns

    from rllib_factored import with_factored_model
    from rllib_factored.algorithms.fast_dqn import FastDQNConfig

    env_config = {"domain": "SysAdmin_MDP_ippc2011", "instance": instance}
    env = make_env("rllib_factored/RDDL-v0", env_config)
    config = with_factored_model(FastDQNConfig().environment("rllib_factored/RDDL-v0", env_config=env_config)
                                 .training(dueling=False, epsilon=[[0, 1.0]]), fcnet_hiddens=[16], dense=dense)
    spec = config.rl_module_spec
    spec.observation_space, spec.action_space, spec.model_config = env.observation_space, env.action_space, config.model_config
    module = spec.build()
    constraint = env.unwrapped.action_constraint
    assert module.action_values.constraint == constraint
    env.observation_space.seed(0)
    obs = torch.as_tensor(np.stack([env.observation_space.sample() for _ in range(20_000)]))
    with torch.random.fork_rng():
        torch.manual_seed(0)
        explored = module.forward_exploration({Columns.OBS: obs}, t=0)[Columns.ACTIONS].numpy()
    greedy = module.forward_inference({Columns.OBS: obs})[Columns.ACTIONS].numpy()
    assert all(constraint.allows(a) for a in np.concatenate([explored, greedy]))
    moved = (explored != np.array(constraint.default)).sum(1)
    assert moved.max() == constraint.max_nondefault and moved.min() == 0


def test_factored_mcts_expands_only_the_valid_joint_actions():
    from rllib_factored.algorithms.factored_mcts import FactoredMCTS, MCTSConfig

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
    from rllib_factored.models.transition_model import TransitionModel, random_transitions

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


def test_a_users_own_domain_with_an_enumerated_fluent_and_actions_with_no_effect():
    """Enumerated state fluents are one-hot groups, enumerated actions one component with a value per object; the
    actions that reach no reward (wave, and dial where WIRED is false) get no parents, named in one warning."""
    files = {"domain": str(OWN / "enum_lights_domain.rddl"), "instance": str(OWN / "enum_lights_instance.rddl")}
    env = rddl(**files)
    check_env(env)
    assert env.state_columns == {"mode___r1": [0, 1, 2], "mode___r2": [3, 4, 5], "lit___r1": [6], "lit___r2": [7]}
    assert env.action_names[:2] == ["dial___r1", "dial___r2"] and list(env.action_space.nvec) == [3, 3, 2, 2, 2, 2]
    graph = env.factored_graph("transition")
    assert graph.parents["next_mode___r1"] == ("mode___r1", "dial___r1") and graph.inputs["mode___r1"] == (0, 1, 2)
    assert graph.parents["next_mode___r2"] == ("mode___r2",)  # WIRED(r2) is false: dial(r2) is folded away
    assert graph.parents["done"] == ()  # no terminal condition: done is a learned constant
    with pytest.warns(UnreachedActionWarning, match="3 action group.*'dial___r2', 'wave___r1', 'wave___r2'$"):
        policy = rddl(**files).factored_graph("policy")
    assert policy.parents["dial___r1"] == ("mode___r1",)
    assert policy.parents["dial___r2"] == policy.parents["wave___r1"] == policy.parents["wave___r2"] == ()
    obs, _ = env.reset(seed=0)
    np.testing.assert_array_equal(obs[:6], [0, 1, 0, 1, 0, 0])  # init-state mode(r1) = @low; r2 at its default
    obs, *_ = env.step(np.array([2, 2, 1, 0, 1, 0]))  # dial both to @high, flip r1's light
    np.testing.assert_array_equal(obs, [0, 0, 1, 1, 0, 0, 1, 0])  # r1 high, r2 unwired (still off), r1 lit
    _, reward, _, _, info = env.step(env.noop_action)
    assert reward == 2.0 and list(info["reward_components"]) == [1.0, 0.0, 1.0, 0.0]  # mode(r1) == @high, lit(r1)


@pytest.mark.parametrize("domain", ["SysAdmin_MDP_ippc2011", "Wildfire_MDP_ippc2014", "AcademicAdvising_MDP_ippc2014",
                                    "CrossingTraffic_MDP_ippc2014", "MarsRover_ippc2023"])
def test_the_graph_read_from_the_lifted_cpfs_holds_every_edge_of_the_grounded_one(domain):
    """What a domain pyRDDLGym cannot ground gets: checked here on domains it can, edge by edge."""
    env = rddl(domain=domain, instance=1)
    grounded, lifted = env.factored_graph("transition"), env._graph_from_lifted_file()
    for name in grounded.observation:
        output = grounded.next(name)
        assert set(grounded.parents[output]) <= set(lifted.parents[output]), output
    assert set().union(*(grounded.parents[r] for r in grounded.rewards)) <= set(lifted.parents["reward0"])
    assert set(grounded.parents["done"]) <= set(lifted.parents["done"])


@pytest.mark.parametrize("domain, message", [("Tamarisk_MDP_ippc2014", "Free parameter <?s>"),
                                             ("PushYourLuck_ippc2018", "Random sampling of type <Discrete>")])
def test_a_domain_the_grounder_cannot_ground_gets_its_graph_from_the_lifted_file(domain, message):
    env = rddl(domain=domain, instance=1)
    with pytest.warns(RuntimeWarning, match=re.escape(f"pyRDDLGym's grounder cannot ground it ({message}")):
        graph = env.factored_graph("transition")
    assert graph.rewards == ("reward0",) and graph.mask().sum() < graph.mask().size
    env.reset(seed=0)
    for _ in range(20):
        _, reward, _, _, info = env.step(env.action_space.sample())
        assert list(info["reward_components"]) == [np.float32(reward)]
    if domain == "PushYourLuck_ippc2018":  # a value is seen once a die that shows it is rolled
        assert {"die-value-seen___1", "roll___d1"} <= set(graph.parents["next_die-value-seen___1"])
        assert "cash-out" in graph.parents["reward0"]


def test_done_reads_the_terminal_condition_where_the_domain_has_one():
    assert rddl(**SYSADMIN).factored_graph("transition").parents["done"] == ()  # ends only at the horizon
    car = rddl(domain="MountainCar_ippc2023", instance=1).factored_graph("transition")
    assert "pos" in car.parents["done"] or any(p.startswith("pos") for p in car.parents["done"])


def test_several_terminal_conditions_are_a_termination_in_parts_each_read_after_the_step():
    """CartPole's two conditions (the cart off the track, the pole past its angle) are two parts, either ending the
    episode; pyRDDLGym checks them on the next state, so each reads that state's parents, the velocity with the
    position. Random steps show it: every step that ends starts inside both limits and lands past one."""
    env = rddl(domain="CartPole_Discrete_gym", instance=0)
    graph = env.factored_graph("transition")
    assert (graph.terminations, graph.ends_when) == (("done0", "done1"), "any")
    assert graph.parents["done0"] == graph.parents["next_pos"] == ("pos", "vel")
    assert graph.parents["done1"] == graph.parents["next_ang-pos"] == ("ang-pos", "ang-vel")
    lifted = env._graph_from_lifted_file()  # what a domain the grounder cannot ground gets: the same here
    assert lifted.terminations == graph.terminations and lifted.parents == graph.parents
    # the reward is 1 a step, so the force reaches the return only through when the episode ends: the policy sees
    # what the termination's parts read, not nothing
    assert not graph.parents["reward0"]
    with warnings.catch_warnings():
        warnings.simplefilter("error", UnreachedActionWarning)
        policy = env.factored_graph("policy")
    assert policy.parents["force-side"] == ("pos", "ang-pos", "vel", "ang-vel")
    assert env.factored_graph("value").parents["reward0"] == ("pos", "ang-pos", "vel", "ang-vel")  # its length
    limits = env.observation_space.high[:2]
    obs, _ = env.reset(seed=0)
    env.action_space.seed(0)
    ends = 0
    for _ in range(1500):
        next_obs, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated:
            assert (np.abs(obs[:2]) <= limits).all() and (np.abs(next_obs[:2]) > limits).any(), (obs, next_obs)
            ends += 1
        obs = env.reset()[0] if terminated or truncated else next_obs
    assert ends >= 20


def test_a_next_value_read_by_another_cpf_stands_for_its_parents():
    """MountainCar's pos' = pos + vel': the position's next value reads the action, through the velocity's."""
    env = rddl(domain="MountainCar_Discrete_gym", instance=0)
    graph = env.factored_graph("transition")
    assert graph.parents["next_pos"] == graph.parents["next_vel"] == ("pos", "vel", "action")
    assert env._graph_from_lifted_file().parents == graph.parents


@pytest.mark.slow
@pytest.mark.parametrize("domain", ippc_domains())
def test_every_ippc_mdp_domain_runs_end_to_end_at_instance_1(domain):
    """Made, both graphs, 200 random steps with finite rewards summing their components, and check_env."""
    found = try_instance(domain, 1)
    assert found["observations"] >= 1 and 0 < found["density"] <= 1
    check_env(rddl(domain=domain, instance=1), skip_render_check=True)


def test_a_mixed_action_is_one_tuple_and_the_factored_policy_has_a_head_of_each_kind():
    """MarsRover's harvest (bool) and power (real) fluents: Tuple((MultiDiscrete, Box)), RLlib's composite
    distribution over a categorical head per discrete component and a Gaussian per real one, each head reading
    only its parents."""
    from gymnasium import spaces
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.columns import Columns

    from rllib_factored import with_factored_model

    env_config = {"domain": "MarsRover_ippc2023", "instance": "1"}
    env = rddl(**env_config)
    assert isinstance(env.action_space, spaces.Tuple)
    assert env.action_names == ["harvest___d1", "harvest___d2", "power-x___d1", "power-x___d2", "power-y___d1",
                                "power-y___d2"]
    # the file's policy graph is dense here (every action reaches the harvest reward); a sparse one shows the masks
    own = env.factored_graph("policy")
    parents = {"harvest___d1": ["mineral-harvested___m1"], "harvest___d2": ["pos-x___d2"],
               "power-x___d1": ["vel-x___d1", "pos-x___d1"], "power-x___d2": ["vel-x___d2"],
               "power-y___d1": ["vel-y___d1", "pos-y___d1"], "power-y___d2": ["pos-y___d2"]}
    graph = FactoredGraph(own.inputs, own.outputs, parents)
    config = with_factored_model(PPOConfig().environment("rllib_factored/RDDL-v0", env_config=env_config),
                                 fcnet_hiddens=[16], graph=graph)
    spec = config.rl_module_spec
    spec.observation_space, spec.action_space, spec.model_config = env.observation_space, env.action_space, \
        config.model_config
    module = spec.build()
    obs = torch.as_tensor(np.stack([env.observation_space.sample().clip(-5, 5) for _ in range(4)]))
    inputs = module.forward_exploration({Columns.OBS: obs})[Columns.ACTION_DIST_INPUTS]
    assert inputs.shape == (4, 2 * 2 + 2 * 4)  # two logits per harvest, then the 4 means and 4 log-stds
    dist = module.get_exploration_action_dist_cls().from_logits(inputs)
    sample = dist.sample()
    assert env.action_space.contains((sample[0][0].numpy(), sample[1][0].numpy().astype(np.float32).clip(-.1, .1)))
    assert dist.logp(sample).shape == (4,) and torch.isfinite(dist.entropy()).all()
    jacobian = torch.autograd.functional.jacobian(module.pi, obs[:1])[0, :, 0]  # (12 inputs to the dist, 9 obs)
    heads = {"harvest___d1": [0, 1], "harvest___d2": [2, 3], **{name: [4 + k, 8 + k] for k, name in
                                                                  enumerate(env.action_names[2:])}}
    for name, rows in heads.items():
        reads = {int(j) for j in torch.nonzero(jacobian[rows])[:, 1]}
        assert reads == set().union(*(graph.inputs[p] for p in parents[name])), name


@pytest.mark.slow
def test_factored_ppo_trains_on_a_mixed_action(ray_session):
    """RLlib 2.60's PPO on MarsRover's Tuple action: sampled, executed, and learned from (the weights move, the
    losses are finite); no wrapper, no flattening."""
    from ray.rllib.algorithms.ppo import PPOConfig

    from rllib_factored import with_factored_model

    config = (PPOConfig().environment("rllib_factored/RDDL-v0",
                                      env_config={"domain": "MarsRover_ippc2023", "instance": "1"})
              .env_runners(num_env_runners=0).training(train_batch_size=200, minibatch_size=100, num_epochs=2)
              .debugging(seed=0))
    algo = with_factored_model(config, fcnet_hiddens=[16]).build_algo()
    try:
        before = {k: v.copy() for k, v in algo.get_module().get_state().items()}
        for _ in range(2):
            result = algo.train()
        learner = result["learners"]["default_policy"]
        assert np.isfinite(learner["policy_loss"]) and np.isfinite(learner["entropy"])
        after = algo.get_module().get_state()
        assert any(not np.allclose(before[k], after[k]) for k in before)
        assert result["env_runners"]["num_env_steps_sampled_lifetime"] >= 400
    finally:
        algo.stop()


def test_factored_dqn_on_wildfire_gives_an_action_that_reaches_no_reward_a_constant_q():
    """Wildfire-1's cut-out on its TARGET cells, which the CPF masks out: no parents in the policy graph, so their
    Q values are the same in every state (the run trains: `rllib benchmark rddl-dqn-wildfire`)."""
    from ray.rllib.core.columns import Columns

    from rllib_factored import with_factored_model
    from rllib_factored.algorithms.fast_dqn import FastDQNConfig

    env_config = {"domain": "Wildfire_MDP_ippc2014", "instance": "1"}
    env = make_env("rllib_factored/RDDL-v0", env_config)
    config = with_factored_model(FastDQNConfig().environment("rllib_factored/RDDL-v0", env_config=env_config)
                                 .training(dueling=False), fcnet_hiddens=[16])
    spec = config.rl_module_spec
    spec.observation_space, spec.action_space, spec.model_config = env.observation_space, env.action_space, \
        config.model_config
    module = spec.build()
    names = env.unwrapped.action_names
    lost = [names.index(n) for n in ("cut-out___x2__y2", "cut-out___x2__y3", "cut-out___x3__y1")]
    obs = torch.as_tensor(np.stack([env.observation_space.sample() for _ in range(64)]))
    q = module.action_values.by_component(module.compute_q_values({Columns.OBS: obs})["qf_preds"])
    assert torch.allclose(q[:, lost], q[:1, lost].expand(64, -1, -1))
    kept = [k for k in range(len(names)) if k not in lost]
    assert not torch.allclose(q[:, kept], q[:1, kept].expand(64, -1, -1))


@pytest.mark.parametrize("domain", ["Wildfire_MDP_ippc2014", "Traffic_MDP_ippc2014", "CooperativeRecon_ippc2018"])
def test_the_policy_graph_is_what_each_action_reaches_action_by_action(domain):
    """policy_graph works by reward (RecSim-3's 9,000 actions in 4 s); it gives what rewards_reached and
    ancestors give for each action on its own."""
    from rllib_factored.graphs.graph import policy_graph

    transition = rddl(domain=domain, instance=1).factored_graph("transition")
    policy = policy_graph(transition)
    for a in transition.action:
        assert set(policy.parents[a]) == set().union(*(transition.ancestors(r) for r in transition.rewards_reached(a)))
