"""Graph discovery and checking (rllib_factored.discovery.discovery) on a system whose graph is known, the derived policy
graph, graph files, and ``rllib graph``."""

import dataclasses
import json
import re

import numpy as np
import pandas as pd
import pytest
import torch
import yaml

import rllib_factored  # noqa: F401  (registers the envs)
from rllib_factored.commands.cli import main
from rllib_factored.discovery.discovery import Discovery, check_graph, discover, edges_of, recovery
from rllib_factored.envs.access import env_graph
from rllib_factored.graphs.graph import (
    FactoredGraph,
    TransitionGraph,
    UnreachedActionWarning,
    policy_graph,
    transition_graph,
    value_graph,
)
from rllib_factored.models.nn import FactoredMLP
from rllib_factored.models.transitions import Transitions
from rllib_factored.results.plots import draw_graph

OBS = {f"x{i}": [i] for i in range(6)}
ACT = {"a0": [0], "a1": [1]}
#: The synthetic system's graph: a sparse, partly nonlinear one, with an input (x4) that never changes.
TRUTH = transition_graph(
    OBS, ACT,
    next_parents={"x0": ["x0", "x1", "a0"], "x1": ["x1", "x2"], "x2": ["x2", "a1"], "x3": ["x3", "x0"],
                  "x4": ["x4"], "x5": ["x5", "x4"]},
    reward_parents={"r0": ["x0", "a0"], "r1": ["x3"]},
    done_parents=["x2"])


def synthetic(n: int, seed: int) -> Transitions:
    rng = np.random.default_rng(seed)
    x, a = rng.standard_normal((n, 6)), rng.uniform(-1, 1, (n, 2))
    nxt = np.stack([x[:, 0] + 0.5 * np.tanh(x[:, 1]) + 0.5 * a[:, 0], x[:, 1] + 0.5 * np.sin(x[:, 2]),
                    0.9 * x[:, 2] + 0.5 * a[:, 1], x[:, 3] + 0.5 * x[:, 0], x[:, 4], x[:, 5] + 0.5 * x[:, 4]], 1)
    nxt += 0.05 * rng.standard_normal(nxt.shape) * (np.arange(6) != 4)
    rewards = np.stack([x[:, 0] * a[:, 0], np.tanh(x[:, 3])], 1)
    return Transitions(x, a, nxt, rewards, (x[:, 2] > 1.5).astype(float))


@pytest.fixture(scope="module")
def found():
    return discover(synthetic(3000, 0), TRUTH, max_steps=1500)


def test_discovery_recovers_a_known_graph_exactly(found):
    assert {o: set(p) for o, p in found.graph.parents.items()} == {o: set(p) for o, p in TRUTH.parents.items()}, \
        str(found)
    assert recovery(found.graph, TRUTH) == {"precision": 1.0, "recall": 1.0, "extra": [], "missing": []}
    # the identity edge is kept untested; its score is whether the value depends on the variable, as it does for
    # one that never changes; no fallback was needed
    row = found.edges[(found.edges.output == "next_x4") & (found.edges.input == "x4")].iloc[0]
    assert row.forced and row.kept and row.shown and not found.edges.fallback.any()
    # a true edge scores far above its output's null, and the null of every output is near zero
    scores = found.edges.set_index(["output", "input"])
    assert scores.loc[("next_x0", "a0"), "z"] > 10 and scores.loc[("done", "x2"), "z"] > 4
    assert scores.null.abs().max() < 0.5


def test_discovery_invents_no_edge_from_few_transitions():
    small = discover(synthetic(300, 1), TRUTH, max_steps=1500)
    kept = small.edges[small.edges.kept & ~small.edges.forced]
    assert set(zip(kept.output, kept.input)) <= edges_of(TRUTH), str(small)
    assert len(kept) >= 4  # not vacuous: the strongest dependencies show even at 300 transitions


