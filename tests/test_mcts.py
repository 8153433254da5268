"""Factored MCTS: the search itself, the factored model's advantage, and the trainer end to end."""

import dataclasses
import json
import warnings

import gymnasium as gym
import numpy as np
import pytest
import torch
from conftest import EXAMPLES
from hypothesis import given, settings
from hypothesis import strategies as st

import rllib_factored  # noqa: F401
from rllib_factored.algorithms.factored_mcts import FactoredMCTS, MCTSConfig
from rllib_factored.algorithms.uct import Node, SearchModel, search, search_drawn, simulator
from rllib_factored.envs.joint_action import JointActionCodec
from rllib_factored.envs.multi_cartpole import MultiCartPoleEnv
from rllib_factored.graphs.graph import transition_graph
from rllib_factored.models.nn import MODES
from rllib_factored.models.transition_model import TransitionModel, random_transitions


def episode_return(env, policy, seed):
    obs, _ = env.reset(seed=seed)
    total, done = 0.0, False
    while not done:
        obs, reward, terminated, truncated, _ = env.step(policy(obs))
        total, done = total + reward, terminated or truncated
    return total


def test_search_with_the_true_simulator_balances_multicartpole_2():
    env = gym.make("rllib_factored/MultiCartPole-v0", num_cartpoles=2)
    joint = np.array([[0, 0], [0, 1], [1, 0], [1, 1]], np.float32)
    rng = np.random.default_rng(0)
    model = simulator(env.unwrapped.simulate, joint)
    planned = episode_return(env, lambda o: joint[search(o, model, len(joint), 40, 8, 0.9, 6.4, rng)[0]].astype(int), 0)
    env.action_space.seed(0)
    random = np.mean([episode_return(env, lambda o: env.action_space.sample(), s) for s in range(20)])
    assert planned > 4 * random and planned > 150, (planned, random)


def counting_model(calls, joint, per_call=False):
    """A deterministic model of 3 binary pushes, as the search asks it, that records each call (its kind, its
    rows): the reward is the number of pushes (and a tenth of the state's first entry), the obs moves by it, and
    terminates past 4."""
    def model(obs, actions):
        reward = actions.sum(1) + obs[:, 0] / 10
        return obs + actions.sum(1, keepdims=True), reward, obs[:, 0] + actions.sum(1) > 4

    inner = simulator(model, joint)

    def expand(obs):
        calls.append(("expand", 1))
        return inner.expand(obs)

    def step(obs, joints):
        calls.append(("step", len(obs)))
        return inner.step(obs, joints)
    return SearchModel(expand, step, per_call=per_call)


def test_rollouts_that_try_the_roots_untried_actions_run_as_one_wave():
    calls = []
    joint = JointActionCodec([2, 2, 2]).table().astype(np.float32)
    action, root = search(np.zeros(2, np.float32), counting_model(calls, joint), len(joint), rollouts=6,
                          depth=2, gamma=0.9, ucb_constant=1.0, rng=np.random.default_rng(0))
    # the root expanded, then the 6 rollouts' second level asked for in one call of 6 rows
    assert calls == [("expand", 1), ("step", 6)]
    assert sorted(root.n) == [0, 0, 1, 1, 1, 1, 1, 1] and root.visits == 6
    for a, child in root.children.items():  # each fresh child asked for the one child its path took
        assert child.next_obs is None and len(child.known) == 1 and child.visits == 1


