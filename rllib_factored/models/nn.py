"""The Factored NN: an MLP whose output ``i`` sees only the inputs that the factored graph gives it.

Output groups with the same parents form one *block* (:meth:`FactoredGraph.blocks`), computed by one
sub-network; a dense graph is one block, so in every mode the ordinary-NN baseline is exactly an ordinary MLP.
``FactoredMLP(graph, hidden_sizes, mode, activation)`` builds the mode's module; the modes differ in what the
blocks share:

``masked``       :class:`MaskedMLP`, the paper's form. One network ``f: R^n_in -> R^n_out``; block ``b`` reads
                 ``f(x * m_b)`` at its outputs. All blocks run as one batch of ``G`` masked copies of the input.
``independent``  :class:`IndependentMLP`: a separate sub-network per block, every layer one
                 :class:`BlockLinear` over the ``G`` blocks, each reading its own parents (zero-padded to the
                 largest block's count).
``shared``       :class:`SharedMLP`: the blocks of a sharing class (:meth:`FactoredGraph.sharing_classes`: the
                 graph's declared ``sharing``, else equal parent layouts) share one sub-network, run over a batch
                 of its blocks.

A block reads only its parents, so where the rows of a batch agree on a block's parents (the children of one
search node agree on everything but the actions) the block need run once per distinct parent value:
:meth:`FactoredMLP.block_rows` finds those rows, :meth:`FactoredMLP.forward_at` evaluates each block only there.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from rllib_factored.core import schema
from rllib_factored.graphs.graph_source import as_graph

ACTIVATIONS: dict[str, Callable[[torch.Tensor], torch.Tensor]] = {
    "tanh": torch.tanh, "relu": F.relu, "elu": F.elu, "silu": F.silu, "swish": F.silu, "gelu": F.gelu,
    "leaky_relu": F.leaky_relu, "linear": lambda x: x,
}


#: The Factored NN's mode where none is given: the paper's (:class:`MaskedMLP`)
DEFAULT_MODE = "masked"

class BlockLinear(nn.Module):
    """``G`` linear maps in one ``baddbmm``: ``(G, n_in, N) -> (G, n_out, N)``, samples in the last dim.

    Block ``g`` starts as ``nn.Linear(fan_in[g], rows[g])`` would, in the top-left corner of its weight; the
    padding around it starts at zero (and, with zero-padded inputs, gets no gradient that matters).
    """

    def __init__(self, groups: int, n_in: int, n_out: int, fan_in: Sequence[int] | None = None,
                 rows: Sequence[int] | None = None):
        super().__init__()
        fan_in, rows = fan_in or [n_in] * groups, rows or [n_out] * groups
        weight, bias = torch.zeros(groups, n_out, n_in), torch.zeros(groups, n_out, 1)
        for g in range(groups):
            bound = 1.0 / math.sqrt(max(fan_in[g], 1))  # a block with no parents: only its bias matters
            weight[g, :rows[g], :fan_in[g]].uniform_(-bound, bound)
            bias[g, :rows[g]].uniform_(-bound, bound)
        self.weight, self.bias = nn.Parameter(weight), nn.Parameter(bias)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.baddbmm(self.bias, self.weight, x)

    def extra_repr(self) -> str:
        g, n_out, n_in = self.weight.shape
        return f"groups={g}, n_in={n_in}, n_out={n_out}"


@dataclass(frozen=True)
class BlockRows:
    """Where to evaluate each block of a Factored NN over a batch whose rows repeat the blocks' parent values:
    ``rows[b]``, the batch rows at which block b sees each of its distinct parent values; ``index``, the mode's
    flat indices that gather those rows' inputs and scatter the results to every row of the batch."""

    rows: tuple[torch.Tensor, ...]
    index: dict

    @property
    def evaluated(self) -> int:
        """Block rows evaluated, against ``len(blocks) * N`` for the whole batch."""
        return sum(len(r) for r in self.rows)