def test_check_graph_flags_a_dropped_and_an_added_edge(found):
    wrong = dict(TRUTH.parents)
    wrong["next_x0"] = ["x0", "a0"]                   # drops x1 -> next_x0
    wrong["r1"] = ["x3", "x5"]                        # adds x5 -> r1
    wrong["next_x2"] = ["a1"]                         # drops x2 -> next_x2 (0.9 x2)
    wrong["next_x4"] = ["x5"]                         # drops x4 -> next_x4 (x4 never changes, so its value is x4's)
    graph = TransitionGraph(TRUTH.inputs, TRUTH.outputs, wrong, observation=TRUTH.observation,
                            action=TRUTH.action, rewards=TRUTH.rewards)
    check = found.check(graph)
    assert list(zip(check.missing.output, check.missing.input)) == [("next_x0", "x1"), ("next_x2", "x2"),
                                                                     ("next_x4", "x4")]
    assert list(zip(check.unsupported.output, check.unsupported.input)) == [("next_x4", "x5"), ("r1", "x5")]
    assert "next_x0 <- x1" in str(check) and "r1 <- x5" in str(check)
    assert (check.edges.verdict == "supported").sum() == len(edges_of(TRUTH)) - 1


def test_a_variable_overwritten_from_others_needs_no_edge_from_itself():
    """x1' = tanh(x0) + a0 reads x0 and a0, not x1: a graph without next_x1 <- x1 is right (PowerGen's ``prevProd' =
    curProd`` in RDDL). x1's change does read x1, and a check scored on the change named that edge missing."""
    rng = np.random.default_rng(0)
    x, a = rng.standard_normal((2000, 3)), rng.uniform(-1, 1, (2000, 1))
    nxt = np.stack([x[:, 0] + 0.5 * a[:, 0], np.tanh(x[:, 0]) + a[:, 0], 0.9 * x[:, 2]], 1)
    nxt += 0.05 * rng.standard_normal(nxt.shape)
    data = Transitions(x, a, nxt, np.tanh(x[:, 2:]), np.zeros(2000))
    obs = {f"x{i}": [i] for i in range(3)}
    file_graph = transition_graph(obs, {"a0": [0]}, {"x0": ["x0", "a0"], "x1": ["x0", "a0"], "x2": ["x2"]},
                                  {"r0": ["x2"]}, ["x0"])
    found = discover(data, file_graph, max_steps=1500)
    assert found.check(file_graph).missing.empty, str(found.check(file_graph))
    without_carry = dataclasses.replace(file_graph, parents=dict(file_graph.parents, next_x0=["a0"]))
    check = found.check(without_carry)
    assert list(zip(check.missing.output, check.missing.input)) == [("next_x0", "x0")]


def rare_reboots(n: int, seed: int) -> Transitions:
    """SysAdmin's shape: a computer that is up in 9 of 10 transitions and fails at random, a reboot (in 1 of 11
    transitions, as a random policy with one action in ten computers' reboots it) that brings it up for certain and
    costs 0.75."""
    rng = np.random.default_rng(seed)
    up = (rng.random(n) < 0.9).astype(float)
    other = rng.standard_normal(n)
    reboot = (rng.random(n) < 1 / 11).astype(float)
    stays = rng.random(n) < np.where(up > 0, 0.9, 0.05)
    nxt = np.stack([np.where(reboot > 0, 1.0, stays.astype(float)), 0.9 * other + 0.1 * rng.standard_normal(n)], 1)
    rewards = np.stack([up - 0.75 * reboot], 1)
    return Transitions(np.stack([up, other], 1), reboot[:, None], nxt, rewards, np.zeros(n))


def test_a_rare_but_certain_dependency_is_kept():
    """A gain of a tenth of a nat per transition in which the input acts: a reboot in 1 of 11 transitions gains
    less than 0.1 nats a transition, under the unscaled line, and is kept (SysAdmin-1's reboots at 20,000)."""
    graph = transition_graph({"up": [0], "other": [1]}, {"reboot": [0]},
                             {"up": ["up", "reboot"], "other": ["other"]}, {"cost": ["up", "reboot"]}, [])
    data = rare_reboots(4000, 0)
    found = discover(data, graph, max_steps=1500)
    assert {o: set(p) for o, p in found.graph.parents.items()} == {o: set(p) for o, p in graph.parents.items()}, \
        str(found)
    scores = found.edges.set_index(["output", "input"])
    assert scores.loc[("next_up", "reboot"), "activity"] == pytest.approx(1 / 11, abs=0.02)
    assert scores.loc[("next_other", "other"), "activity"] > 0.99  # a real-valued input: its values seldom repeat
    over = scores.gain - scores.null
    assert over[("next_up", "reboot")] < found.min_gain  # not vacuous: the unscaled rule would drop it
    assert list(found.decide(min_gain=found.min_gain / scores.loc[("next_up", "reboot"), "activity"]).graph.parents[
        "next_up"]) == ["up"]


