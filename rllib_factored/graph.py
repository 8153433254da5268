"""The factored graph: which input variables each output variable depends on.

A graph names groups of flat indices on both sides (``cart0`` = observation entries 0-3, ``push0`` = action
entry 0, ...) and lists, for every output group, its parent input groups. The dense 0/1 matrix over flat
indices (``mask()``) is what a Factored NN uses; the names are what people read, write in YAML and see in
errors. The plain-dict form (``to_dict`` / ``from_dict``) is the one that travels through YAML, JSON, RLlib's
``model_config`` and checkpoints.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

_KEYS = ("inputs", "outputs", "parents")


@dataclass(frozen=True, eq=False)
class FactoredGraph:
    """A bipartite graph between named groups of input indices and named groups of output indices.

    ``inputs`` and ``outputs`` map a group name to its flat indices; together a side's groups must cover
    ``0..n-1`` exactly once. ``parents`` maps every output group to the input groups it depends on.
    """

    inputs: Mapping[str, tuple[int, ...]]
    outputs: Mapping[str, tuple[int, ...]]
    parents: Mapping[str, tuple[str, ...]]

    def __post_init__(self):
        for side in ("inputs", "outputs"):
            groups = getattr(self, side)
            if not isinstance(groups, Mapping) or not groups:
                raise ValueError(f"FactoredGraph {side!r} must be a non-empty mapping of group name to indices")
            object.__setattr__(self, side, {str(k): _indices(side, k, v) for k, v in groups.items()})
            _check_partition(side, getattr(self, side))
        if not isinstance(self.parents, Mapping):
            raise ValueError("FactoredGraph 'parents' must map each output group to a list of input groups")
        parents = {}
        for out, ins in self.parents.items():
            if out not in self.outputs:
                raise ValueError(f"FactoredGraph 'parents' names unknown output group {out!r}; "
                                 f"output groups are {list(self.outputs)}")
            if isinstance(ins, str) or not isinstance(ins, Sequence):
                raise ValueError(f"FactoredGraph parents of {out!r} must be a list of input group names, got {ins!r}")
            for name in ins:
                if name not in self.inputs:
                    raise ValueError(f"FactoredGraph output group {out!r} has unknown parent {name!r}; "
                                     f"input groups are {list(self.inputs)}")
            if len(set(ins)) != len(ins):
                raise ValueError(f"FactoredGraph output group {out!r} lists a parent twice: {list(ins)}")
            parents[str(out)] = tuple(str(name) for name in ins)
        for out in self.outputs:
            if not parents.get(out):
                raise ValueError(f"FactoredGraph output group {out!r} has no parents")
        object.__setattr__(self, "parents", {out: parents[out] for out in self.outputs})

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_dict(cls, data: Mapping) -> "FactoredGraph":
        """Builds a graph from ``{"inputs": {...}, "outputs": {...}, "parents": {...}}``."""
        if isinstance(data, FactoredGraph):
            return data
        if not isinstance(data, Mapping):
            raise ValueError(f"A factored graph must be a dict with keys {list(_KEYS)}, got {type(data).__name__}")
        unknown = sorted(set(data) - set(_KEYS))
        missing = [k for k in _KEYS if k not in data]
        if unknown or missing:
            raise ValueError(f"A factored graph dict needs exactly the keys {list(_KEYS)}; "
                             f"missing {missing}, unknown {unknown}")
        return cls(inputs=data["inputs"], outputs=data["outputs"], parents=data["parents"])

    @classmethod
    def from_matrix(cls, matrix, input_names: Sequence[str] | None = None,
                    output_names: Sequence[str] | None = None) -> "FactoredGraph":
        """Builds a graph with one group per flat index from a 0/1 matrix of shape ``(n_outputs, n_inputs)``."""
        m = np.asarray(matrix)
        if m.ndim != 2 or 0 in m.shape:
            raise ValueError(f"A factored graph matrix must be 2-D (n_outputs, n_inputs), got shape {m.shape}")
        bad = np.argwhere((m != 0) & (m != 1))
        if len(bad):
            i, j = bad[0]
            raise ValueError(f"A factored graph matrix must be 0/1; entry [{i}, {j}] is {m[i, j].item()!r}")
        n_out, n_in = m.shape
        input_names = list(input_names) if input_names is not None else [f"in{j}" for j in range(n_in)]
        output_names = list(output_names) if output_names is not None else [f"out{i}" for i in range(n_out)]
        if len(input_names) != n_in or len(output_names) != n_out:
            raise ValueError(f"Got {len(output_names)} output and {len(input_names)} input names "
                             f"for a matrix of shape {m.shape}")
        return cls(inputs={name: (j,) for j, name in enumerate(input_names)},
                   outputs={name: (i,) for i, name in enumerate(output_names)},
                   parents={name: tuple(input_names[j] for j in np.flatnonzero(m[i]))
                            for i, name in enumerate(output_names)})

    def to_dict(self) -> dict:
        """The plain form: nested dicts and lists of ints and strings, ready for YAML, JSON and model_config."""
        return {"inputs": {k: list(v) for k, v in self.inputs.items()},
                "outputs": {k: list(v) for k, v in self.outputs.items()},
                "parents": {k: list(v) for k, v in self.parents.items()}}

    def dense(self) -> "FactoredGraph":
        """The same groups with every output depending on every input: the ordinary-NN baseline."""
        everything = tuple(self.inputs)
        return FactoredGraph(self.inputs, self.outputs, {out: everything for out in self.outputs})

    def expand_outputs(self, index_map: Sequence[Sequence[int]]) -> "FactoredGraph":
        """Re-indexes the outputs: output ``i`` becomes the network outputs ``index_map[i]``.

        A policy graph is over action variables; a network emits distribution inputs (two logits per binary
        action, a mean and a log-std per continuous one). This maps one onto the other, parents unchanged.
        """
        if len(index_map) != self.n_outputs:
            raise ValueError(f"expand_outputs needs one index list per output ({self.n_outputs}), got {len(index_map)}")
        outputs = {name: tuple(int(j) for i in idx for j in index_map[i]) for name, idx in self.outputs.items()}
        return FactoredGraph(self.inputs, outputs, self.parents)

    # ------------------------------------------------------------------ reading
    @property
    def n_inputs(self) -> int:
        return sum(len(v) for v in self.inputs.values())

    @property
    def n_outputs(self) -> int:
        return sum(len(v) for v in self.outputs.values())

    def parent_indices(self, output_group: str) -> tuple[int, ...]:
        """The sorted flat input indices an output group depends on."""
        return tuple(sorted(j for name in self.parents[output_group] for j in self.inputs[name]))

    def mask(self) -> np.ndarray:
        """The dense 0/1 ``float32`` array of shape ``(n_outputs, n_inputs)``: ``mask[i, j] = 1`` iff j is a parent of i."""
        m = np.zeros((self.n_outputs, self.n_inputs), dtype=np.float32)
        for out, idx in self.outputs.items():
            m[np.ix_(idx, self.parent_indices(out))] = 1.0
        return m

    def is_dense(self) -> bool:
        return bool(self.mask().all())

    def check_sizes(self, n_inputs: int, n_outputs: int, where: str = "") -> "FactoredGraph":
        """Raises a ValueError naming the side (and the groups out of range) whose size differs from the env's."""
        where = f" {where}" if where else ""
        for side, groups, have, want in (("inputs", self.inputs, self.n_inputs, n_inputs),
                                         ("outputs", self.outputs, self.n_outputs, n_outputs)):
            if have != want:
                beyond = [name for name, idx in groups.items() if max(idx) >= want]
                detail = f"; groups {beyond} index past {want - 1}" if beyond else ""
                raise ValueError(f"Factored graph has {have} {side} but{where} there are {want}{detail}")
        return self

    def __eq__(self, other):
        return isinstance(other, FactoredGraph) and self.to_dict() == other.to_dict()

    def __hash__(self):
        return hash(repr(self.to_dict()))

    # ------------------------------------------------------------------ pictures
    def __str__(self) -> str:
        width = max(len(name) for name in self.outputs)
        lines = [f"FactoredGraph: {self.n_inputs} inputs in {len(self.inputs)} groups -> "
                 f"{self.n_outputs} outputs in {len(self.outputs)} groups"]
        for out, idx in self.outputs.items():
            parents = ", ".join(self.parents[out])
            lines.append(f"  {out:<{width}} {_span(idx):>9} <- {parents}")
        return "\n".join(lines)

    def __repr__(self) -> str:
        return f"FactoredGraph.from_dict({self.to_dict()!r})"

    def draw(self, path=None, title: str | None = None):
        """Draws the bipartite graph (inputs left, outputs right, one edge per parent) like the paper's Figure 2.

        Saves a PNG when ``path`` is given; returns the matplotlib figure.
        """
        import matplotlib.pyplot as plt

        ins, outs = list(self.inputs), list(self.outputs)
        rows = max(len(ins), len(outs))
        fig, ax = plt.subplots(figsize=(6.5, 0.9 + 0.38 * rows))
        y_in = {name: rows - 1 - k * (rows - 1) / max(len(ins) - 1, 1) for k, name in enumerate(ins)}
        y_out = {name: rows - 1 - k * (rows - 1) / max(len(outs) - 1, 1) for k, name in enumerate(outs)}
        for out, parents in self.parents.items():
            for name in parents:
                ax.plot([0, 1], [y_in[name], y_out[out]], color="0.6", lw=0.8, zorder=1)
        ax.scatter([0] * len(ins), list(y_in.values()), s=90, color="tab:blue", zorder=2, label="inputs")
        ax.scatter([1] * len(outs), list(y_out.values()), s=90, color="tab:green", zorder=2, label="outputs")
        for name, y in y_in.items():
            ax.annotate(f"{name} {_span(self.inputs[name])}", (0, y), xytext=(-8, 0), textcoords="offset points",
                        ha="right", va="center", fontsize=8)
        for name, y in y_out.items():
            ax.annotate(f"{name} {_span(self.outputs[name])}", (1, y), xytext=(8, 0), textcoords="offset points",
                        ha="left", va="center", fontsize=8)
        ax.set_xlim(-0.9, 1.9)
        ax.set_ylim(-0.7, rows - 0.3)
        ax.axis("off")
        ax.set_title(title or f"{self.n_inputs} inputs -> {self.n_outputs} outputs", fontsize=10)
        fig.tight_layout()
        if path is not None:
            fig.savefig(path, dpi=120)
            plt.close(fig)
        return fig


