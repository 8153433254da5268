"""FactoredMLP: every output depends on exactly its parents, in every mode, for many random graphs."""

import numpy as np
import pytest
import torch
import torch.nn.functional as F
from hypothesis import given, settings
from hypothesis import strategies as st
from torch import nn

from rllib_factored import FactoredGraph, FactoredMLP
from rllib_factored.envs.multi_cartpole import MultiCartPoleEnv
from rllib_factored.envs.robots import HUMANOID
from rllib_factored.models.nn import MODES, BlockLinear, IndependentMLP, MaskedMLP, SharedMLP


def dependencies(net: FactoredMLP, x: torch.Tensor) -> np.ndarray:
    """``dep[i, j]`` = 1 where ``d out_i / d in_j`` is non-zero on some row of x (made.py's test, batched)."""
    x = x.clone().requires_grad_(True)
    rows = []
    for i in range(net.n_outputs):
        (grad,) = torch.autograd.grad(net(x)[:, i].sum(), x)
        rows.append((grad != 0).any(0))
    return torch.stack(rows).numpy().astype(np.float32)


@st.composite
def graphs(draw):
    n_in_groups = draw(st.integers(1, 6))
    in_sizes = draw(st.lists(st.integers(1, 3), min_size=n_in_groups, max_size=n_in_groups))
    out_sizes = draw(st.lists(st.integers(1, 3), min_size=1, max_size=5))
    perm_in = draw(st.permutations(range(sum(in_sizes))))
    perm_out = draw(st.permutations(range(sum(out_sizes))))
    split = lambda perm, sizes: [list(perm[sum(sizes[:k]):sum(sizes[:k + 1])]) for k in range(len(sizes))]
    inputs = {f"i{k}": idx for k, idx in enumerate(split(perm_in, in_sizes))}
    outputs = {f"o{k}": idx for k, idx in enumerate(split(perm_out, out_sizes))}
    # an output may have no parents (a learned constant: a never-terminating env's done)
    parents = {o: draw(st.lists(st.sampled_from(list(inputs)), min_size=0, unique=True)) for o in outputs}
    return FactoredGraph(inputs, outputs, parents)


@pytest.mark.parametrize("mode", MODES)
@settings(max_examples=40, deadline=None)
@given(graph=graphs(), hidden=st.sampled_from([(), (7,), (5, 6), (4, 4, 4)]), seed=st.integers(0, 2**16))
def test_outputs_depend_on_exactly_their_parents(mode, graph, hidden, seed):
    torch.manual_seed(seed)
    net = FactoredMLP(graph, hidden, mode=mode).double()
    x = torch.randn(3, graph.n_inputs, dtype=torch.float64)
    assert np.array_equal(dependencies(net, x), graph.mask())


@pytest.mark.parametrize("mode", MODES)
@settings(max_examples=25, deadline=None)
@given(graph=graphs(), seed=st.integers(0, 2**16), bad=st.sampled_from([float("inf"), -float("inf"), float("nan")]))
def test_a_non_finite_input_reaches_only_its_childrens_outputs(mode, graph, seed, bad):
    torch.manual_seed(seed)
    net = FactoredMLP(graph, (5,), mode=mode).double()
    x = torch.randn(2, graph.n_inputs, dtype=torch.float64)
    j = seed % graph.n_inputs
    x[:, j] = bad
    finite = torch.isfinite(net(x)).all(0).numpy()
    children = graph.mask()[:, j] == 1
    assert finite[~children].all()  # select, don't multiply: 0 * inf would be NaN in every block


@pytest.mark.parametrize("mode", MODES)
def test_empty_batches_and_other_dtypes(mode):
    net = FactoredMLP(np.array([[1, 0, 0], [0, 1, 1]]), (4,), mode=mode)
    assert net(torch.zeros(0, 3)).shape == (0, 2) and net(torch.zeros(5, 0, 3)).shape == (5, 0, 2)
    x = torch.randn(4, 3, dtype=torch.float64)
    torch.testing.assert_close(net(x), net(x.float()))  # cast to the module's dtype
    assert net(torch.ones(2, 3, dtype=torch.int64)).dtype == torch.float32


@pytest.mark.parametrize("mode", MODES)
def test_masked_inputs_get_exactly_zero_gradient_under_relu_and_training(mode):
    graph = MultiCartPoleEnv(4).factored_graph("transition")
    torch.manual_seed(0)
    net = FactoredMLP(graph, (32, 32), mode=mode, activation="relu")
    opt = torch.optim.Adam(net.parameters(), lr=1e-2)
    for _ in range(20):  # the structure survives optimisation: masking is in the forward, not the init
        loss = net(torch.randn(64, graph.n_inputs)).square().mean()
        opt.zero_grad(), loss.backward(), opt.step()
    assert np.array_equal(dependencies(net, torch.randn(256, graph.n_inputs)), graph.mask())