def test_a_node_visited_again_is_expanded_once_and_returns_are_backed_up_exactly():
    calls = []
    joint = JointActionCodec([2, 2, 2]).table().astype(np.float32)
    gamma = 0.9
    action, root = search(np.zeros(2, np.float32), counting_model(calls, joint), len(joint), rollouts=60,
                          depth=3, gamma=gamma, ucb_constant=1.0, rng=np.random.default_rng(0))
    assert root.visits == 60 and joint[action].tolist() == [1, 1, 1]  # the most pushes: the most reward

    def check(node: Node) -> int:
        """Each action's value is n times its reward plus gamma times what its child's visits returned; counts the
        node's expansions."""
        expansions = node.next_obs is not None
        assert not (expansions and node.known)  # an expanded node keeps no single children besides
        for a in np.flatnonzero(node.n):
            _, reward, _ = node.outcome(a)
            child = node.children.get(a)
            below = child.w.sum() if child is not None else 0.0
            assert node.w[a] == pytest.approx(node.n[a] * reward + gamma * below)
            if child is not None:
                assert child.visits <= node.n[a]
                expansions += check(child)
        return expansions

    expansions = check(root)
    assert calls.count(("expand", 1)) == expansions  # a node is expanded once however often it is visited
    # more rollouts than root actions: later rollouts come back to the first wave's nodes, so every node is
    # expanded when first needed, none asked for one child
    assert {kind for kind, _ in calls} == {"expand"}
    assert len(calls) < 60 * 2  # far fewer calls than rollouts times levels: a revisited node is not asked again


def test_a_wave_wider_than_the_rollouts_after_it_asks_each_node_only_for_the_children_its_paths_take():
    """GameOfLife-10's case: 50 rollouts over 31 actions leave 19 after the first wave, too few to visit each child
    of a first-level node, so no node below the root is expanded, nor its unvisited children valued past the leaf."""
    joint = JointActionCodec([2, 2, 2]).table().astype(np.float32)  # 8 actions
    for rollouts, whole in ((10, False), (15, True)):  # 1 + 2 < 8 children; 1 + 7 = 8
        calls = []
        _, root = search(np.full(2, -100, np.float32), counting_model(calls, joint), len(joint),  # no termination
                         rollouts=rollouts, depth=2, gamma=0.9, ucb_constant=1.0, rng=np.random.default_rng(0), leaf_steps=3)
        assert root.visits == rollouts
        below = list(root.children.values())
        assert all((child.next_obs is not None) == whole for child in below)
        if whole:
            assert calls.count(("expand", 1)) == 1 + len(joint)
        else:
            # the root, then the wave's 8 second-level children and 3 leaf steps of 8 rows; then each later rollout
            # one child and its 3 leaf steps, a row each
            assert calls == [("expand", 1), ("step", 8)] + [("step", 8)] * 3 + [("step", 1)] * 4 * (rollouts - 8)
            assert sum(len(child.known) for child in below) == rollouts
            for child in below:  # each child asked for counted once per visit, and valued once past the leaf
                assert set(child.leaf) == set(child.known) and child.visits == child.n.sum()


def test_a_model_that_costs_per_call_expands_a_node_a_later_rollout_comes_back_to():
    """The ordinary NN's case on GameOfLife-10 (a row costs what a node's 31 do): after the wave asked each node for
    one child, a rollout that comes back to one expands it and values its other 7 leaves, 4 calls, after which the
    node costs nothing; asked child by child, each later visit made 4 calls of a row. The children and leaf values
    drawn before stay as drawn."""
    joint = JointActionCodec([2, 2, 2]).table().astype(np.float32)
    wave = [("expand", 1), ("step", 8)] + [("step", 8)] * 3
    kept = {}
    for per_call in (False, True):
        calls = []
        _, root = search(np.full(2, -100, np.float32), counting_model(calls, joint, per_call=per_call), len(joint),
                         rollouts=14, depth=2, gamma=0.9, ucb_constant=1.0, rng=np.random.default_rng(0),
                         leaf_steps=3)
        assert root.visits == 14 and calls[:5] == wave
        expanded = [child for child in root.children.values() if child.next_obs is not None]
        if per_call:
            assert calls[5:] == ([("expand", 1)] + [("step", 7)] * 3) * len(expanded) and 0 < len(expanded) < 8
            assert all(set(child.leaf) == set(range(8)) for child in expanded)
            assert all(child.visits == 1 for child in root.children.values() if child.next_obs is None)
        else:
            assert not expanded and calls[5:] == [("step", 1)] * 4 * 6
        kept[per_call] = len(calls)
    assert kept[True] < kept[False]
    # a model whose draws differ call to call (a step pays half a point more than an expansion): each child's
    # reward is the one its rollouts backed up, the child asked for in the wave's draw included
    base = counting_model([], joint, per_call=True)
    drawing = SearchModel(base.expand, lambda obs, joints: (lambda o, r, d: (o, r + 0.5, d))(*base.step(obs, joints)),
                          per_call=True)
    _, root = search(np.full(2, -100, np.float32), drawing, len(joint), rollouts=14, depth=2, gamma=0.9,
                     ucb_constant=1.0, rng=np.random.default_rng(0), leaf_steps=3)
    for child in (c for c in root.children.values() if c.next_obs is not None):
        for a in np.flatnonzero(child.n):
            assert child.w[a] == pytest.approx(child.n[a] * (child.rewards[a] + 0.9 * child.leaf[a]))