def test_a_discovery_decides_again_under_other_settings_without_a_refit(found, tmp_path):
    assert found.decide().graph == found.graph  # its own settings: the same graph
    pd.testing.assert_frame_equal(found.decide().edges, found.edges)
    strict = found.decide(alpha=1e-12, min_gain=5.0)
    kept = strict.edges[strict.edges.kept & ~strict.edges.forced]
    assert len(kept) < len(found.edges[found.edges.kept & ~found.edges.forced]) and strict.min_gain == 5.0
    assert set(zip(kept.output, kept.input)) <= edges_of(TRUTH)
    # saved before activity was measured: decide needs the transitions, and measures the same activity from them
    found.save(tmp_path / "old.json")
    saved = json.loads((tmp_path / "old.json").read_text())
    del saved["edges"]["activity"]
    (tmp_path / "old.json").write_text(json.dumps(saved))
    old = Discovery.load(tmp_path / "old.json")
    with pytest.raises(ValueError, match="decide: this discovery was saved before .* pass the transitions"):
        old.decide()
    assert old.decide(transitions=synthetic(3000, 0)).graph == found.graph
    with pytest.raises(ValueError, match="decide: alpha must be in"):
        found.decide(alpha=2)


@pytest.mark.parametrize("name", ["found.json", "found.json.gz"])
def test_a_saved_discovery_checks_a_graph_as_the_fit_did(found, tmp_path, name):
    found.save(tmp_path / name)
    again = Discovery.load(tmp_path / name)
    assert again.graph == found.graph and again.n_test == found.n_test and again.alpha == found.alpha
    pd.testing.assert_frame_equal(again.edges, found.edges)
    wrong = TransitionGraph(TRUTH.inputs, TRUTH.outputs, dict(TRUTH.parents, next_x0=["x0", "a0"]),
                            observation=TRUTH.observation, action=TRUTH.action, rewards=TRUTH.rewards)
    assert list(again.check(wrong).edges.verdict) == list(found.check(wrong).edges.verdict)
    (tmp_path / "other.json").write_text(json.dumps({"graph": {}}))
    with pytest.raises(ValueError, match="discovery file .*other.json.* cannot be read: it has keys"):
        Discovery.load(tmp_path / "other.json")
    with pytest.raises(ValueError, match="discovery file .*absent.json.* cannot be read"):
        Discovery.load(tmp_path / "absent.json")


def test_a_discovery_saved_before_identity_edges_were_scored_on_the_value_refuses_only_that_check(found, tmp_path):
    found.save(tmp_path / "old.json")
    saved = json.loads((tmp_path / "old.json").read_text())
    del saved["identity_score"]
    (tmp_path / "old.json").write_text(json.dumps(saved))
    old = Discovery.load(tmp_path / "old.json")
    assert old.identity_score == "change" and old.check(TRUTH).missing.empty
    without_carry = dataclasses.replace(TRUTH, parents=dict(TRUTH.parents, next_x2=["a1"]))
    with pytest.raises(ValueError, match=r"no identity edge next_g <- g for \['x2'\].*scored identity edges on g's "
                                         r"change.*refit it"):
        old.check(without_carry)


