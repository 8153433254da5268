"""FactoredGraph: construction, round trips, masks, validation errors and pictures."""

import dataclasses
import json

import numpy as np
import pytest
import yaml

from rllib_factored import FactoredGraph, transition_graph, value_graph
from rllib_factored.envs.multi_cartpole import MultiCartPoleEnv
from rllib_factored.graphs.graph import TransitionGraph
from rllib_factored.results.plots import draw_graph

TWO_CARTS = {"inputs": {"cart0": [0, 1, 2, 3], "cart1": [4, 5, 6, 7]},
             "outputs": {"push0": [0], "push1": [1]},
             "parents": {"push0": ["cart0"], "push1": ["cart1"]}}


def test_mask_follows_parents():
    m = FactoredGraph.from_dict(TWO_CARTS).mask()
    assert m.shape == (2, 8) and m.dtype == np.float32
    assert m.tolist() == [[1, 1, 1, 1, 0, 0, 0, 0], [0, 0, 0, 0, 1, 1, 1, 1]]


def test_non_contiguous_groups_mask():
    g = FactoredGraph({"a": [0, 2], "b": [1]}, {"x": [1], "y": [0]}, {"x": ["a"], "y": ["b"]})
    assert g.mask().tolist() == [[0, 1, 0], [1, 0, 1]]
    assert g.parent_indices("x") == (0, 2)


@pytest.mark.parametrize("dump, load", [(yaml.safe_dump, yaml.safe_load), (json.dumps, json.loads)])
def test_dict_round_trip_through_text(dump, load):
    g = FactoredGraph.from_dict(TWO_CARTS)
    back = FactoredGraph.from_dict(load(dump(g.to_dict())))
    assert back == g and back.to_dict() == TWO_CARTS
    assert np.array_equal(back.mask(), g.mask())


def test_matrix_round_trip():
    rng = np.random.default_rng(0)
    m = (rng.random((5, 7)) < 0.4).astype(int)
    m[np.arange(5), rng.integers(0, 7, 5)] = 1  # every output has a parent
    g = FactoredGraph.from_matrix(m)
    assert np.array_equal(g.mask(), m)
    assert np.array_equal(FactoredGraph.from_dict(g.to_dict()).mask(), m)


def test_dense_is_fully_connected_with_the_same_groups():
    g = FactoredGraph.from_dict(TWO_CARTS)
    d = g.dense()
    assert d.mask().all() and d.is_dense() and not g.is_dense()
    assert d.inputs == g.inputs and d.outputs == g.outputs


def test_expand_outputs_maps_variables_to_distribution_inputs():
    g = FactoredGraph.from_dict(TWO_CARTS)
    # two logits per binary action: push0 -> [0, 1], push1 -> [2, 3]
    logits = g.expand_outputs([[0, 1], [2, 3]])
    assert logits.mask().tolist() == [[1] * 4 + [0] * 4] * 2 + [[0] * 4 + [1] * 4] * 2
    # a diagonal Gaussian's means then log-stds: push0 -> [0, 2], push1 -> [1, 3]
    gauss = g.expand_outputs([[0, 2], [1, 3]])
    assert gauss.outputs == {"push0": (0, 2), "push1": (1, 3)}
    with pytest.raises(ValueError, match="one index list per output"):
        g.expand_outputs([[0]])


def test_str_lists_every_output_with_its_parents():
    text = str(FactoredGraph.from_dict(TWO_CARTS))
    assert "8 inputs in 2 groups -> 2 outputs in 2 groups" in text
    lines = text.splitlines()[1:]
    assert [line.split()[0] for line in lines] == ["push0", "push1"]
    assert lines[0].endswith("<- cart0") and lines[1].endswith("<- cart1")