class FactoredMLP(nn.Module):
    """``FactoredMLP(graph, hidden_sizes, mode, activation)``: ``(..., n_in) -> (..., n_out)``.

    ``graph`` is a :class:`FactoredGraph`, its dict form, or a 0/1 mask of shape ``(n_out, n_in)``; ``mode``
    picks the subclass (:data:`MODES`). ``activation`` is one of :data:`ACTIVATIONS` (RLlib's default, ``tanh``,
    unless given); the last layer is linear.
    """

    mode: str = ""

    def __new__(cls, graph=None, hidden_sizes: Sequence[int] = (64, 64), mode: str = DEFAULT_MODE, *args, **kwargs):
        if cls is FactoredMLP:
            if mode not in _BY_MODE:
                raise ValueError(f"FactoredMLP mode {mode!r} is not one of {list(MODES)}")
            cls = _BY_MODE[mode]
        return super().__new__(cls)

    def __init__(self, graph, hidden_sizes: Sequence[int] = (64, 64), mode: str | None = None,
                 activation: str = "tanh"):
        super().__init__()
        if mode not in (None, self.mode):
            raise ValueError(f"{type(self).__name__} is the {self.mode!r} mode, not {mode!r}")
        if activation not in ACTIVATIONS:
            raise ValueError(f"FactoredMLP activation {activation!r} is not one of {sorted(ACTIVATIONS)}")
        hidden_sizes = list(schema.sizes("FactoredMLP hidden_sizes", hidden_sizes, allow_empty=True))
        self.graph = as_graph(graph, "FactoredMLP graph", masks=True)
        self.hidden_sizes, self.activation = hidden_sizes, activation
        self._act = ACTIVATIONS[activation]
        self.n_inputs, self.n_outputs = self.graph.n_inputs, self.graph.n_outputs
        self.blocks = self.graph.blocks()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Any leading dims, an empty batch included; inputs of another dtype are cast to the module's."""
        if x.dim() == 0 or x.shape[-1] != self.n_inputs:
            raise ValueError(f"FactoredMLP expects inputs of size {self.n_inputs} in the last dim, got {tuple(x.shape)}")
        lead = x.shape[:-1]
        n = math.prod(lead)
        dtype = next(self.parameters()).dtype
        if n == 0:
            return x.new_zeros(*lead, self.n_outputs, dtype=dtype)
        return self._forward(x.to(dtype).reshape(n, self.n_inputs)).reshape(*lead, self.n_outputs)

    def _forward(self, x: torch.Tensor) -> torch.Tensor:
        """``(N, n_in) -> (N, n_out)``."""
        raise NotImplementedError

    def training_bytes(self, batch: int) -> int:
        """About the memory a training step at ``batch`` rows takes: the weights with their gradients and Adam's
        two moments, and every layer's activations for the backward pass, twice (their gradients)."""
        weights = sum(p.numel() * p.element_size() for p in self.parameters())
        return 4 * weights + 2 * batch * self._activation_floats() * 4

    def _activation_floats(self) -> int:
        """Floats one row of a batch holds across the layers, in this mode's layout."""
        raise NotImplementedError

    def block_rows(self, x: torch.Tensor) -> BlockRows:
        """For each block, the rows of ``x`` ``(N, n_in)`` with distinct values of its parents, and which of them
        each row's outputs come from. It holds for any batch whose rows agree on each block's parents where
        ``x``'s do: made once from one node's children, it serves every node with the same joint actions."""
        values = x.detach().cpu().numpy()
        firsts, whiches = [], []
        for block in self.blocks:
            _, first, which = np.unique(values[:, list(block.inputs)], axis=0, return_index=True, return_inverse=True)
            firsts.append(first)
            whiches.append(which.reshape(-1))
        as_tensor = lambda a: torch.as_tensor(a, device=x.device)
        index = {key: [as_tensor(a) for a in value] if isinstance(value, list) else as_tensor(value)
                 for key, value in self._block_index(firsts, whiches, len(values)).items()}
        return BlockRows(tuple(as_tensor(f) for f in firsts), index)

    def forward_at(self, x: torch.Tensor, plan: BlockRows) -> torch.Tensor:
        """``forward(x)`` ``(N, n_in) -> (N, n_out)``, each block evaluated only at ``plan``'s rows: exact where
        ``x``'s rows agree on each block's parents as those of the batch ``plan`` was made from did."""
        raise NotImplementedError

    def _block_index(self, firsts, whiches, n: int) -> dict:
        """The mode's flat indices for :meth:`forward_at`: block b runs at batch rows ``firsts[b]``, and row a of
        the batch reads its outputs from block row ``whiches[b][a]``."""
        raise NotImplementedError

    def _run(self, layers: nn.ModuleList, h: torch.Tensor) -> torch.Tensor:
        for k, layer in enumerate(layers):
            h = layer(h)
            if k < len(layers) - 1:
                h = self._act(h)
        return h

    def _index(self, name: str, index: Sequence[int], identity_size: int) -> None:
        """An index buffer, or None where it would select everything in order (skipped in forward)."""
        identity = list(index) == list(range(identity_size))
        self.register_buffer(name, None if identity else torch.tensor(list(index), dtype=torch.long), persistent=False)

    def extra_repr(self) -> str:
        return (f"n_inputs={self.n_inputs}, n_outputs={self.n_outputs}, blocks={len(self.blocks)}, "
                f"hidden_sizes={self.hidden_sizes}, activation={self.activation!r}")