def test_a_policy_or_value_graph_is_checked_against_the_one_the_discovered_graph_gives(found):
    # TRUTH's policy graph: both actions see x0-x3 (they reach r0 and r1 through x0); drop one edge, add a false one
    own = policy_graph(TRUTH)
    wrong = FactoredGraph(own.inputs, own.outputs, dict(own.parents, a0=["x0", "x2", "x3"], a1=[*own.parents["a1"], "x5"]))
    check = found.check(wrong)
    assert check.kind == "policy"
    assert list(zip(check.missing.output, check.missing.input, check.missing.via)) == [("a0", "x1", "r0 r1")]
    assert list(zip(check.unsupported.output, check.unsupported.input)) == [("a1", "x5")]
    assert "a0 <- x1 (via r0 r1)" in str(check) and "a1 <- x5" in str(check)
    assert found.check(own).missing.empty and found.check(own).unsupported.empty
    values = value_graph(TRUTH)
    check = found.check(FactoredGraph(values.inputs, values.outputs, dict(values.parents, r1=["x3"])))
    assert check.kind == "value" and set(zip(check.missing.output, check.missing.input)) == {
        ("r1", "x0"), ("r1", "x1"), ("r1", "x2")}  # r1 <- x3 <- x0 <- x1 <- x2 through the dynamics
    # check_graph needs the transition groups for a graph that has none; a graph over other groups is named
    with pytest.raises(ValueError, match="groups=: the env's transition graph"):
        check_graph(own, synthetic(100, 0))
    with pytest.raises(ValueError, match=r"must be a policy graph .* got \['x0', 'x1'\] -> \['a0'\]"):
        found.check(FactoredGraph({"x0": [0], "x1": [1]}, {"a0": [0]}, {"a0": ["x0"]}))


@pytest.mark.parametrize("bad, match", [
    (dict(action=np.zeros((10, 2))), "'action' must be .* N = 100"),
    (dict(next_obs=np.zeros((100, 5))), "'next_obs' .* differ"),
    (dict(rewards=np.full((100, 2), np.nan)), "'rewards' has non-finite"),
])
def test_transitions_name_the_bad_array(bad, match):
    data = synthetic(100, 0)
    fields = {k: getattr(data, k) for k in ("obs", "action", "next_obs", "rewards", "done")}
    with pytest.raises(ValueError, match=match):
        Transitions(**{**fields, **bad})


def test_groups_that_do_not_fit_the_transitions_are_named():
    with pytest.raises(ValueError, match="discovery groups cover 6 observation, 2 action and 2 reward entries, but "
                                         "the transitions have 6, 3 and 2"):
        data = synthetic(100, 0)
        discover(Transitions(data.obs, np.zeros((100, 3)), data.next_obs, data.rewards, data.done), TRUTH)
    with pytest.raises(ValueError, match="unknown key"):
        discover(synthetic(100, 0), {"observations": OBS})


def test_collected_transitions_are_an_envs_own_steps():
    data = Transitions.collect("rllib_factored/BitFlip-v0", 200, {"n_bits": 3}, seed=0)
    assert data.obs.shape == (200, 6) and data.action.shape == (200, 3) and data.rewards.shape == (200, 3)
    flipped = data.obs[:, :3] != data.next_obs[:, :3]
    assert np.array_equal(flipped, data.action == 1)     # BitFlip's rule: a bit changes where its flip is 1
    assert np.array_equal(data.rewards != 0, data.action == 1)  # a flip is paid +1 or -1, a kept bit 0
    joint = Transitions.collect("rllib_factored/BitFlip-v0", 50, {"n_bits": 3, "joint_action": True}, seed=0)
    assert joint.action.shape == (50, 3)                # a joint action is logged as its components


@pytest.mark.parametrize("env, config", [("rllib_factored/BitFlip-v0", {"n_bits": 4}),
                                         ("rllib_factored/MultiCartPole-v0", {"num_cartpoles": 3})])
def test_the_policy_graph_derived_from_the_transition_graph_is_the_envs_own(env, config):
    derived = policy_graph(env_graph(env, config, "transition"))
    own = env_graph(env, config, "policy")
    assert derived.parents == own.parents and derived.inputs == own.inputs and derived.outputs == own.outputs