def test_drawing_each_visit_anew_ranks_a_stochastic_simulators_actions_by_their_mean():
    """Action 0 pays 1; action 1 pays 3 a quarter of the time (mean 0.75). Keeping each child's first draw ranks
    action 1 by that one draw, so a quarter of the searches take it; drawing anew averages the draws."""
    draws = np.random.default_rng(123)

    def model(obs, actions):
        lucky = draws.random(len(obs)) < 0.25
        return obs, np.where(actions[:, 0] == 0, 1.0, 3.0 * lucky), np.zeros(len(obs), bool)

    joint = np.array([[0], [1]], np.float32)
    picks = {}
    for name, searching in (("kept", search), ("drawn", search_drawn)):
        picks[name] = sum(searching(np.zeros(1, np.float32), simulator(model, joint), 2, rollouts=100, depth=1, gamma=0.9,
                                    ucb_constant=1.0, rng=np.random.default_rng(seed))[0] for seed in range(200))
    assert picks["kept"] > 30 and picks["drawn"] < 10, picks  # of 200 searches, action 1 taken


def fitted(graph, x, y, hidden, steps, batch, lr) -> TransitionModel:
    """A transition model over ``graph`` fit to transitions ``(x, y)`` by ``steps`` Adam steps, seeded."""
    torch.manual_seed(0)
    model = TransitionModel(graph, hidden)
    model.set_normalisation(x, y)
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    gen = torch.Generator().manual_seed(0)
    xt, yt = torch.as_tensor(x), torch.as_tensor(y)
    for _ in range(steps):
        rows = torch.randint(0, len(x), (batch,), generator=gen)
        loss = model.loss(xt[rows], yt[rows])
        opt.zero_grad(), loss.backward(), opt.step()
    return model


def test_factored_model_beats_the_dense_one_on_held_out_multicartpole_4():
    graph, x, y = random_transitions("rllib_factored/MultiCartPole-v0", 1500, seed=0, num_cartpoles=4)
    train, test = slice(0, 500), slice(500, None)
    losses = {}
    for name, g in (("factored", graph), ("dense", graph.dense())):
        model = fitted(g, x[train], y[train], (100, 100), steps=600, batch=64, lr=5e-4)
        with torch.no_grad():
            losses[name] = float(model.loss(torch.as_tensor(x[test]), torch.as_tensor(y[test])))
    assert losses["factored"] < 0.8 * losses["dense"], losses


def test_config_errors_name_the_key():
    with pytest.raises(ValueError, match=r"FactoredMCTS config: unknown key\(s\) \['rollout'\]; did you mean 'rollouts'"):
        MCTSConfig.from_dict({"rollout": 5})
    with pytest.raises(ValueError, match="'dense' must be true or false, got 'yes'"):
        MCTSConfig.from_dict({"dense": "yes"})
    with pytest.raises(ValueError, match="'gamma' must be a number in \\[0, 1\\]"):
        MCTSConfig.from_dict({"gamma": 1.5})
    with pytest.raises(ValueError, match="'search_depth' must be a positive int"):
        MCTSConfig.from_dict({"search_depth": 0})
    with pytest.raises(ValueError, match="key 'horizon' is now 'search_depth'"):
        MCTSConfig.from_dict({"horizon": 2})
    with pytest.raises(ValueError, match="'draw_each_visit' draws a simulator's outcomes anew, and 'model' is learned"):
        MCTSConfig.from_dict({"draw_each_visit": True})