def _indices(side: str, name, value) -> tuple[int, ...]:
    if isinstance(value, (int, np.integer)):
        value = [value]
    if isinstance(value, (str, bytes)) or not isinstance(value, (Sequence, np.ndarray)) or len(value) == 0:
        raise ValueError(f"FactoredGraph {side} group {name!r} must be a non-empty list of indices, got {value!r}")
    out = []
    for v in value:
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
            raise ValueError(f"FactoredGraph {side} group {name!r} has a non-integer index {v!r}")
        out.append(int(v))
    return tuple(out)


def _check_partition(side: str, groups: Mapping[str, tuple[int, ...]]) -> None:
    owner: dict[int, str] = {}
    for name, idx in groups.items():
        for j in idx:
            if j < 0:
                raise ValueError(f"FactoredGraph {side} group {name!r} has a negative index {j}")
            if j in owner:
                raise ValueError(f"FactoredGraph {side} groups {owner[j]!r} and {name!r} overlap at index {j}"
                                 if owner[j] != name else f"FactoredGraph {side} group {name!r} repeats index {j}")
            owner[j] = name
    missing = sorted(set(range(max(owner) + 1)) - set(owner))
    if missing:
        raise ValueError(f"FactoredGraph {side} indices {missing} are in no group "
                         f"(the groups must cover 0..{max(owner)} exactly once)")