def test_policy_graph_follows_the_dynamics_to_the_rewards():
    # a1 moves x2, which reaches r0 through x1 and x0, and r1 through x0 and x3; x4 and x5 reach no reward
    derived = policy_graph(TRUTH)
    assert derived.parents == {"a0": ("x0", "x1", "x2", "x3"), "a1": ("x0", "x1", "x2", "x3")}
    assert TRUTH.ancestors("r0") == {"x0", "x1", "x2"} and TRUTH.ancestors("r1") == {"x0", "x1", "x2", "x3"}
    assert TRUTH.rewards_reached("a1") == ["r0", "r1"]
    parents = dict(TRUTH.parents, next_x2=["x2"], next_x4=["x4", "a1"])  # now a1 moves only x4
    graph = TransitionGraph(TRUTH.inputs, TRUTH.outputs, parents, observation=TRUTH.observation,
                            action=TRUTH.action, rewards=TRUTH.rewards)
    assert graph.rewards_reached("a1") == []
    # a1 has nothing it should see: no parents (a learned constant), or every observation for a graph from data;
    # one warning names it either way
    with pytest.warns(UnreachedActionWarning, match=r"1 action group\(s\) reach neither a reward.*no parents.*: 'a1'$"):
        none = policy_graph(graph)
    assert none.parents["a1"] == () and none.parents["a0"] == derived.parents["a0"]
    with pytest.warns(UnreachedActionWarning, match=r"each sees every observation group: 'a1'$"):
        every = policy_graph(graph, unreached="all")
    assert every.parents["a1"] == tuple(graph.observation)
    grads = torch.autograd.functional.jacobian(FactoredMLP(none, [8]), torch.randn(TRUTH.n_obs))
    assert torch.count_nonzero(grads[list(none.outputs["a1"])]) == 0  # its output reads no input
    with pytest.raises(ValueError, match="unreached must be 'none' or 'all', got 'error'"):
        policy_graph(graph, unreached="error")


def test_a_graph_file_round_trips_and_bad_files_are_named(tmp_path):
    path = tmp_path / "graph.yaml"
    TRUTH.save(path)
    assert FactoredGraph.load(path) == TRUTH and isinstance(FactoredGraph.load(path), TransitionGraph)
    assert yaml.safe_load(path.read_text())["transition"]["rewards"] == ["r0", "r1"]
    with pytest.raises(ValueError, match="graph file .*nothing.yaml.* does not exist"):
        FactoredGraph.load(tmp_path / "nothing.yaml")
    (tmp_path / "bad.yaml").write_text("inputs: [unclosed")
    with pytest.raises(ValueError, match="bad.yaml.* is not valid YAML"):
        FactoredGraph.load(tmp_path / "bad.yaml")
    (tmp_path / "list.yaml").write_text("- 1\n- 2\n")
    with pytest.raises(ValueError, match="list.yaml.*must be a dict"):
        FactoredGraph.load(tmp_path / "list.yaml")


def test_draw_marks_the_edges_that_differ(tmp_path, found):
    wrong = dict(TRUTH.parents, r1=["x3", "x5"])
    graph = TransitionGraph(TRUTH.inputs, TRUTH.outputs, wrong, observation=TRUTH.observation,
                            action=TRUTH.action, rewards=TRUTH.rewards)
    figure = draw_graph(graph, tmp_path / "g.png", reference=found.graph)
    labels = [line.get_label() for line in figure.axes[0].lines]
    assert labels.count("only here") == 1 and "only in the reference" not in labels
    assert (tmp_path / "g.png").stat().st_size > 1000