def test_a_users_graph_without_an_identity_edge_is_named_before_training():
    own = MultiCartPoleEnv(2).factored_graph("transition")
    dropped = dataclasses.replace(own, parents={**own.parents, "next_cart1": ["push1"]})
    config = {"env": "rllib_factored/MultiCartPole-v0", "env_config": {"num_cartpoles": 2}}
    with pytest.warns(UserWarning, match=r"no identity edge next_g <- g for \['cart1'\]"):
        FactoredMCTS.check_config(MCTSConfig.from_dict({**config, "graph": dropped.to_dict()}))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        FactoredMCTS.check_config(MCTSConfig.from_dict({**config, "graph": own.to_dict()}))


def test_the_search_takes_8192_joint_actions():
    """2^13 children, refused before waves (every visited node was expanded): a searched step now costs one
    expansion, the root's."""
    trainer = FactoredMCTS(config={"env": "rllib_factored/BitFlip-v0", "env_config": {"n_bits": 13},
                                   "warmup_steps": 20, "env_steps_per_iteration": 30, "updates_per_iteration": 5,
                                   "rollouts": 50, "batch_size": 16})
    calls = []
    expand = trainer.search_model.expand
    trainer.search_model = SearchModel(lambda obs: calls.append(1) or expand(obs), trainer.search_model.step)
    result = trainer.train()
    trainer.stop()
    assert len(calls) == 10 and np.isfinite(result["search_time_per_step_s"])  # 10 searched steps, one expansion each


def test_a_joint_action_too_large_to_enumerate_is_refused():
    with pytest.raises(ValueError, match="has 131,072 \\(2 x 2 x 2 x 2 x 2 x 2 x 2 x 2 x 2 x 2 x 2 x 2 x 2 x 2 x 2 x 2 x 2\\), over the 65,536"):
        FactoredMCTS(config={"env": "rllib_factored/BitFlip-v0", "env_config": {"n_bits": 17}})


def test_the_held_out_loss_is_in_units_frozen_from_warmup():
    config = {"env_config": {"num_cartpoles": 2}, "env_steps_per_iteration": 50, "updates_per_iteration": 5,
              "warmup_steps": 100, "rollouts": 3, "seed": 0}
    trainer = FactoredMCTS(config=config)
    trainer.train(), trainer.train()
    frozen = [t.clone() for t in trainer.loss_scale]
    first = trainer.model.target_scale(*(a[:90] for a in trainer.train_data.arrays()))  # the 90 warmup rows
    assert all(torch.equal(a, b) for a, b in zip(frozen, first))
    trainer.train()  # refits the model's normalisation on more data; the loss's units stay
    assert all(torch.equal(a, b) for a, b in zip(trainer.loss_scale, frozen))
    assert not torch.equal(trainer.model.out_std, frozen[1])
    inputs, targets = (torch.as_tensor(a) for a in trainer.held_out.arrays())
    with torch.no_grad():
        by_hand = trainer.model.loss(inputs, targets, scale=frozen)
    assert trainer._held_out_loss() == pytest.approx(float(by_hand))