class MaskedMLP(FactoredMLP):
    """The paper's form: one MLP, applied to each block's masked copy of the input."""

    mode = "masked"

    def __init__(self, graph, hidden_sizes=(64, 64), mode=None, activation="tanh"):
        super().__init__(graph, hidden_sizes, mode, activation)
        self.net = _mlp([self.n_inputs, *self.hidden_sizes, self.n_outputs])
        masks = torch.zeros(len(self.blocks), self.n_inputs, dtype=torch.bool)
        read = torch.empty(self.n_outputs, dtype=torch.long)  # output i = flat (block, i) of the (G, n_out) result
        for b, block in enumerate(self.blocks):
            masks[b, list(block.inputs)] = True
            read[list(block.outputs)] = b * self.n_outputs + torch.tensor(block.outputs)
        self.register_buffer("input_masks", masks, persistent=False)
        self.register_buffer("read", read, persistent=False)

    def _activation_floats(self):
        return len(self.blocks) * (self.n_inputs + sum(self.hidden_sizes) + self.n_outputs)

    def _forward(self, x):
        # select, not multiply: 0 * inf would be NaN, and a non-finite input would leak into other blocks
        masked = torch.where(self.input_masks, x.unsqueeze(1), 0.0).view(-1, self.n_inputs)  # (N * G, n_in)
        return self._run(self.net, masked).view(x.shape[0], -1).index_select(1, self.read)

    def _block_index(self, firsts, whiches, n):
        # every block row's masked input is one gather from the batch with a zero appended (select, not
        # multiply), and every output one gather from the network's (block rows, n_out) result
        n_in, n_out, offset = self.n_inputs, self.n_outputs, 0
        inputs, outputs = [], np.empty((n, n_out), np.int64)
        for block, first, which in zip(self.blocks, firsts, whiches):
            index = np.full((len(first), n_in), n * n_in)
            index[:, list(block.inputs)] = first[:, None] * n_in + np.asarray(block.inputs)
            inputs.append(index)
            outputs[:, list(block.outputs)] = (offset + which[:, None]) * n_out + np.asarray(block.outputs)
            offset += len(first)
        return {"inputs": np.concatenate(inputs).reshape(-1), "outputs": outputs.reshape(-1)}

    def forward_at(self, x, plan):
        x = x.to(next(self.parameters()).dtype)
        h = torch.cat([x.reshape(-1), x.new_zeros(1)]).index_select(0, plan.index["inputs"]).view(-1, self.n_inputs)
        out = self._run(self.net, h).reshape(-1).index_select(0, plan.index["outputs"])
        return out.view(len(x), self.n_outputs)