@pytest.mark.slow
def test_rllib_graph_discover_writes_a_graph_that_check_then_reads(tmp_path, capsys):
    """``rllib graph`` in this process (a random policy needs no Ray; tests/test_evaluate.py runs the console
    script, with a checkpoint's policy)."""
    env = ["--env", "rllib_factored/MultiCartPole-v0", "--env-config", json.dumps({"num_cartpoles": 2})]
    assert main(["graph", "discover", *env, "--steps", "2000", "--fit-steps", "1500", "--out", str(tmp_path / "g.yaml"),
                 "--draw", str(tmp_path / "g.png"), "--scores", str(tmp_path / "found.json.gz")]) == 0
    out = capsys.readouterr().out
    assert "collected 2,000 / 2,000 transitions" in out and "fit step" in out
    graph = FactoredGraph.load(tmp_path / "g.yaml")
    own = env_graph("rllib_factored/MultiCartPole-v0", {"num_cartpoles": 2}, "transition")
    assert graph.parents["next_cart0"] == ("cart0", "push0") and graph.parents["reward1"] == ("cart1",), out
    assert "against rllib_factored/MultiCartPole-v0's own transition graph: precision 1.00" in out
    assert (tmp_path / "g.png").is_file() and set(graph.inputs) == set(own.inputs)
    # check: the env's own graph with an edge taken away, against the same kind of data
    parents = dict(own.parents, next_cart1=["cart1"])
    dataclasses.replace(own, parents=parents).save(tmp_path / "wrong.yaml")  # its termination in parts, as the env's
    assert main(["graph", "check", *env, "--graph", str(tmp_path / "wrong.yaml"), "--steps", "2000",
                 "--fit-steps", "1500"]) == 0
    out = capsys.readouterr().out
    assert "missing from the graph (the data shows them):\n  next_cart1 <- push1" in out, out
    # --screen: one test per output, then the outputs it flags edge by edge
    assert main(["graph", "check", *env, "--graph", str(tmp_path / "wrong.yaml"), "--steps", "2000",
                 "--fit-steps", "1500", "--screen"]) == 0
    screened = capsys.readouterr().out
    assert "outputs that depend on inputs outside their parents:\n  next_cart1: gain" in screened, screened
    assert "missing from the graph (the flagged outputs fit edge by edge):\n  next_cart1 <- push1" in screened
    # the same check against the discovery saved with --scores: no env, no collection, no fit
    assert main(["graph", "check", "--scores", str(tmp_path / "found.json.gz"), "--graph",
                 str(tmp_path / "wrong.yaml")]) == 0
    saved = capsys.readouterr().out
    assert "next_cart1 <- push1" in saved and "collecting" not in saved, saved
    # a policy graph (what PPO and DQN take) against the one the discovered transition graph gives
    policy = env_graph("rllib_factored/MultiCartPole-v0", {"num_cartpoles": 2}, "policy")
    FactoredGraph(policy.inputs, policy.outputs, dict(policy.parents, push1=["cart0"])).save(tmp_path / "pi.yaml")
    assert main(["graph", "check", "--scores", str(tmp_path / "found.json.gz"), "--graph",
                 str(tmp_path / "pi.yaml")]) == 0
    checked = capsys.readouterr().out
    assert "missing from the graph (the data shows them):\n  push1 <- cart1 (via reward1)" in checked
    assert "in the graph, not shown by the data:\n  push1 <- cart0" in checked, checked
    # no --graph: the env's own transition graph, which the data contradicts nowhere
    assert main(["graph", "check", "--scores", str(tmp_path / "found.json.gz"), *env]) == 0
    own_check = capsys.readouterr().out
    assert ", 0 edges the data shows that the graph lacks" in own_check and "missing from" not in own_check, own_check
    assert main(["graph", "check", "--scores", str(tmp_path / "found.json.gz"), "--graph", str(tmp_path / "wrong.yaml"),
                 "--screen"]) == 2
    assert "--screen fits its own models on new transitions: it does not read --scores" in capsys.readouterr().err
    assert main(["graph", "check", *env, "--graph", str(tmp_path / "pi.yaml"), "--screen"]) == 2
    assert "--screen checks a transition graph;" in capsys.readouterr().err
    assert main(["graph", "check", "--graph", str(tmp_path / "wrong.yaml")]) == 2
    assert "needs --env (to collect and fit) or --scores" in capsys.readouterr().err
    assert main(["graph", "check", "--scores", str(tmp_path / "found.json.gz")]) == 2
    assert "needs --graph (a graph file) or --env (its own transition graph)" in capsys.readouterr().err
    assert main(["graph", "check", "--env", "CartPole-v1"]) == 2
    assert "--env CartPole-v1 states no transition graph of its own: give --graph FILE" in capsys.readouterr().err
    assert main(["graph", "check", *env, "--graph", str(tmp_path / "none.yaml")]) == 2
    assert "none.yaml' does not exist" in capsys.readouterr().err


def _yaml(tmp_path, config: dict, run: str = "FastDQN", env: str = "rllib_factored/BitFlip-v0"):
    path = tmp_path / "example.yaml"
    path.write_text(yaml.safe_dump({"exp": {"run": run, "env": env, "stop": {"timesteps_total": 600},
                                            "config": config}}))
    return path