def test_draw_saves_a_png_with_one_edge_per_parent(tmp_path):
    g = FactoredGraph({"a": [0], "b": [1], "c": [2]}, {"x": [0], "y": [1]}, {"x": ["a", "b"], "y": ["c"]})
    fig = draw_graph(g, tmp_path / "graph.png")
    assert (tmp_path / "graph.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    edges = [line for line in fig.axes[0].lines]
    assert len(edges) == 3


def _with(**changes):
    data = json.loads(json.dumps(TWO_CARTS))
    for path, value in changes.items():
        section, key = path.split("__")
        if value is None:
            del data[section][key]
        else:
            data[section][key] = value
    return data


@pytest.mark.parametrize("data, message", [
    (_with(parents__push9=["cart0"]), "unknown output group 'push9'"),
    (_with(parents__push0=["cart7"]), "'push0' has unknown parent 'cart7'"),
    (_with(parents__push1=None), r"'parents' leaves out output group\(s\) \['push1'\]: give each a list"),
    (_with(parents__push0="cart0"), "parents of 'push0' must be a list"),
    (_with(parents__push0=["cart0", "cart0"]), "'push0' lists a parent twice"),
    (_with(inputs__cart1=[3, 4, 5, 6]), "groups 'cart0' and 'cart1' overlap at index 3"),
    (_with(inputs__cart1=[5, 6, 7, 8]), r"indices \[4\] are in no group"),
    (_with(inputs__cart1=[-1, 5, 6, 7]), "'cart1' has a negative index -1"),
    (_with(inputs__cart1=[4.5]), "'cart1' has a non-integer index 4.5"),
    (_with(outputs__push1=[]), "outputs group 'push1' must be a non-empty list"),
    ({"inputs": {}, "outputs": {}, "parents": {}}, "'inputs' must be a non-empty mapping"),
    ({"inputs": {"a": [0]}, "outputs": {"x": [0]}}, r"missing \['parents'\]"),
    ({**TWO_CARTS, "edges": []}, r"unknown \['edges'\]"),
    ([[1, 0]], "must be a dict"),
])
def test_bad_dicts_name_the_offending_part(data, message):
    with pytest.raises(ValueError, match=message):
        FactoredGraph.from_dict(data)


def test_bad_matrices():
    with pytest.raises(ValueError, match=r"must be 0/1; entry \[0, 1\] is 2"):
        FactoredGraph.from_matrix([[1, 2], [0, 1]])
    with pytest.raises(ValueError, match="must be 2-D"):
        FactoredGraph.from_matrix([1, 0])
    assert FactoredGraph.from_matrix([[1, 0], [0, 0]]).parents["out1"] == ()  # a learned constant


def test_check_sizes_names_the_side_and_the_groups_beyond_it():
    g = FactoredGraph.from_dict(TWO_CARTS)
    assert g.check_sizes(8, 2) is g
    with pytest.raises(ValueError, match=r"8 inputs but for CartPole-v1 there are 4; groups \['cart1'\] index past 3"):
        g.check_sizes(4, 2, where="for CartPole-v1")
    with pytest.raises(ValueError, match="2 outputs but there are 3"):
        g.check_sizes(8, 3)


def test_transition_graph_layout():
    g = transition_graph({"s0": [0], "s1": [1]}, {"a0": [0], "a1": [1]},
                         next_parents={"s0": ["s0", "a0"], "s1": ["s1", "a1"]},
                         reward_parents={"r0": ["s0"], "r1": ["s1"]}, done_parents=["s0", "s1"])
    assert g.inputs == {"s0": (0,), "s1": (1,), "a0": (2,), "a1": (3,)}
    assert list(g.outputs) == ["next_s0", "next_s1", "r0", "r1", "done"]
    assert g.mask().tolist() == [[1, 0, 1, 0], [0, 1, 0, 1], [1, 0, 0, 0], [0, 1, 0, 0], [1, 1, 0, 0]]
    with pytest.raises(ValueError, match=r"observation groups \['s1'\] have no entry in next_parents"):
        transition_graph({"s0": [0], "s1": [1]}, {"a0": [0]}, {"s0": ["a0"]}, {}, ["s0"])
    assert isinstance(g, TransitionGraph) and g.observation == ("s0", "s1") and g.rewards == ("r0", "r1")
    assert g.n_obs == 2 and g.n_rewards == 2


def test_transition_graph_round_trips_with_its_roles_and_stays_one_under_dense():
    g = MultiCartPoleEnv(2).factored_graph("transition")
    back = FactoredGraph.from_dict(yaml.safe_load(yaml.safe_dump(g.to_dict())))
    assert isinstance(back, TransitionGraph) and back == g and back.action == ("push0", "push1")
    assert isinstance(g.dense(), TransitionGraph) and g.dense().sharing is None
    bad = g.to_dict()
    bad["transition"]["rewards"] = ["reward0"]
    with pytest.raises(ValueError, match="TransitionGraph groups must be inputs"):
        FactoredGraph.from_dict(bad)
    with pytest.raises(ValueError, match="value_graph needs a TransitionGraph"):
        value_graph(FactoredGraph.from_dict(TWO_CARTS))


def test_a_termination_in_parts_lays_its_parts_out_in_order_and_merges_into_one_done():
    g = transition_graph({"s0": [0], "s1": [1]}, {"a0": [0], "a1": [1]},
                         next_parents={"s0": ["s0", "a0"], "s1": ["s1", "a1"]}, reward_parents={"r": ["s0"]},
                         done_parents={"fell0": ["s0", "a0"], "fell1": ["a1", "s1"]})
    assert g.terminations == ("fell0", "fell1") and g.ends_when == "any" and list(g.outputs)[-2:] == ["fell0", "fell1"]
    assert g.outputs["fell1"] == (4,) and g.n_outputs == 5
    one = g.single_termination()
    assert one.terminations == ("done",) and one.outputs["done"] == (3,) and one.n_outputs == 4
    assert one.parents["done"] == ("s0", "s1", "a0", "a1")  # every part's parents, in input order
    assert one.single_termination() is one and g.dense() == one.dense()
    for graph in (g, dataclasses.replace(g, ends_when="all")):
        back = FactoredGraph.from_dict(yaml.safe_load(yaml.safe_dump(graph.to_dict())))
        assert back == graph and back.terminations == graph.terminations and back.ends_when == graph.ends_when
    with pytest.raises(ValueError, match="ends_when must be 'any' or 'all' .* got 'each'"):
        dataclasses.replace(g, ends_when="each")
    assert "terminations" not in one.to_dict()["transition"]  # a graph of one done is written as before
    with pytest.raises(ValueError, match=r"terminations must be \['done'\], or two or more parts .* got \['fell0'\]"):
        transition_graph({"s0": [0]}, {"a0": [0]}, {"s0": ["s0"]}, {"r": ["s0"]}, {"fell0": ["s0"]})
    bad = g.to_dict()
    bad["transition"]["terminations"] = ["fell1", "fell0"]
    with pytest.raises(ValueError, match="output 'fell1' must be index 3"):
        FactoredGraph.from_dict(bad)
    bad["transition"]["ends"] = bad["transition"].pop("terminations")
    with pytest.raises(ValueError, match=r"names its groups by role: .* \(and optionally \['terminations', 'ends_when'\]\), got .*'ends'"):
        FactoredGraph.from_dict(bad)


def test_blocks_merge_outputs_with_equal_parents():
    g = FactoredGraph({"a": [0], "b": [1, 2]}, {"x": [0], "y": [2], "z": [1]},
                      {"x": ["b", "a"], "y": ["a", "b"], "z": ["b"]})
    blocks = g.blocks()
    assert [b.groups for b in blocks] == [("x", "y"), ("z",)]
    assert blocks[0].outputs == (0, 2) and blocks[0].parents == ("a", "b") and blocks[0].inputs == (0, 1, 2)
    assert blocks[0].layout == ((1, 2), 2) and blocks[1].layout == ((2,), 1)


def test_sharing_is_declared_checked_and_carried():
    g = FactoredGraph.from_dict({**TWO_CARTS, "sharing": {"cart": ["push0", "push1"]}})
    assert g.sharing_classes() == [[0, 1]] and FactoredGraph.from_dict(g.to_dict()) == g
    assert g.with_sharing(None) != g and g.with_sharing(None).sharing_classes() == [[0, 1]]
    assert g.with_sharing({"left": ["push0"]}).sharing_classes() == [[0], [1]]
    assert "shared cart: push0, push1" in str(g)
    with pytest.raises(ValueError, match="sharing class 'c' names unknown output group 'push9'"):
        g.with_sharing({"c": ["push9"]})
    with pytest.raises(ValueError, match="'push0' is in sharing classes 'a' and 'b'"):
        g.with_sharing({"a": ["push0"], "b": ["push0", "push1"]})
    same_parents = FactoredGraph(TWO_CARTS["inputs"], TWO_CARTS["outputs"], {"push0": ["cart0"], "push1": ["cart0"]},
                                 sharing={"a": ["push0"], "b": ["push1"]})
    with pytest.raises(ValueError, match="have the same parents, so they are one sub-network"):
        same_parents.sharing_classes()