class IndependentMLP(FactoredMLP):
    """A sub-network per block, all ``G`` fused: every layer one :class:`BlockLinear`."""

    mode = "independent"

    def __init__(self, graph, hidden_sizes=(64, 64), mode=None, activation="tanh"):
        super().__init__(graph, hidden_sizes, mode, activation)
        g = len(self.blocks)
        d = max(len(b.inputs) for b in self.blocks)
        k = max(len(b.outputs) for b in self.blocks)
        pad = self.n_inputs  # blocks with fewer parents read a zero appended to the input there
        self._pad = any(len(b.inputs) < d for b in self.blocks)
        self._index("gather", [j for b in self.blocks for j in (*b.inputs, *[pad] * (d - len(b.inputs)))],
                    self.n_inputs + self._pad)
        read = torch.empty(self.n_outputs, dtype=torch.long)
        for i, block in enumerate(self.blocks):
            read[list(block.outputs)] = torch.arange(i * k, i * k + len(block.outputs))
        self._index("read", read.tolist(), g * k)
        sizes = [d, *self.hidden_sizes, k]
        last = len(sizes) - 2
        self.layers = nn.ModuleList(
            BlockLinear(g, n_in, n_out, fan_in=[len(b.inputs) for b in self.blocks] if layer == 0 else None,
                        rows=[len(b.outputs) for b in self.blocks] if layer == last else None)
            for layer, (n_in, n_out) in enumerate(zip(sizes[:-1], sizes[1:])))

    def _activation_floats(self):
        g, k, d = len(self.blocks), self.layers[-1].weight.shape[1], self.layers[0].weight.shape[2]
        return g * (d + sum(self.hidden_sizes) + k)

    def _forward(self, x):
        n = x.shape[0]
        h = x.t()  # (n_in, N): blocks are the batch of the matmuls, samples the columns
        if self._pad:
            h = F.pad(h, (0, 0, 0, 1))
        if self.gather is not None:
            h = h.index_select(0, self.gather)
        h = self._run(self.layers, h.reshape(len(self.blocks), -1, n)).reshape(-1, n)  # (G * k, N)
        if self.read is not None:
            h = h.index_select(0, self.read)
        return h.t()

    def _block_index(self, firsts, whiches, n):
        # the blocks with as many rows run fused, as in forward: per such group, its members, and one gather of their
        # rows' parents from the batch with a zero appended, shaped (S, d, rows); the outputs one gather from the
        # groups' (S, k, rows) results laid end to end
        n_in, k, d = self.n_inputs, self.layers[-1].weight.shape[1], self.layers[0].weight.shape[2]
        by_count: dict[int, list[int]] = {}
        for b, first in enumerate(firsts):
            by_count.setdefault(len(first), []).append(b)
        members, inputs, gather, start = [], [], np.empty((n, self.n_outputs), np.int64), 0
        for rows, group in by_count.items():
            index = np.full((len(group), d, rows), n * n_in)
            for j, b in enumerate(group):
                block = self.blocks[b]
                index[j, :len(block.inputs)] = firsts[b][None, :] * n_in + np.asarray(block.inputs)[:, None]
                gather[:, list(block.outputs)] = start + (j * k + np.arange(len(block.outputs))) * rows + whiches[b][:, None]
            members.append(np.asarray(group))
            inputs.append(index)
            start += len(group) * k * rows
        return {"members": members, "inputs": inputs, "gather": gather.reshape(-1)}

    def forward_at(self, x, plan):
        flat = torch.cat([x.to(next(self.parameters()).dtype).reshape(-1), x.new_zeros(1)])
        parts = []
        for members, index in zip(plan.index["members"], plan.index["inputs"]):
            h = flat.index_select(0, index.reshape(-1)).view(index.shape)  # (S, d, rows)
            for k, layer in enumerate(self.layers):
                h = torch.baddbmm(layer.bias.index_select(0, members), layer.weight.index_select(0, members), h)
                if k < len(self.layers) - 1:
                    h = self._act(h)
            parts.append(h.reshape(-1))
        out = parts[0] if len(parts) == 1 else torch.cat(parts)
        return out.index_select(0, plan.index["gather"]).view(len(x), self.n_outputs)