def test_trainer_reports_and_restores_from_its_checkpoint(tmp_path):
    config = {"env_config": {"num_cartpoles": 2}, "env_steps_per_iteration": 60, "updates_per_iteration": 20,
              "warmup_steps": 30, "rollouts": 5, "seed": 1}
    trainer = FactoredMCTS(config=config)
    result = trainer.train()
    assert result["num_env_steps_sampled_lifetime"] == 60 and np.isfinite(result["model_loss_held_out"])
    assert result["search_time_per_step_s"] > 0
    path = trainer.save(str(tmp_path / "ckpt"))
    expected = trainer.model.state_dict()
    restored = FactoredMCTS(config=config)
    restored.restore(path)
    assert restored.steps == 60 and restored.returns == trainer.returns
    for key, value in expected.items():
        torch.testing.assert_close(restored.model.state_dict()[key], value)
    assert restored.train()["num_env_steps_sampled_lifetime"] == 120
    # a checkpoint of a model of another shape (as one made before Multi-CartPole's termination in parts, one done)
    # is named, not loaded
    one_done = MultiCartPoleEnv(2).factored_graph("transition").single_termination().to_dict()
    old = FactoredMCTS(config={**config, "graph": one_done})
    old.train()
    with pytest.raises(ValueError, match=r"factored_mcts.pt' holds a model of another shape .* not loaded \(size mis"):
        restored.restore(old.save(str(tmp_path / "old")))
    trainer.stop(), restored.stop(), old.stop()


def test_a_run_interrupted_and_resumed_is_the_uninterrupted_run(tmp_path):
    # interrupted mid-episode (60 steps, 2 cartpoles), after warmup: the running episode, the RNGs, the replay and
    # the loss units all travel in the checkpoint, so the rest of the run is the same number for number
    config = {"env_config": {"num_cartpoles": 2}, "env_steps_per_iteration": 30, "updates_per_iteration": 5,
              "warmup_steps": 40, "rollouts": 3, "seed": 2}
    keys = ("num_env_steps_sampled_lifetime", "model_loss_held_out")
    whole = FactoredMCTS(config=config)
    whole.train(), whole.train()
    checkpoint = whole.save(str(tmp_path / "at-2"))
    rest = [whole.train() for _ in range(3)]
    resumed = FactoredMCTS(config=config)
    resumed.restore(checkpoint)
    again = [resumed.train() for _ in range(3)]
    for a, b in zip(rest, again):
        assert [a[k] for k in keys] == [b[k] for k in keys]
        assert a["env_runners"] == b["env_runners"]
    assert resumed.returns == whole.returns and len(whole.returns) > 0
    whole.stop(), resumed.stop()


def test_rllib_train_runs_factored_mcts_from_a_tuned_example(tmp_path, cli):
    out = cli("train", "-f", EXAMPLES / "mcts_cartpole.yaml", "--storage-path", tmp_path,
              "--stop", '{"training_iteration": 2}',
              "--config", json.dumps({"env_config": {"num_cartpoles": 2}, "seed": 0, "dense": False,
                                      "env_steps_per_iteration": 50, "updates_per_iteration": 10,
                                      "warmup_steps": 50, "rollouts": 5}))
    assert out.returncode == 0, out.stderr[-3000:]
    # the file's two experiments (2-4 and 8 cartpoles, whose rollouts differ), narrowed to one trial each
    assert len([line for line in out.stdout.splitlines() if " iter " in line]) == 4
    assert "mcts-cartpole-8: 1 trial(s), 0 failed" in out.stdout
    (trial,) = [p for p in (tmp_path / "mcts-cartpole").iterdir() if p.is_dir()]
    rows = [json.loads(line) for line in (trial / "result.json").read_text().splitlines()]
    assert rows[-1]["num_env_steps_sampled_lifetime"] == 100 and "model_loss_held_out" in rows[-1]
    (checkpoint,) = trial.glob("checkpoint_*")  # Tune's checkpoint at the end: a sweep resumes from it
    params = json.loads((trial / "params.json").read_text())
    restored = FactoredMCTS(config=params)
    restored.restore(str(checkpoint))
    assert restored.steps == 100 and restored.train()["num_env_steps_sampled_lifetime"] == 150
    restored.stop()


@pytest.mark.slow
def test_tune_runs_the_trainer_by_its_registered_name(ray_session, tmp_path):
    from ray import tune

    config = {"env_config": {"num_cartpoles": 2}, "env_steps_per_iteration": 40, "updates_per_iteration": 2,
              "warmup_steps": 40, "rollouts": 2, "seed": tune.grid_search([0, 1])}
    results = tune.Tuner("FactoredMCTS", param_space=config, run_config=tune.RunConfig(
        storage_path=str(tmp_path), stop={"training_iteration": 1}, verbose=0)).fit()
    assert not results.errors and [r.metrics["num_env_steps_sampled_lifetime"] for r in results] == [40, 40]