def test_masked_mode_equals_a_loop_over_groups():
    graph = MultiCartPoleEnv(3).factored_graph("transition")
    torch.manual_seed(1)
    net = FactoredMLP(graph, (16, 16), mode="masked")
    x = torch.randn(10, graph.n_inputs)
    expected = torch.empty(10, graph.n_outputs)
    for out, idx in graph.outputs.items():  # the paper's description: one masked input per output group
        keep = torch.zeros(graph.n_inputs)
        keep[list(graph.parent_indices(out))] = 1
        expected[:, list(idx)] = net._run(net.net, x * keep)[:, list(idx)]
    torch.testing.assert_close(net(x), expected, rtol=1e-6, atol=1e-6)


def ordinary_mlp(sizes):
    layers = []
    for a, b in zip(sizes[:-1], sizes[1:]):
        layers += [nn.Linear(a, b), nn.Tanh()]
    return nn.Sequential(*layers[:-1])


@pytest.mark.parametrize("mode", MODES)
def test_dense_graph_is_an_ordinary_mlp(mode):
    graph = MultiCartPoleEnv(3).factored_graph("policy").dense()
    torch.manual_seed(2)
    net = FactoredMLP(graph, (16, 8), mode=mode)
    mlp = ordinary_mlp([12, 16, 8, 3])
    assert len(net.blocks) == 1
    assert sum(p.numel() for p in net.parameters()) == sum(p.numel() for p in mlp.parameters())
    linears = [m for m in mlp if isinstance(m, nn.Linear)]
    with torch.no_grad():
        if mode == "independent":
            params = [(layer.weight[0], layer.bias[0, :, 0]) for layer in net.layers]
        else:
            layers = net.net if mode == "masked" else net.shared[0]
            params = [(layer.weight, layer.bias) for layer in layers]
        for linear, (w, b) in zip(linears, params):
            linear.weight.copy_(w), linear.bias.copy_(b)
    x = torch.randn(5, 12)
    torch.testing.assert_close(net(x), mlp(x))


def test_shared_mode_shares_weights_across_cartpoles():
    graph = MultiCartPoleEnv(4).factored_graph("policy")
    net = FactoredMLP(graph, (16,), mode="shared")
    assert len(net.shared) == 1  # one sub-network for the four cartpoles
    x = torch.randn(6, 16)
    swapped = x.clone()
    swapped[:, 0:4], swapped[:, 4:8] = x[:, 4:8], x[:, 0:4]
    y, y_swapped = net(x), net(swapped)
    torch.testing.assert_close(y_swapped[:, [1, 0, 2, 3]], y)  # swapping two carts swaps their actions


def test_shared_mode_shares_what_the_graph_declares():
    graph = HUMANOID.policy_graph()
    net = FactoredMLP(graph, (8,), mode="shared")
    shared = sorted(sorted(g for b in members for g in net.blocks[b].groups) for members in net.classes)
    # the same joint of the two legs / the two arms shares; each abdomen joint has its own network, although
    # it sees (global, joint) like an arm joint does
    assert ["action_left_knee", "action_right_knee"] in shared and ["action_abdomen_x"] in shared
    assert ["action_left_elbow", "action_right_elbow"] in shared and len(net.shared) == 3 + 7
    x = torch.randn(5, graph.n_inputs)
    mirrored = x.clone()
    for right, left in (("right_knee", "left_knee"), ("right_foot", "left_foot")):
        kind = "contact" if "foot" in right else "joint"
        r, l = list(graph.inputs[f"{kind}_{right}"]), list(graph.inputs[f"{kind}_{left}"])
        mirrored[:, r], mirrored[:, l] = x[:, l], x[:, r]
    knees = [graph.outputs["action_right_knee"][0], graph.outputs["action_left_knee"][0]]
    torch.testing.assert_close(net(mirrored)[:, knees], net(x)[:, knees[::-1]])  # one network for both knees


def test_without_declared_sharing_equal_layouts_share():
    graph = HUMANOID.policy_graph().with_sharing(None)
    net = FactoredMLP(graph, (8,), mode="shared")
    # abdomen and arm joints see (global, joint); leg joints also see their foot contact
    assert sorted(net.shared[c][0].in_features for c in range(len(net.shared))) == [10, 11]


def test_sharing_across_different_layouts_is_refused():
    graph = HUMANOID.policy_graph().with_sharing({"odd": ["action_abdomen_x", "action_right_knee"]})
    with pytest.raises(ValueError, match="sharing class 'odd' joins output groups whose parents differ in layout"):
        FactoredMLP(graph, (8,), mode="shared")


