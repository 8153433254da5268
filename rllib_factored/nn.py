"""The Factored NN: an MLP whose output ``i`` sees only the inputs that the factored graph gives it.

Output groups with the same parents form one *block*, computed by one sub-network; a dense graph is one block,
so in every mode the ordinary-NN baseline is exactly an ordinary MLP. The three modes differ in what the
blocks share:

``masked``       the paper's form. One network ``f: R^n_in -> R^n_out``; block ``b`` reads ``f(x * m_b)``
                 at its outputs. All blocks run as one batch of ``G`` masked copies of the input.
``independent``  a separate sub-network per block, all ``G`` fused: the first layer is one linear layer with a
                 block-masked weight, hidden layers are one batched matmul, the last layer is block-masked.
``shared``       blocks whose parents have the same layout (group sizes, in order) and the same number of
                 outputs share one sub-network: the cartpoles of Multi-CartPole, the bits of BitFlip, the
                 joints of a robot. Each sharing class is one MLP run over a batch of its blocks.
"""

from __future__ import annotations

import math
from typing import Callable, Sequence

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from rllib_factored.graph import FactoredGraph

MODES = ("masked", "independent", "shared")
ACTIVATIONS: dict[str, Callable[[torch.Tensor], torch.Tensor]] = {
    "tanh": torch.tanh, "relu": F.relu, "elu": F.elu, "silu": F.silu, "swish": F.silu, "gelu": F.gelu,
    "leaky_relu": F.leaky_relu, "linear": lambda x: x,
}


class FactoredMLP(nn.Module):
    """``FactoredMLP(graph, hidden_sizes, mode, activation)``: ``(..., n_in) -> (..., n_out)``.

    ``graph`` is a :class:`FactoredGraph`, its dict form, or a 0/1 mask of shape ``(n_out, n_in)``.
    ``activation`` is one of :data:`ACTIVATIONS` (RLlib's default, ``tanh``, unless given); the last layer is
    linear.
    """

    def __init__(self, graph, hidden_sizes: Sequence[int] = (64, 64), mode: str = "masked",
                 activation: str = "tanh"):
        super().__init__()
        if mode not in MODES:
            raise ValueError(f"FactoredMLP mode {mode!r} is not one of {list(MODES)}")
        if activation not in ACTIVATIONS:
            raise ValueError(f"FactoredMLP activation {activation!r} is not one of {sorted(ACTIVATIONS)}")
        hidden_sizes = [int(h) for h in hidden_sizes]
        if any(h <= 0 for h in hidden_sizes):
            raise ValueError(f"FactoredMLP hidden_sizes must be positive, got {hidden_sizes}")
        self.graph = _as_graph(graph)
        self.mode, self.hidden_sizes, self.activation = mode, hidden_sizes, activation
        self._act = ACTIVATIONS[activation]
        self.n_inputs, self.n_outputs = self.graph.n_inputs, self.graph.n_outputs
        self.blocks = _blocks(self.graph)
        getattr(self, f"_setup_{mode}")()

    # ------------------------------------------------------------------ setup per mode
    def _setup_masked(self):
        self.net = _mlp([self.n_inputs, *self.hidden_sizes, self.n_outputs])
        masks = torch.zeros(len(self.blocks), self.n_inputs)
        block_of = torch.empty(self.n_outputs, dtype=torch.long)
        for b, (outs, ins, _) in enumerate(self.blocks):
            masks[b, list(ins)] = 1.0
            block_of[list(outs)] = b
        self.register_buffer("input_masks", masks, persistent=False)
        self.register_buffer("block_of", block_of, persistent=False)
        self.register_buffer("output_index", torch.arange(self.n_outputs), persistent=False)

    def _setup_independent(self):
        g, sizes = len(self.blocks), self.hidden_sizes
        if not sizes:  # a factored linear map: one masked layer
            self.w_in, self.b_in = _block_linear([(outs, ins) for outs, ins, _ in self.blocks], self.n_inputs,
                                                 self.n_outputs, fan_in=[len(ins) for _, ins, _ in self.blocks])
            self.register_buffer("mask_in", torch.as_tensor(self.graph.mask()), persistent=False)
            return
        h0, hl = sizes[0], sizes[-1]
        rows = [(range(b * h0, (b + 1) * h0), ins) for b, (_, ins, _) in enumerate(self.blocks)]
        self.w_in, self.b_in = _block_linear(rows, self.n_inputs, g * h0, fan_in=[len(ins) for _, ins, _ in self.blocks])
        self.register_buffer("mask_in", _rows_mask(rows, g * h0, self.n_inputs), persistent=False)
        self.w_hidden = nn.ParameterList()
        self.b_hidden = nn.ParameterList()
        for h_in, h_out in zip(sizes[:-1], sizes[1:]):
            bound = 1.0 / math.sqrt(h_in)
            self.w_hidden.append(nn.Parameter(torch.empty(g, h_out, h_in).uniform_(-bound, bound)))
            self.b_hidden.append(nn.Parameter(torch.empty(g, h_out).uniform_(-bound, bound)))
        rows = [(outs, range(b * hl, (b + 1) * hl)) for b, (outs, _, _) in enumerate(self.blocks)]
        self.w_out, self.b_out = _block_linear(rows, g * hl, self.n_outputs, fan_in=[hl] * g)
        self.register_buffer("mask_out", _rows_mask(rows, self.n_outputs, g * hl), persistent=False)

    def _setup_shared(self):
        classes: dict[tuple, list[int]] = {}
        for b, (_, _, layout) in enumerate(self.blocks):
            classes.setdefault(layout, []).append(b)
        self.shared = nn.ModuleList()
        order = []
        for c, members in enumerate(classes.values()):
            ins = [self.blocks[b][1] for b in members]
            outs = [self.blocks[b][0] for b in members]
            self.register_buffer(f"gather_{c}", torch.tensor(ins, dtype=torch.long), persistent=False)
            self.shared.append(_mlp([len(ins[0]), *self.hidden_sizes, len(outs[0])]))
            order.extend(i for o in outs for i in o)
        self.register_buffer("unpermute", torch.as_tensor(np.argsort(order)), persistent=False)

    # ------------------------------------------------------------------ forward
    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if x.shape[-1] != self.n_inputs:
            raise ValueError(f"FactoredMLP expects inputs of size {self.n_inputs} in the last dim, got {tuple(x.shape)}")
        lead = x.shape[:-1]
        y = getattr(self, f"_forward_{self.mode}")(x.reshape(-1, self.n_inputs))
        return y.reshape(*lead, self.n_outputs)

    def _forward_masked(self, x):
        y = self._run(self.net, x.unsqueeze(1) * self.input_masks)  # (N, G, n_out)
        return y[:, self.block_of, self.output_index]

    def _forward_independent(self, x):
        h = F.linear(x, self.w_in * self.mask_in, self.b_in)
        if not self.hidden_sizes:
            return h
        h = self._act(h).view(x.shape[0], len(self.blocks), -1).transpose(0, 1)  # (G, N, h0)
        for w, b in zip(self.w_hidden, self.b_hidden):
            h = self._act(torch.baddbmm(b.unsqueeze(1), h, w.transpose(1, 2)))
        h = h.transpose(0, 1).reshape(x.shape[0], -1)  # (N, G * h_last)
        return F.linear(h, self.w_out * self.mask_out, self.b_out)

    def _forward_shared(self, x):
        parts = [self._run(net, x[:, getattr(self, f"gather_{c}")]).flatten(1) for c, net in enumerate(self.shared)]
        return torch.cat(parts, dim=1)[:, self.unpermute]

    def _run(self, layers: nn.ModuleList, h):
        for k, layer in enumerate(layers):
            h = layer(h)
            if k < len(layers) - 1:
                h = self._act(h)
        return h

    def extra_repr(self) -> str:
        return (f"n_inputs={self.n_inputs}, n_outputs={self.n_outputs}, blocks={len(self.blocks)}, "
                f"mode={self.mode!r}, hidden_sizes={self.hidden_sizes}, activation={self.activation!r}")