@st.composite
def transition_graphs(draw):
    """A random transition graph, with a block of no action parent and a block of every action forced in."""
    n_obs, n_act = draw(st.integers(1, 4)), draw(st.integers(1, 4))
    obs = {f"s{k}": [k] for k in range(n_obs)}
    act = {f"a{k}": [k] for k in range(n_act)}
    some = lambda: draw(st.lists(st.sampled_from([*obs, *act]), min_size=1, unique=True))
    next_parents = {name: some() for name in obs}
    next_parents["s0"] = ["s0"]  # no action parent
    rewards = {f"r{k}": some() for k in range(draw(st.integers(1, 3)))}
    everything = [*obs, *act]  # done, or one of its parts, reads every action
    return transition_graph(obs, act, next_parents, rewards,
                            {"end0": some(), "end1": everything} if draw(st.booleans()) else everything)


@pytest.mark.parametrize("mode", MODES)
@settings(max_examples=30, deadline=None)
@given(graph=transition_graphs(), nvec=st.lists(st.integers(2, 3), min_size=4, max_size=4), seed=st.integers(0, 99))
def test_a_nodes_children_block_by_block_are_its_children_row_by_row(mode, graph, nvec, seed):
    torch.manual_seed(seed)
    model = TransitionModel(graph, (6,), mode)
    n_act = graph.n_inputs - graph.n_obs
    rng = np.random.default_rng(seed)
    model.set_normalisation(rng.normal(size=(50, graph.n_inputs)).astype(np.float32),
                            rng.normal(size=(50, graph.single_termination().n_outputs)).astype(np.float32))
    joint = torch.as_tensor(JointActionCodec(nvec[:n_act]).table(), dtype=torch.float32)
    obs = torch.as_tensor(rng.normal(size=graph.n_obs), dtype=torch.float32)
    plan = model.expansion(joint)
    by_block = model.children(obs, joint, plan)
    by_row = model.predict(torch.cat([obs.expand(len(joint), -1), joint], 1))
    for fast, slow in zip(by_block, by_row):
        torch.testing.assert_close(fast, slow, rtol=1e-5, atol=1e-5)
    rows = [len(r) for r in plan.rows]
    assert min(rows) == 1 and max(rows) == len(joint)  # the block of no action parent, the one of every action


@settings(max_examples=30, deadline=None)
@given(graph=transition_graphs(), seed=st.integers(0, 99))
def test_each_predicted_next_state_reads_its_graph_parents_and_no_other_input(graph, seed):
    """The made.py test for the model as MCTS uses it, decoding included: a next-state entry without the identity
    edge ``next_g <- g`` is learned as a level, so its prediction does not read g either (the residual would)."""
    torch.manual_seed(seed)
    model = TransitionModel(graph, (8,))
    rng = np.random.default_rng(seed)
    model.set_normalisation(rng.normal(size=(50, graph.n_inputs)).astype(np.float32),
                            rng.normal(size=(50, graph.single_termination().n_outputs)).astype(np.float32))
    x = torch.as_tensor(rng.normal(size=(5, graph.n_inputs)), dtype=torch.float32)
    jacobian = torch.autograd.functional.jacobian(lambda v: model._decode(v, model(v))[0], x)  # (5, n_obs, 5, in)
    reads = jacobian.abs().sum((0, 2)) > 0                                                      # (n_obs, n_inputs)
    allowed = torch.as_tensor(graph.mask()[:graph.n_obs], dtype=torch.bool)
    assert not (reads & ~allowed).any()
    for g in graph.observation:
        i = graph.inputs[g][0]
        assert bool(reads[i, i]) == (g in graph.parents[graph.next(g)]) == bool(model.carried[i]), g