class SharedMLP(FactoredMLP):
    """One sub-network per sharing class, run over a batch of the class's blocks."""

    mode = "shared"

    def __init__(self, graph, hidden_sizes=(64, 64), mode=None, activation="tanh"):
        super().__init__(graph, hidden_sizes, mode, activation)
        self.classes = self.graph.sharing_classes()
        self.shared = nn.ModuleList()
        order = []
        for c, members in enumerate(self.classes):
            blocks = [self.blocks[b] for b in members]
            self._index(f"gather_{c}", [j for b in blocks for j in b.inputs], self.n_inputs)
            self.shared.append(_mlp([len(blocks[0].inputs), *self.hidden_sizes, len(blocks[0].outputs)]))
            order.extend(i for b in blocks for i in b.outputs)
        self._index("read", np.argsort(order).tolist(), self.n_outputs)

    def _activation_floats(self):
        return sum(len(members) * (len(self.blocks[members[0]].inputs) + sum(self.hidden_sizes)
                                   + len(self.blocks[members[0]].outputs)) for members in self.classes)

    def _forward(self, x):
        parts = []
        for c, net in enumerate(self.shared):
            index = getattr(self, f"gather_{c}")
            h = x if index is None else x.index_select(1, index)
            rows = x.shape[0] * len(self.classes[c])  # explicit: a class of blocks with no parents reads 0 columns
            parts.append(self._run(net, h.reshape(rows, net[0].in_features)).view(x.shape[0], -1))
        y = parts[0] if len(parts) == 1 else torch.cat(parts, dim=1)
        return y if self.read is None else y.index_select(1, self.read)

    def _block_index(self, firsts, whiches, n):
        # per sharing class, its blocks' rows of parents are one gather from the batch; the outputs one gather
        # from the classes' results laid end to end
        n_in, offset = self.n_inputs, 0
        inputs, outputs = [], np.empty((n, self.n_outputs), np.int64)
        for members in self.classes:
            inputs.append(np.concatenate([firsts[b][:, None] * n_in + np.asarray(self.blocks[b].inputs, np.int64)
                                          for b in members]))
            for b in members:
                k = len(self.blocks[b].outputs)
                outputs[:, list(self.blocks[b].outputs)] = offset + whiches[b][:, None] * k + np.arange(k)
                offset += len(firsts[b]) * k
        return {"inputs": [index.reshape(-1) for index in inputs], "outputs": outputs.reshape(-1)}

    def forward_at(self, x, plan):
        flat = x.to(next(self.parameters()).dtype).reshape(-1)
        parts = [self._run(net, flat.index_select(0, index).view(sum(len(plan.rows[b]) for b in members),
                                                                  net[0].in_features)).reshape(-1)
                 for net, index, members in zip(self.shared, plan.index["inputs"], self.classes)]
        out = (parts[0] if len(parts) == 1 else torch.cat(parts)).index_select(0, plan.index["outputs"])
        return out.view(len(x), self.n_outputs)


_BY_MODE = {cls.mode: cls for cls in (MaskedMLP, IndependentMLP, SharedMLP)}
MODES = tuple(_BY_MODE)


def _mlp(sizes: Sequence[int]) -> nn.ModuleList:
    with warnings.catch_warnings():  # a block with no parents: a first layer of 0 inputs, only its bias counts
        warnings.filterwarnings("ignore", "Initializing zero-element tensors")
        return nn.ModuleList(nn.Linear(a, b) for a, b in zip(sizes[:-1], sizes[1:]))