def _span(idx: Sequence[int]) -> str:
    idx = list(idx)
    if idx == list(range(idx[0], idx[0] + len(idx))):
        return f"[{idx[0]}]" if len(idx) == 1 else f"[{idx[0]}:{idx[-1] + 1}]"
    return "[" + ",".join(map(str, idx)) + "]"


def transition_graph(observation: Mapping[str, Sequence[int]], action: Mapping[str, Sequence[int]],
                     next_parents: Mapping[str, Sequence[str]], reward_parents: Mapping[str, Sequence[str]],
                     done_parents: Sequence[str]) -> FactoredGraph:
    """The graph a transition model learns: ``(obs ‖ action) -> (next obs ‖ reward components ‖ done)``.

    Inputs are the observation groups, then the action groups shifted past the observation. Outputs are
    ``next_<group>`` for every observation group (same indices), one ``<name>`` per reward component (a
    reward term the env reports in ``info["reward_components"]``), then ``done``. ``next_parents`` is keyed
    by observation group; parents name observation and action groups.
    """
    n_obs = sum(len(v) for v in observation.values())
    inputs = {**observation, **{name: [n_obs + i for i in idx] for name, idx in action.items()}}
    outputs = {f"next_{name}": list(idx) for name, idx in observation.items()}
    outputs.update({name: [n_obs + r] for r, name in enumerate(reward_parents)})
    outputs["done"] = [n_obs + len(reward_parents)]
    missing = [name for name in observation if name not in next_parents]
    if missing:
        raise ValueError(f"transition_graph: observation groups {missing} have no entry in next_parents")
    parents = {f"next_{name}": list(next_parents[name]) for name in observation}
    parents.update({name: list(p) for name, p in reward_parents.items()})
    parents["done"] = list(done_parents)
    return FactoredGraph(inputs, outputs, parents)


def value_graph(transition: FactoredGraph) -> FactoredGraph:
    """Observation -> one value per reward component, from a :func:`transition_graph`.

    The value of reward component r depends on every observation group that can reach r's parents through
    the dynamics (the backward closure over ``next_<group>`` parents); actions drop out, since a value is a
    function of the state alone. For Multi-CartPole that is cartpole k for reward k.
    """
    observation = [name for name in transition.inputs if f"next_{name}" in transition.outputs]
    rewards = [name for name in transition.outputs if not name.startswith("next_") and name != "done"]
    if not observation or not rewards:
        raise ValueError("value_graph needs a transition graph with next_<group>, reward and done outputs")
    parents = {}
    for r in rewards:
        reach = {p for p in transition.parents[r] if p in observation}
        frontier = set(reach)
        while frontier:
            frontier = {p for g in frontier for p in transition.parents[f"next_{g}"] if p in observation} - reach
            reach |= frontier
        parents[r] = [g for g in observation if g in reach]
    inputs = {name: list(transition.inputs[name]) for name in observation}
    return FactoredGraph(inputs, {r: [k] for k, r in enumerate(rewards)}, parents)