def _as_graph(graph) -> FactoredGraph:
    if isinstance(graph, FactoredGraph):
        return graph
    if isinstance(graph, dict):
        return FactoredGraph.from_dict(graph)
    mask = graph.detach().cpu().numpy() if isinstance(graph, torch.Tensor) else np.asarray(graph)
    return FactoredGraph.from_matrix(mask)


def _blocks(graph: FactoredGraph) -> list[tuple[tuple[int, ...], tuple[int, ...], tuple[int, ...]]]:
    """``(output indices, parent indices, layout)`` per block; output groups with equal parents merge.

    Parent indices are ordered group by group (groups by their first index), so blocks of the same layout
    line up entry for entry: that is what the ``shared`` mode shares across.
    """
    merged: dict[frozenset, list[int]] = {}
    parents: dict[frozenset, list[str]] = {}
    for out, idx in graph.outputs.items():
        key = frozenset(graph.parents[out])
        merged.setdefault(key, []).extend(idx)
        parents.setdefault(key, sorted(graph.parents[out], key=lambda name: min(graph.inputs[name])))
    blocks = []
    for key, outs in merged.items():
        groups = parents[key]
        ins = tuple(j for name in groups for j in graph.inputs[name])
        layout = (tuple(len(graph.inputs[name]) for name in groups), len(outs))
        blocks.append((tuple(sorted(outs)), ins, layout))
    return blocks


def _mlp(sizes: Sequence[int]) -> nn.ModuleList:
    return nn.ModuleList(nn.Linear(a, b) for a, b in zip(sizes[:-1], sizes[1:]))


def _rows_mask(rows, n_rows: int, n_cols: int) -> torch.Tensor:
    mask = torch.zeros(n_rows, n_cols)
    for r, c in rows:
        mask[np.ix_(list(r), list(c))] = 1.0
    return mask


def _block_linear(rows, n_cols: int, n_rows: int, fan_in: Sequence[int]):
    """A weight and bias where each block of rows is initialised as ``nn.Linear`` over its own columns."""
    w, b = torch.zeros(n_rows, n_cols), torch.zeros(n_rows)
    for (r, c), fan in zip(rows, fan_in):
        bound = 1.0 / math.sqrt(fan)
        r, c = list(r), list(c)
        w[np.ix_(r, c)] = torch.empty(len(r), len(c)).uniform_(-bound, bound)
        b[r] = torch.empty(len(r)).uniform_(-bound, bound)
    return nn.Parameter(w), nn.Parameter(b)
