"""The Factored NN: an MLP whose output ``i`` sees only the inputs that the factored graph gives it.

Output groups with the same parents form one *block*, computed by one sub-network; a dense graph is one block,
so in every mode the ordinary-NN baseline is exactly an ordinary MLP. The three modes differ in what the
blocks share:

``masked``       the paper's form. One network ``f: R^n_in -> R^n_out``; block ``b`` reads ``f(x * m_b)``
                 at its outputs. All blocks run as one batch of ``G`` masked copies of the input.
``independent``  a separate sub-network per block, all ``G`` fused: every layer is one batched matmul over the
                 blocks, each reading its own parents (zero-padded to the largest block's count).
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
        read = torch.empty(self.n_outputs, dtype=torch.long)  # output i = flat (block, i) of the (G, n_out) result
        for b, (outs, ins, _) in enumerate(self.blocks):
            masks[b, list(ins)] = 1.0
            read[list(outs)] = b * self.n_outputs + torch.tensor(outs)
        self.register_buffer("input_masks", masks, persistent=False)
        self.register_buffer("read", read, persistent=False)

    def _setup_independent(self):
        g = len(self.blocks)
        d = max(len(ins) for _, ins, _ in self.blocks)
        k = max(len(outs) for outs, _, _ in self.blocks)
        pad = self.n_inputs  # blocks with fewer parents read a zero appended to the input there
        gather = [[*ins, *[pad] * (d - len(ins))] for _, ins, _ in self.blocks]
        self._pad = any(len(ins) < d for _, ins, _ in self.blocks)
        self._register_index("gather", [j for row in gather for j in row], self.n_inputs + self._pad)
        read = torch.empty(self.n_outputs, dtype=torch.long)
        for b, (outs, _, _) in enumerate(self.blocks):
            read[list(outs)] = torch.arange(b * k, b * k + len(outs))
        self._register_index("read", read.tolist(), g * k)
        sizes = [d, *self.hidden_sizes, k]
        self.weights, self.biases = nn.ParameterList(), nn.ParameterList()
        for layer, (n_in, n_out) in enumerate(zip(sizes[:-1], sizes[1:])):
            w, b = torch.zeros(g, n_out, n_in), torch.zeros(g, n_out, 1)
            for blk, (outs, ins, _) in enumerate(self.blocks):  # each block starts as nn.Linear over its own inputs
                cols = len(ins) if layer == 0 else n_in
                rows = len(outs) if layer == len(sizes) - 2 else n_out
                bound = 1.0 / math.sqrt(cols)
                w[blk, :rows, :cols].uniform_(-bound, bound)
                b[blk, :rows].uniform_(-bound, bound)
            self.weights.append(nn.Parameter(w))
            self.biases.append(nn.Parameter(b))

    def _setup_shared(self):
        classes: dict[tuple, list[int]] = {}
        for b, (_, _, layout) in enumerate(self.blocks):
            classes.setdefault(layout, []).append(b)
        self.shared = nn.ModuleList()
        self._class_sizes = []  # inputs per block of each sharing class
        order = []
        for c, members in enumerate(classes.values()):
            ins = [self.blocks[b][1] for b in members]
            outs = [self.blocks[b][0] for b in members]
            self._register_index(f"gather_{c}", [j for row in ins for j in row], self.n_inputs)
            self._class_sizes.append(len(ins[0]))
            self.shared.append(_mlp([len(ins[0]), *self.hidden_sizes, len(outs[0])]))
            order.extend(i for o in outs for i in o)
        self._register_index("read", np.argsort(order).tolist(), self.n_outputs)

    def _register_index(self, name: str, index: list[int], identity_size: int):
        """An index buffer, or None where it would select everything in order (skipped in forward)."""
        identity = index == list(range(identity_size))
        self.register_buffer(name, None if identity else torch.tensor(index, dtype=torch.long), persistent=False)

    # ------------------------------------------------------------------ forward
    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if x.shape[-1] != self.n_inputs:
            raise ValueError(f"FactoredMLP expects inputs of size {self.n_inputs} in the last dim, got {tuple(x.shape)}")
        lead = x.shape[:-1]
        y = getattr(self, f"_forward_{self.mode}")(x.reshape(-1, self.n_inputs))
        return y.reshape(*lead, self.n_outputs)

    def _forward_masked(self, x):
        masked = (x.unsqueeze(1) * self.input_masks).view(-1, self.n_inputs)  # (N * G, n_in)
        return self._run(self.net, masked).view(x.shape[0], -1).index_select(1, self.read)

    def _forward_independent(self, x):
        n, g = x.shape[0], len(self.blocks)
        h = x.t()  # (n_in, N): blocks are the batch of the matmuls, samples the columns
        if self._pad:
            h = F.pad(h, (0, 0, 0, 1))
        if self.gather is not None:
            h = h.index_select(0, self.gather)
        h = h.reshape(g, -1, n)
        last = len(self.weights) - 1
        for k, (w, b) in enumerate(zip(self.weights, self.biases)):
            h = torch.baddbmm(b, w, h)
            if k < last:
                h = self._act(h)
        h = h.reshape(-1, n)  # (G * k, N)
        if self.read is not None:
            h = h.index_select(0, self.read)
        return h.t()

    def _forward_shared(self, x):
        parts = []
        for c, net in enumerate(self.shared):
            index = getattr(self, f"gather_{c}")
            h = x if index is None else x.index_select(1, index)
            parts.append(self._run(net, h.reshape(-1, self._class_sizes[c])).view(x.shape[0], -1))
        y = parts[0] if len(parts) == 1 else torch.cat(parts, dim=1)
        return y if self.read is None else y.index_select(1, self.read)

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