def test_a_tuned_example_reads_a_graph_file_relative_to_itself(tmp_path):
    from rllib_factored.run.experiment import load_file

    (tmp_path / "graphs").mkdir()
    env_graph("rllib_factored/BitFlip-v0", {"n_bits": 3}, "transition").save(tmp_path / "graphs" / "bits.yaml")
    path = _yaml(tmp_path, {"env_config": {"n_bits": 3, "joint_action": True}, "rl_module": "factored",
                            "dueling": False, "model_config": {"graph": "graphs/bits.yaml"}})
    (experiment,) = load_file(path)
    graph = FactoredGraph.from_dict(experiment.config.model_config["graph"])
    own = env_graph("rllib_factored/BitFlip-v0", {"n_bits": 3}, "policy")
    assert graph.parents == own.parents  # the policy graph, derived from the file's transition graph
    experiment.check()
    # FactoredMCTS takes the file's transition graph itself, read on the driver
    cartpoles = tmp_path / "cartpoles.yaml"
    env_graph("rllib_factored/MultiCartPole-v0", {"num_cartpoles": 2}, "transition").save(cartpoles)
    (mcts,) = load_file(_yaml(tmp_path, {"env_config": {"num_cartpoles": 2}, "graph": "cartpoles.yaml"},
                              run="FactoredMCTS", env="rllib_factored/MultiCartPole-v0"))
    assert FactoredGraph.from_dict(mcts.config["graph"]) == FactoredGraph.load(cartpoles)
    mcts.check()


@pytest.mark.parametrize("case, match", [
    ("missing", r"model_config 'graph' names the graph file 'none.yaml', which does not exist"),
    ("wrong size", r"graph file '.*bits4.yaml': Factored graph has 8 inputs but in rllib_factored/BitFlip-v0's "
                   r"own policy graph \(its env config's\) there are 6"),
    ("not a graph", r"graph file '.*junk.yaml': A factored graph dict needs the keys"),
    ("mcts, no transition graph", r"graph file '.*policy.yaml' holds no transition graph"),
])
def test_a_bad_graph_file_is_named_before_training(tmp_path, case, match):
    from rllib_factored.run.experiment import load_file

    env_graph("rllib_factored/BitFlip-v0", {"n_bits": 4}, "transition").save(tmp_path / "bits4.yaml")
    env_graph("rllib_factored/MultiCartPole-v0", {"num_cartpoles": 2}, "policy").save(tmp_path / "policy.yaml")
    (tmp_path / "junk.yaml").write_text("inputs: {a: [0]}\n")
    dqn = {"env_config": {"n_bits": 3, "joint_action": True}, "rl_module": "factored", "dueling": False}
    config = {"missing": {**dqn, "model_config": {"graph": "none.yaml"}},
              "wrong size": {**dqn, "model_config": {"graph": "bits4.yaml"}},
              "not a graph": {**dqn, "model_config": {"graph": "junk.yaml"}},
              "mcts, no transition graph": {"env_config": {"num_cartpoles": 2}, "graph": "policy.yaml"}}[case]
    mcts = dict(run="FactoredMCTS", env="rllib_factored/MultiCartPole-v0") if case.startswith("mcts") else {}
    path = _yaml(tmp_path, config, **mcts)
    with pytest.raises(ValueError, match=match):
        load_file(path)


@pytest.mark.slow
def test_rllib_train_trains_with_a_graph_file(tmp_path, cli, monkeypatch):
    env_graph("rllib_factored/BitFlip-v0", {"n_bits": 3}, "transition").save(tmp_path / "g.yaml")
    path = _yaml(tmp_path, {"env_config": {"n_bits": 3, "joint_action": True}, "rl_module": "factored", "seed": 0,
                            "dueling": False, "min_sample_timesteps_per_iteration": 200, "num_steps_sampled_before_learning_starts": 100,
                            "model_config": {"graph": "g.yaml"}})
    monkeypatch.chdir("/")  # the graph file is found beside the experiment file, wherever the command runs
    out = cli("train", "-f", path, "--storage-path", tmp_path / "runs")
    assert out.returncode == 0, out.stderr[-3000:]
    (trial,) = [p for p in (tmp_path / "runs" / "exp").iterdir() if p.is_dir() and p.name.startswith("FastDQN")]
    params = json.loads((trial / "params.json").read_text())
    own = env_graph("rllib_factored/BitFlip-v0", {"n_bits": 3}, "policy")
    assert FactoredGraph.from_dict(params["_model_config"]["graph"]).parents == own.parents
    results = [json.loads(line) for line in (trial / "result.json").read_text().splitlines()]
    assert results[-1]["num_env_steps_sampled_lifetime"] == 600