def test_block_linear_is_g_separate_linears():
    torch.manual_seed(4)
    layer = BlockLinear(3, 5, 4)
    x = torch.randn(3, 5, 7)
    expected = torch.stack([F.linear(x[g].t(), layer.weight[g], layer.bias[g, :, 0]).t() for g in range(3)])
    torch.testing.assert_close(layer(x), expected)


def test_independent_blocks_do_not_share_parameters():
    graph = MultiCartPoleEnv(2).factored_graph("policy")
    torch.manual_seed(3)
    net = FactoredMLP(graph, (8, 8), mode="independent")
    x = torch.randn(4, 8)
    net(x)[:, 0].sum().backward()
    # output 0 is block 0: no gradient reaches block 1's weights in any layer
    for layer in net.layers:
        assert layer.weight.grad[0].abs().sum() > 0 and layer.weight.grad[1].abs().sum() == 0


@pytest.mark.parametrize("mode", MODES)
def test_leading_dims_dtype_and_mask_input(mode):
    mask = np.array([[1, 0, 0], [0, 1, 1]])
    net = FactoredMLP(mask, (4,), mode=mode).double()  # masks are buffers: they follow .double() / .to(device)
    x = torch.randn(2, 5, 3, dtype=torch.float64)
    y = net(x)
    assert y.shape == (2, 5, 2) and y.dtype == torch.float64
    torch.testing.assert_close(y.reshape(10, 2), net(x.reshape(10, 3)))
    assert np.array_equal(dependencies(net, x.reshape(10, 3)), mask)


def test_the_mode_picks_the_module():
    mask = np.ones((2, 3))
    assert [type(FactoredMLP(mask, mode=m)) for m in MODES] == [MaskedMLP, IndependentMLP, SharedMLP]
    assert isinstance(SharedMLP(mask), FactoredMLP)
    with pytest.raises(ValueError, match="SharedMLP is the 'shared' mode, not 'masked'"):
        SharedMLP(mask, mode="masked")


def test_bad_arguments_are_named():
    mask = np.ones((2, 3))
    with pytest.raises(ValueError, match="mode 'fancy' is not one of"):
        FactoredMLP(mask, mode="fancy")
    with pytest.raises(ValueError, match="activation 'sigmoidal'"):
        FactoredMLP(mask, activation="sigmoidal")
    with pytest.raises(ValueError, match="hidden_sizes must be a list of positive ints"):
        FactoredMLP(mask, hidden_sizes=[0])
    with pytest.raises(ValueError, match=r"inputs of size 3 in the last dim, got \(4, 5\)"):
        FactoredMLP(mask)(torch.zeros(4, 5))


@pytest.mark.parametrize("mode", MODES)
@settings(max_examples=40, deadline=None)
@given(graph=graphs(), hidden=st.sampled_from([(), (7,), (5, 6)]), seed=st.integers(0, 2**16))
def test_each_block_at_its_distinct_parent_values_is_the_whole_forward(mode, graph, hidden, seed):
    """forward_at evaluates a block once per distinct value of its parents and copies it to the rows sharing it."""
    torch.manual_seed(seed)
    net = FactoredMLP(graph, hidden, mode=mode).double()
    x = torch.randint(0, 2, (24, graph.n_inputs)).double()  # few values per entry: rows repeat each block's parents
    plan = net.block_rows(x)
    torch.testing.assert_close(net.forward_at(x, plan), net(x), rtol=1e-12, atol=1e-12)
    distinct = [len(np.unique(x[:, list(b.inputs)].numpy(), axis=0)) for b in net.blocks]
    assert [len(r) for r in plan.rows] == distinct and plan.evaluated <= len(net.blocks) * len(x)


def test_training_bytes_counts_what_each_mode_holds():
    """The masked mode holds G masked copies of the input per row; the other two only each block's parents."""
    n, batch = 200, 64
    mask = np.zeros((n, n), bool)
    mask[np.arange(n), np.arange(n)] = mask[np.arange(n), (np.arange(n) + 1) % n] = True
    masked, independent = FactoredMLP(mask, (16,), "masked"), FactoredMLP(mask, (16,), "independent")
    x = torch.randn(batch, n)
    copies = torch.where(masked.input_masks, x.unsqueeze(1), 0.0)  # what its forward makes first
    assert masked.training_bytes(batch) >= copies.numel() * copies.element_size()
    assert independent.training_bytes(batch) < masked.training_bytes(batch) / 10
    assert masked.training_bytes(2 * batch) > 1.9 * masked.training_bytes(batch)  # activations grow with the batch