def test_expanding_eight_cartpoles_evaluates_24_block_rows_with_a_termination_per_cart_and_280_with_one():
    graph = MultiCartPoleEnv(8).factored_graph("transition")
    joint = torch.as_tensor(JointActionCodec([2] * 8).table(), dtype=torch.float32)
    # cart k's fall reads what its next state reads: one block of 2 rows (push k), a reward of 1, per cart
    assert TransitionModel(graph).expansion(joint).evaluated == 8 * 2 + 8 * 1
    # one done reading every cart and push runs on all 256 joint actions, as the dense model does
    assert TransitionModel(graph.single_termination()).expansion(joint).evaluated == 8 * 2 + 8 * 1 + 1 * 256
    assert TransitionModel(graph.dense()).expansion(joint).evaluated == 256


@pytest.mark.parametrize("ends_when", ["any", "all"])
def test_a_termination_in_parts_combines_its_parts_each_reading_only_its_parents(ends_when):
    """The made.py test for the termination's parts, and their combination checked by hand: P(end) is
    1 - prod(1 - p_k) where any part ends an episode, prod(p_k) where all must."""
    graph = transition_graph({"s0": [0], "s1": [1], "s2": [2]}, {"a0": [0], "a1": [1]},
                             {"s0": ["s0", "a0"], "s1": ["s1", "a1"], "s2": ["s2"]}, {"r": ["s0", "s1"]},
                             {"end0": ["s0", "a0"], "end1": ["s1"], "end2": ["s2", "a1"]}, ends_when=ends_when)
    torch.manual_seed(0)
    model = TransitionModel(graph, (8,))
    x = torch.randn(6, graph.n_inputs)
    p = torch.sigmoid(model(x)[:, model.n_values:])
    ends = 1 - (1 - p).prod(1) if ends_when == "any" else p.prod(1)
    torch.testing.assert_close(torch.sigmoid(model.termination_logit(model(x))), ends)
    for k, part in enumerate(graph.terminations):
        grad = torch.autograd.functional.jacobian(lambda v: model(v)[:, model.n_values + k], x).abs().sum((0, 1))
        assert (grad > 0).tolist() == graph.mask()[graph.outputs[part][0]].astype(bool).tolist(), part
    # a single termination output is its own logit, unchanged
    single = TransitionModel(graph.single_termination(), (8,))
    torch.testing.assert_close(single.termination_logit(single(x)), single(x)[:, -1])


def test_a_termination_per_cartpole_learns_when_four_cartpoles_are_down_better_than_one_done():
    """Multi-CartPole ends when every cartpole is down. Only that is observed; each cartpole's part trains through
    the product, and it learns the end far better than one done reading everything (held-out cross-entropy
    0.010 against 0.069 and recall 0.93 against 0.19 when this was written)."""
    graph, x, y = random_transitions("rllib_factored/MultiCartPole-v0", 12000, seed=0, num_cartpoles=4)
    assert graph.terminations == ("down0", "down1", "down2", "down3") and graph.ends_when == "all"
    assert graph.n_outputs == y.shape[1] + 3  # four parts where the data has one done
    train, test = slice(0, 10000), slice(10000, None)
    ended = torch.as_tensor(y[test][:, -1])
    assert 20 < int(ended.sum()) < 200  # random pushes bring all four down now and then
    found = {}
    for name, g in (("parts", graph), ("one done", graph.single_termination())):
        model = fitted(g, x[train], y[train], (32, 32), steps=1500, batch=256, lr=3e-3)
        with torch.no_grad():
            logit = model.termination_logit(model(torch.as_tensor(x[test])))
        found[name] = (float(torch.nn.functional.binary_cross_entropy_with_logits(logit, ended)),
                       float(((logit > 0) & (ended > 0.5)).sum() / ended.sum()), int(((logit > 0) & (ended < 0.5)).sum()))
    (loss, recall, false), one = found["parts"], found["one done"]
    assert loss < 0.5 * one[0] and recall > 0.8 and recall > one[1] + 0.3 and false < 0.01 * len(ended), found