def test_candidate_models_are_seeded_without_touching_the_callers_rng():
    from rllib_factored.discovery.held_out import CandidateModels

    torch.manual_seed(123)
    expected = torch.rand(3)
    torch.manual_seed(123)
    first = CandidateModels(TRUTH.dense(), (8,), seed=0)
    assert torch.equal(torch.rand(3), expected)  # the caller's torch RNG goes on as if nothing ran
    second = CandidateModels(TRUTH.dense(), (8,), seed=0)
    assert all(torch.equal(a, b) for a, b in zip(first.parameters(), second.parameters()))
    assert not all(torch.equal(a, b) for a, b in zip(first.parameters(), CandidateModels(TRUTH.dense(), (8,), 1).parameters()))


def test_rllib_graph_names_a_policy_that_is_neither_random_nor_a_checkpoint(tmp_path, capsys):
    code = main(["graph", "discover", "--env", "rllib_factored/BitFlip-v0", "--policy", str(tmp_path / "rnd")])
    err = capsys.readouterr().err
    assert code == 2 and "--policy is 'random' or a checkpoint, and checkpoint" in err and "rnd' does not exist" in err


def write_graph(path, parents) -> str:
    graph = {"inputs": {"light0": [0], "light1": [1]}, "outputs": {"switch0": [0], "switch1": [1]}, "parents": parents}
    path.write_text(yaml.safe_dump(graph))
    return str(path)


def test_rllib_graph_checks_the_policy_graph_a_user_trains_with_on_their_own_env(tmp_path, capsys):
    env = ["--env", "lights_env:Lights-v0", "--steps", "600", "--fit-steps", "1500"]
    wrong = write_graph(tmp_path / "wrong.yaml", {"switch0": ["light1"], "switch1": ["light1"]})
    # the env's 2 action entries and 2 reward components: a policy graph or a value graph, the user says which
    assert main(["graph", "check", *env, "--graph", wrong]) == 2
    assert "could be the action's entries (a policy graph) or the reward components" in capsys.readouterr().err
    assert main(["graph", "check", *env, "--graph", wrong, "--kind", "policy"]) == 0
    out = capsys.readouterr().out
    assert "1 of the policy graph's 2 edges given by the discovered transition graph, 1 it gives that the graph lacks" \
        in out, out
    assert re.search(r"switch0 <- light0", out) and re.search(r"switch0 <- light1", out)


def test_an_unknown_env_is_the_first_error_and_one_line(tmp_path, capsys):
    graph = write_graph(tmp_path / "g.yaml", {"switch0": ["light0"], "switch1": ["light1"]})
    assert main(["graph", "check", "--env", "no_such_module:Env-v0", "--graph", graph]) == 2
    err = capsys.readouterr().err
    assert err.startswith("rllib: error: env 'no_such_module:Env-v0': No module named 'no_such_module'")
    assert len(err.strip().splitlines()) == 1


def test_an_env_that_never_terminates_needs_no_parent_for_done():
    """Lights never terminates: discovery gives ``done`` no parent (not the best of its useless inputs), and a
    transition graph that gives it none checks clean."""
    data = Transitions.collect("lights_env:Lights-v0", 600, seed=0)
    found = discover(data, max_steps=1500)
    assert found.graph.parents["done"] == () and "done <- (none: no transition terminates)" in str(found)
    assert found.graph.parents["next_obs0"] == ("obs0", "action0")
    check = check_graph(found.graph, data, max_steps=1500)
    assert check.missing.empty and check.unsupported.empty
