"""The graph screen (rllib_factored.discovery.graph_screen): one test per output, on the synthetic system of test_discovery
whose graph is known; and the models it fits, input by input."""

import dataclasses

import pytest
import torch
from test_discovery import TRUTH, synthetic

from rllib_factored.discovery.discovery import transition_groups
from rllib_factored.discovery.graph_screen import screen_graph
from rllib_factored.discovery.held_out import CandidateModels, with_decoys


@pytest.fixture(scope="module")
def data():
    return synthetic(3000, 0)


def test_the_true_graph_passes_and_the_null_is_matched(data):
    found = screen_graph(TRUTH, data, max_steps=1500)
    assert not found.outputs.flagged.any() and found.missing.empty and found.named is None, str(found)
    assert found.models == len(TRUTH.outputs) * (2 + found.decoys)
    # the decoy models see as many inputs as the one that sees every input, drawn alike: a useless real input
    # scores as the null does (a decoy column started at zero once: z = -4 to -10 on this graph)
    assert found.outputs.z.abs().max() < 3.5, str(found.outputs)
    # the outputs with no noise are predicted exactly by their parents (never flagged: more inputs can only add
    # precision there); the noisy ones are not
    assert set(found.outputs.output[found.outputs.exact]) == {"next_x4", "r0", "r1"}, str(found.outputs)


def test_the_screen_flags_the_outputs_that_lack_a_parent_and_names_the_edges(data):
    wrong = dict(TRUTH.parents)
    wrong["next_x0"] = ["x0", "a0"]                   # drops x1 -> next_x0
    wrong["r1"] = ["x3", "x5"]                        # adds x5 -> r1: the screen tests no edge the graph has
    wrong["next_x2"] = ["a1"]                         # drops x2 -> next_x2 (0.9 x2)
    wrong["next_x4"] = ["x5"]                         # drops x4 -> next_x4 (its value is x4's)
    found = screen_graph(dataclasses.replace(TRUTH, parents=wrong), data, max_steps=1500)
    assert list(found.outputs.output[found.outputs.flagged]) == ["next_x0", "next_x2", "next_x4"], str(found)
    assert list(zip(found.missing.output, found.missing.input)) == [("next_x0", "x1"), ("next_x2", "x2"),
                                                                     ("next_x4", "x4")]
    # only the flagged outputs were fit edge by edge
    assert set(found.named.edges.output) == {"next_x0", "next_x2", "next_x4"}
    assert "next_x0 <- x1: gain" in str(found) and "3 edges the data shows that the graph lacks" in str(found)


def test_fewer_than_two_decoys_are_refused(data):
    # (a policy or value graph is refused too: tests/test_refusals.py, docs/refusals.md)
    with pytest.raises(ValueError, match="decoys must be >= 2"):
        screen_graph(TRUTH, data, decoys=1)


def test_a_model_reads_each_column_from_the_block_its_mask_names(data):
    """The screen's decoy models read some columns from a shuffled copy with the weights a model reading the real
    columns has: the same outputs as one fed the copy's values in the real columns, and no gradient from a column
    it does not read."""
    dense = transition_groups(TRUTH, data)
    n = dense.n_inputs
    wide, wide_data = with_decoys(dense, data, [range(n)], seed=0)
    reads_copy = torch.zeros(1, 2 * n)
    reads_copy[0, 1:n], reads_copy[0, n] = 1.0, 1.0     # column 0 from the copy, the rest from the real block
    net = CandidateModels(wide, (8,), 0, {o: reads_copy for o in dense.outputs}, copies=1)
    real = CandidateModels(dense, (8,), 0, {o: torch.ones(1, n) for o in dense.outputs})
    x = torch.as_tensor(wide_data.inputs[:64], dtype=torch.float32).requires_grad_(True)
    fed = torch.cat([x[:, n:n + 1], x[:, 1:n]], 1)
    assert torch.allclose(net(x), real(fed))
    net(x).sum().backward()
    assert (x.grad[:, 0] == 0).all() and (x.grad[:, n + 1:] == 0).all()
    assert (x.grad[:, n] != 0).all() and (x.grad[:, 1:n] != 0).any()
    with pytest.raises(ValueError, match="reads a column from two blocks"):
        CandidateModels(wide, (8,), 0, {o: torch.ones(1, 2 * n) for o in dense.outputs}, copies=1)
