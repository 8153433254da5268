"""The factored graph: which input variables each output variable depends on.

A graph names groups of flat indices on both sides (``cart0`` = observation entries 0-3, ``push0`` = action
entry 0, ...) and lists, for every output group, its parent input groups. The dense 0/1 matrix over flat
indices (``mask()``) is what a Factored NN uses; the names are what people read, write in YAML and see in
errors. The plain-dict form (``to_dict`` / ``from_dict``) is the one that travels through YAML, JSON, RLlib's
``model_config`` and checkpoints.

The graph also answers the two structural questions every Factored NN asks: which output groups form one
*block* (one sub-network: the groups with the same parents, :meth:`FactoredGraph.blocks`), and which blocks
*share* one sub-network (:meth:`FactoredGraph.sharing_classes`: declared by whoever writes the graph, else
inferred from equal parent layouts). A :class:`TransitionGraph` also names its observation, action, reward and
termination groups, which is what a transition model and :func:`value_graph` read.
"""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, NamedTuple, Sequence

import numpy as np

_KEYS = ("inputs", "outputs", "parents")
_OPTIONAL_KEYS = ("sharing", "transition")


class Block(NamedTuple):
    """Output groups with the same parents: one sub-network of a Factored NN.

    ``inputs`` are the parents' flat indices group by group (parent groups ordered by their first index), so
    two blocks of the same ``layout`` line up entry for entry, which is what a shared sub-network relies on.
    """

    groups: tuple[str, ...]                      # the output groups, in graph order
    outputs: tuple[int, ...]                     # their flat output indices, sorted
    parents: tuple[str, ...]                     # the parent input groups, by first index
    inputs: tuple[int, ...]                      # the parents' flat input indices, group by group
    layout: tuple[tuple[int, ...], int]          # (size of each parent group, number of outputs)


@dataclass(frozen=True, eq=False)
class FactoredGraph:
    """A bipartite graph between named groups of input indices and named groups of output indices.

    ``inputs`` and ``outputs`` map a group name to its flat indices; together a side's groups must cover
    ``0..n-1`` exactly once. ``parents`` maps every output group to the input groups it depends on (none: a
    learned constant, such as the termination of an env that never terminates).
    ``sharing`` (optional) names classes of output groups whose blocks share one sub-network in a Factored NN's
    ``shared`` mode (the cartpoles of Multi-CartPole, a robot's left and right knee); without it, blocks whose
    parents have the same layout share.
    """

    inputs: Mapping[str, tuple[int, ...]]
    outputs: Mapping[str, tuple[int, ...]]
    parents: Mapping[str, tuple[str, ...]]
    sharing: Mapping[str, tuple[str, ...]] | None = None

    def __post_init__(self):
        for side in ("inputs", "outputs"):
            groups = getattr(self, side)
            if not isinstance(groups, Mapping) or not groups:
                raise ValueError(f"FactoredGraph {side!r} must be a non-empty mapping of group name to indices")
            object.__setattr__(self, side, {k: _indices(side, k, v) for k, v in _as_strings(side, groups).items()})
            _check_partition(side, getattr(self, side))
        if not isinstance(self.parents, Mapping):
            raise ValueError("FactoredGraph 'parents' must map each output group to a list of input groups")
        parents = {}
        for out, ins in _as_strings("parents", self.parents).items():
            if out not in self.outputs:
                raise ValueError(f"FactoredGraph 'parents' names unknown output group {out!r}; "
                                 f"output groups are {list(self.outputs)}")
            if isinstance(ins, str) or not isinstance(ins, Sequence):
                raise ValueError(f"FactoredGraph parents of {out!r} must be a list of input group names, got {ins!r}")
            ins = [str(name) for name in ins]
            for name in ins:
                if name not in self.inputs:
                    raise ValueError(f"FactoredGraph output group {out!r} has unknown parent {name!r}; "
                                     f"input groups are {list(self.inputs)}")
            if len(set(ins)) != len(ins):
                raise ValueError(f"FactoredGraph output group {out!r} lists a parent twice: {list(ins)}")
            parents[out] = tuple(ins)
        missing = [out for out in self.outputs if out not in parents]
        if missing:
            raise ValueError(f"FactoredGraph 'parents' leaves out output group(s) {missing}: give each a list of "
                             f"input groups ([] for an output that depends on nothing, a learned constant)")
        object.__setattr__(self, "parents", {out: parents[out] for out in self.outputs})
        if self.sharing is not None:
            object.__setattr__(self, "sharing", self._checked_sharing(self.sharing))

    def _checked_sharing(self, sharing) -> dict[str, tuple[str, ...]]:
        if not isinstance(sharing, Mapping):
            raise ValueError("FactoredGraph 'sharing' must map a class name to a list of output groups")
        owner: dict[str, str] = {}
        out = {}
        for name, groups in _as_strings("sharing", sharing).items():
            if isinstance(groups, str) or not isinstance(groups, Sequence) or not groups:
                raise ValueError(f"FactoredGraph sharing class {name!r} must be a non-empty list of output groups")
            for g in map(str, groups):
                if g not in self.outputs:
                    raise ValueError(f"FactoredGraph sharing class {name!r} names unknown output group {g!r}")
                if g in owner:
                    raise ValueError(f"FactoredGraph output group {g!r} is in sharing classes {owner[g]!r} and {name!r}")
                owner[g] = name
            out[name] = tuple(str(g) for g in groups)
        return out

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_dict(cls, data: Mapping) -> "FactoredGraph":
        """Builds a graph from ``{"inputs": {...}, "outputs": {...}, "parents": {...}}`` (optionally ``sharing``,
        and ``transition`` for a :class:`TransitionGraph`)."""
        if isinstance(data, FactoredGraph):
            return data
        if not isinstance(data, Mapping):
            raise ValueError(f"A factored graph must be a dict with keys {list(_KEYS)}, got {type(data).__name__}")
        unknown = sorted(set(data) - set(_KEYS) - set(_OPTIONAL_KEYS))
        missing = [k for k in _KEYS if k not in data]
        if unknown or missing:
            raise ValueError(f"A factored graph dict needs the keys {list(_KEYS)} (optionally {list(_OPTIONAL_KEYS)}); "
                             f"missing {missing}, unknown {unknown}")
        fields = {k: data[k] for k in (*_KEYS, "sharing") if k in data}
        if "transition" not in data:
            return FactoredGraph(**fields)
        roles = data["transition"]
        if not isinstance(roles, Mapping) or not set(_ROLES) <= set(roles) <= {*_ROLES, *_TERMINATION_ROLES}:
            raise ValueError(f"A transition graph's 'transition' entry names its groups by role: {list(_ROLES)} "
                             f"(and optionally {list(_TERMINATION_ROLES)}), got "
                             f"{list(roles) if isinstance(roles, Mapping) else roles!r}")
        return TransitionGraph(**fields, **{k: roles[k] for k in roles})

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
        for side, names in (("input", input_names), ("output", output_names)):
            repeated = sorted({str(n) for n in names if [str(o) for o in names].count(str(n)) > 1})
            if repeated:
                raise ValueError(f"FactoredGraph.from_matrix: {side} names {repeated} are given more than once")
        return cls(inputs={name: (j,) for j, name in enumerate(input_names)},
                   outputs={name: (i,) for i, name in enumerate(output_names)},
                   parents={name: tuple(input_names[j] for j in np.flatnonzero(m[i]))
                            for i, name in enumerate(output_names)})

    def to_dict(self) -> dict:
        """The plain form: nested dicts and lists of ints and strings, ready for YAML, JSON and model_config."""
        out = {"inputs": {k: list(v) for k, v in self.inputs.items()},
               "outputs": {k: list(v) for k, v in self.outputs.items()},
               "parents": {k: list(v) for k, v in self.parents.items()}}
        if self.sharing is not None:
            out["sharing"] = {k: list(v) for k, v in self.sharing.items()}
        return out

    def dense(self) -> "FactoredGraph":
        """The same groups with every output depending on every input: the ordinary-NN baseline (one block, so
        nothing left to share)."""
        everything = tuple(self.inputs)
        return dataclasses.replace(self, parents={out: everything for out in self.outputs}, sharing=None)

    def with_sharing(self, sharing: Mapping[str, Sequence[str]] | None) -> "FactoredGraph":
        """The same graph with these sharing classes (None: inferred from parent layouts)."""
        return dataclasses.replace(self, sharing=sharing)

    def expand_outputs(self, index_map: Sequence[Sequence[int]]) -> "FactoredGraph":
        """Re-indexes the outputs: output ``i`` becomes the network outputs ``index_map[i]``.

        A policy graph is over action variables; a network emits distribution inputs (two logits per binary
        action, a mean and a log-std per continuous one). This maps one onto the other, parents and sharing
        unchanged.
        """
        if len(index_map) != self.n_outputs:
            raise ValueError(f"expand_outputs needs one index list per output ({self.n_outputs}), got {len(index_map)}")
        outputs = {name: tuple(int(j) for i in idx for j in index_map[i]) for name, idx in self.outputs.items()}
        return FactoredGraph(self.inputs, outputs, self.parents, self.sharing)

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

    def blocks(self) -> list[Block]:
        """The sub-networks a Factored NN needs: output groups with the same set of parents merge into one."""
        merged: dict[frozenset, list[str]] = {}
        for out in self.outputs:
            merged.setdefault(frozenset(self.parents[out]), []).append(out)
        blocks = []
        for groups in merged.values():
            parents = tuple(sorted(self.parents[groups[0]], key=lambda name: min(self.inputs[name])))
            outputs = tuple(sorted(i for g in groups for i in self.outputs[g]))
            blocks.append(Block(tuple(groups), outputs, parents, tuple(j for p in parents for j in self.inputs[p]),
                                (tuple(len(self.inputs[p]) for p in parents), len(outputs))))
        return blocks

    def sharing_classes(self) -> list[list[int]]:
        """Indices into :meth:`blocks` of the blocks that share one sub-network, class by class.

        With ``sharing`` declared: each class's blocks (a block not named by any class is alone), and a class
        whose blocks differ in layout is an error naming them. Without it: the blocks of equal layout.
        """
        blocks = self.blocks()
        if self.sharing is None:
            by_layout: dict[tuple, list[int]] = {}
            for b, block in enumerate(blocks):
                by_layout.setdefault(block.layout, []).append(b)
            return list(by_layout.values())
        class_of = {g: name for name, groups in self.sharing.items() for g in groups}
        classes: dict = {}  # class name, or (block,) for a block no class names
        for b, block in enumerate(blocks):
            names = {class_of.get(g) for g in block.groups}
            if len(names) > 1:
                raise ValueError(f"FactoredGraph output groups {list(block.groups)} have the same parents, so they are "
                                 f"one sub-network, but sharing puts them in different classes {sorted(map(str, names))}")
            (name,) = names
            classes.setdefault(name if name is not None else (b,), []).append(b)
        for name, members in classes.items():
            layouts = {blocks[b].layout for b in members}
            if len(layouts) > 1:
                raise ValueError(f"FactoredGraph sharing class {name!r} joins output groups whose parents differ in "
                                 f"layout: " + "; ".join(f"{list(blocks[b].groups)} <- {list(blocks[b].parents)}"
                                                         for b in members))
        return list(classes.values())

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

    # ------------------------------------------------------------------ files
    def save(self, path) -> None:
        """Writes the plain form as YAML (``rllib graph discover --out``; a tuned example's ``graph: FILE``)."""
        import yaml

        Path(path).write_text(yaml.safe_dump(self.to_dict(), sort_keys=False, default_flow_style=None))

    @classmethod
    def load(cls, path) -> "FactoredGraph":
        """Reads a graph file that :meth:`save` wrote (or any YAML/JSON of the plain form), as ``yaml.safe_load``
        does but refusing a key given twice; a missing, oversized or malformed file is a ValueError naming it."""
        from rllib_factored.core.schema import load_yaml

        path = Path(path)
        data = load_yaml(path, "graph file")
        try:
            return cls.from_dict(data)
        except ValueError as e:
            raise ValueError(f"graph file {str(path)!r}: {e}") from None

    def __eq__(self, other):
        return isinstance(other, FactoredGraph) and self.to_dict() == other.to_dict()

    def __hash__(self):
        return hash(repr(self.to_dict()))

    # ------------------------------------------------------------------ pictures
    def __str__(self) -> str:
        width = max(len(name) for name in self.outputs)
        lines = [f"{type(self).__name__}: {self.n_inputs} inputs in {len(self.inputs)} groups -> "
                 f"{self.n_outputs} outputs in {len(self.outputs)} groups"]
        for out, idx in self.outputs.items():
            parents = ", ".join(self.parents[out])
            lines.append(f"  {out:<{width}} {index_span(idx):>9} <- {parents}")
        if self.sharing:
            lines.extend(f"  shared {name}: {', '.join(groups)}" for name, groups in self.sharing.items())
        return "\n".join(lines)

    def __repr__(self) -> str:
        return f"FactoredGraph.from_dict({self.to_dict()!r})"


_ROLES = ("observation", "action", "rewards")
_TERMINATION_ROLES = ("terminations", "ends_when")  # a termination in parts; absent: one done


@dataclass(frozen=True, eq=False)
class TransitionGraph(FactoredGraph):
    """The graph a transition model learns: ``(obs ‖ action) -> (next obs ‖ reward components ‖ done)``.

    Inputs are the ``observation`` groups, then the ``action`` groups; outputs are ``next_<group>`` for every
    observation group (same indices), one group per reward component (a term the env reports in
    ``info["reward_components"]``), then the termination: ``done``, or, where an episode ends when any of its
    parts does (``ends_when="any"``: any robot fell) or when all have (``"all"``: every cartpole of Multi-CartPole
    is down), one output per part (``terminations``), each with its own parents, which a model combines
    (:meth:`~rllib_factored.models.transition_model.TransitionModel.termination_logit`). Only the combination is
    observed, so what reads termination from data (discovery, the ordinary NN) sees one ``done``
    (:meth:`single_termination`). Build one with :func:`transition_graph`.
    """

    observation: tuple[str, ...] = ()
    action: tuple[str, ...] = ()
    rewards: tuple[str, ...] = ()
    terminations: tuple[str, ...] = ("done",)
    ends_when: str = "any"

    def __post_init__(self):
        super().__post_init__()
        for role in (*_ROLES, "terminations"):
            value = getattr(self, role)
            if isinstance(value, str) or not isinstance(value, Sequence):
                raise ValueError(f"TransitionGraph {role!r} must be a list of group names, got {value!r}")
            object.__setattr__(self, role, tuple(str(g) for g in value))
        want_in = [*self.observation, *self.action]
        if not self.terminations or (len(self.terminations) == 1 and self.terminations != ("done",)):
            raise ValueError(f"TransitionGraph terminations must be ['done'], or two or more parts of which any or all "
                             f"end an episode, got {list(self.terminations)}")
        if self.ends_when not in ("any", "all"):
            raise ValueError(f"TransitionGraph ends_when must be 'any' or 'all' (of the termination's parts), got "
                             f"{self.ends_when!r}")
        if self.terminations == ("done",):  # one done is its own any and all
            object.__setattr__(self, "ends_when", "any")
        want_out = [*(self.next(g) for g in self.observation), *self.rewards, *self.terminations]
        if set(self.inputs) != set(want_in) or set(self.outputs) != set(want_out) or not self.rewards:
            raise ValueError(f"TransitionGraph groups must be inputs {want_in} and outputs {want_out} (at least one "
                             f"reward), got inputs {list(self.inputs)} and outputs {list(self.outputs)}")
        n_obs = sum(len(self.inputs[g]) for g in self.observation)
        for g in self.observation:
            if self.outputs[self.next(g)] != self.inputs[g] or max(self.inputs[g]) >= n_obs:
                raise ValueError(f"TransitionGraph observation group {g!r} must be among the first {n_obs} inputs "
                                 f"and {self.next(g)!r} must have its indices")
        tail = {g: (n_obs + k,) for k, g in enumerate((*self.rewards, *self.terminations))}
        for g, idx in tail.items():
            if self.outputs[g] != idx:
                raise ValueError(f"TransitionGraph output {g!r} must be index {idx[0]} (after the next observation, "
                                 f"reward components in order, then the termination's parts in order), got "
                                 f"{list(self.outputs[g])}")
        for side, order in (("inputs", want_in), ("outputs", want_out)):  # the roles' order, whatever the dict's
            object.__setattr__(self, side, {g: getattr(self, side)[g] for g in order})
        object.__setattr__(self, "parents", {g: self.parents[g] for g in want_out})

    @staticmethod
    def next(group: str) -> str:
        """The output group of an observation group's next value."""
        return f"next_{group}"

    @property
    def n_obs(self) -> int:
        return sum(len(self.inputs[g]) for g in self.observation)

    @property
    def n_rewards(self) -> int:
        return len(self.rewards)

    def single_termination(self) -> "TransitionGraph":
        """The same graph with one ``done`` reading every part's parents: what data shows of a termination whose
        parts are not observed (a discovery's, a check's view of this graph)."""
        if self.terminations == ("done",):
            return self
        parts, n = set(self.terminations), self.n_obs + self.n_rewards
        parents = set().union(*(self.parents[t] for t in self.terminations))
        keep = [g for g in self.outputs if g not in parts]
        sharing = None if self.sharing is None else {
            name: kept for name, groups in self.sharing.items() if (kept := [g for g in groups if g not in parts])}
        return TransitionGraph({g: list(v) for g, v in self.inputs.items()},
                               {**{g: list(self.outputs[g]) for g in keep}, "done": [n]},
                               {**{g: list(self.parents[g]) for g in keep},
                                "done": [g for g in self.inputs if g in parents]},
                               sharing, observation=self.observation, action=self.action, rewards=self.rewards,
                               ends_when="any")

    def dense(self) -> "TransitionGraph":
        """The ordinary NN's graph: every output reads every input, and the termination is one ``done`` (a
        termination's parts each reading everything would be one block anyway)."""
        return FactoredGraph.dense(self.single_termination())

    def carried(self) -> np.ndarray:
        """Per observation entry, whether its next value is learned as a change from its current one: where the
        graph has the identity edge ``next_g <- g``. A fluent the env overwrites from other variables (an RDDL
        ``prevProd' = curProd``) has no such edge, and its next value is learned as a level, so that no prediction
        of it reads g: every learned next-state output then depends on its graph parents and on no other input."""
        carried = np.ones(self.n_obs, dtype=bool)
        for g in self.without_identity():
            carried[list(self.inputs[g])] = False
        return carried

    def without_identity(self) -> list[str]:
        """The observation groups whose next value the graph says does not read them (no ``next_g <- g``)."""
        return [g for g in self.observation if g not in self.parents[self.next(g)]]

    def ancestors(self, reward: str) -> set[str]:
        """The observation groups that can reach a reward component through the dynamics (the backward closure
        over the next-observation parents): what its value depends on."""
        observation = set(self.observation)
        reach = {p for p in self.parents[reward] if p in observation}
        frontier = set(reach)
        while frontier:
            frontier = {p for g in frontier for p in self.parents[self.next(g)] if p in observation} - reach
            reach |= frontier
        return reach

    def rewards_reached(self, action: str) -> list[str]:
        """The reward components an action group reaches: directly, or through the next value of an observation
        group that is one of the reward's ancestors."""
        moves = {g for g in self.observation if action in self.parents[self.next(g)]}
        return [r for r in self.rewards if action in self.parents[r] or moves & self.ancestors(r)]

    def to_dict(self) -> dict:
        roles = {role: list(getattr(self, role)) for role in _ROLES}
        if self.terminations != ("done",):
            roles.update(terminations=list(self.terminations), ends_when=self.ends_when)
        return {**super().to_dict(), "transition": roles}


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


def _as_strings(side: str, groups: Mapping) -> dict:
    """Group names are strings, whatever YAML made of them (a group named 1 is "1"); two names that are one
    string (1 and "1") are an error naming both, not one group silently merged into the other."""
    out, given = {}, {}
    for name, value in groups.items():
        if not isinstance(name, (str, int)) or isinstance(name, bool):
            raise ValueError(f"FactoredGraph {side} group name {name!r} must be a string (an int is read as one)")
        if str(name) in out:
            raise ValueError(f"FactoredGraph {side} groups {given[str(name)]!r} and {name!r} are one name as strings "
                             f"(group names are strings): rename one")
        out[str(name)], given[str(name)] = value, name
    return out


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
    top = max(owner)
    if top + 1 != len(owner):  # the gaps from the sorted indices, not a set over the range (a typo of 3e9: 9 GB)
        held = sorted(owner)
        gaps = [(a + 1, b) for a, b in zip([-1, *held], held) if b > a + 1]
        shown = [j for lo, hi in gaps for j in range(lo, min(hi, lo + 6))][:6]
        count = sum(hi - lo for lo, hi in gaps)
        listed = ", ".join(map(str, shown))
        listed = f"[{listed}]" if count == len(shown) else f"[{listed}, ...] ({count:,} of them)"
        raise ValueError(f"FactoredGraph {side} indices {listed} are in no group "
                         f"(the groups must cover 0..{top} exactly once)")


def index_span(idx: Sequence[int]) -> str:
    idx = list(idx)
    if idx == list(range(idx[0], idx[0] + len(idx))):
        return f"[{idx[0]}]" if len(idx) == 1 else f"[{idx[0]}:{idx[-1] + 1}]"
    return "[" + ",".join(map(str, idx)) + "]"


def transition_graph(observation: Mapping[str, Sequence[int]], action: Mapping[str, Sequence[int]],
                     next_parents: Mapping[str, Sequence[str]], reward_parents: Mapping[str, Sequence[str]],
                     done_parents: Sequence[str] | Mapping[str, Sequence[str]],
                     sharing: Mapping[str, Sequence[str]] | None = None, ends_when: str = "any") -> TransitionGraph:
    """A :class:`TransitionGraph` from its parts. The action groups' indices count from 0 and are shifted past
    the observation; ``next_parents`` is keyed by observation group; parents name observation and action
    groups; ``done_parents`` is ``done``'s parents, or, for a termination in parts, a mapping of each part's output
    group to its parents, and ``ends_when`` says whether ``"any"`` part or ``"all"`` of them end an episode;
    ``sharing`` (optional) names classes of output groups, as in :class:`FactoredGraph`."""
    n_obs = sum(len(v) for v in observation.values())
    inputs = {**observation, **{name: [n_obs + i for i in idx] for name, idx in action.items()}}
    outputs = {TransitionGraph.next(name): list(idx) for name, idx in observation.items()}
    outputs.update({name: [n_obs + r] for r, name in enumerate(reward_parents)})
    terminations = dict(done_parents) if isinstance(done_parents, Mapping) else {"done": done_parents}
    outputs.update({name: [n_obs + len(reward_parents) + k] for k, name in enumerate(terminations)})
    missing = [name for name in observation if name not in next_parents]
    if missing:
        raise ValueError(f"transition_graph: observation groups {missing} have no entry in next_parents")
    parents = {TransitionGraph.next(name): list(next_parents[name]) for name in observation}
    parents.update({name: list(p) for name, p in reward_parents.items()})
    parents.update({name: list(p) for name, p in terminations.items()})
    return TransitionGraph(inputs, outputs, parents, sharing, observation=list(observation), action=list(action),
                           rewards=list(reward_parents), terminations=list(terminations), ends_when=ends_when)


def policy_graph(transition: TransitionGraph, unreached: str = "none") -> FactoredGraph:
    """Observation -> action components, from a :class:`TransitionGraph` (one discovered from data, say).

    Action component a sees the observation groups that are ancestors (:meth:`TransitionGraph.ancestors`) of the
    reward components a reaches (:meth:`TransitionGraph.rewards_reached`). For BitFlip that is bit i and target i
    for flip i. An action that reaches no reward but the termination (RDDL CartPole's force: its reward is 1 a step,
    so the return is how long the episode lasts) sees the termination's ancestors instead. An action that reaches
    neither has nothing it should see: by default (``unreached="none"``) it
    gets no parents, a learned constant (Wildfire's ``cut-out`` on a cell the CPF masks out). With
    ``unreached="all"`` it sees every observation group instead: what a graph found from data says there is that
    the data showed no path, not that there is none. Either way one :class:`UnreachedActionWarning` names them.
    """
    if unreached not in ("none", "all"):
        raise ValueError(f"policy_graph: unreached must be 'none' or 'all', got {unreached!r}")
    if not isinstance(transition, TransitionGraph):
        raise ValueError(f"policy_graph needs a TransitionGraph, got {type(transition).__name__}")
    # TransitionGraph.rewards_reached for every action at once, by reward: a reward is reached by the actions that
    # read it or move one of its ancestors (RecSim-3: 9,000 actions, 90 rewards, 2,411 observation groups)
    actions = set(transition.action)
    movers = {g: {p for p in transition.parents[transition.next(g)] if p in actions} for g in transition.observation}
    ancestors = {r: transition.ancestors(r) for r in (*transition.rewards, *transition.terminations)}

    def reached_by(outputs) -> dict[str, list[str]]:
        reaches: dict[str, list[str]] = {a: [] for a in transition.action}
        for r in outputs:
            for a in {p for p in transition.parents[r] if p in actions}.union(*(movers[g] for g in ancestors[r])):
                reaches[a].append(r)
        return reaches

    reaches = reached_by(transition.rewards)
    # an action that reaches no reward but moves when the episode ends reaches the return through it (CartPole's
    # force, where the reward is 1 a step): it sees the termination's ancestors
    ends = reached_by(transition.terminations)
    reaches = {a: r or ends[a] for a, r in reaches.items()}
    seen: dict[tuple, list[str]] = {}  # the observation groups seen, once per set of outputs reached
    for rewards in map(tuple, reaches.values()):
        if rewards not in seen:
            union = set().union(*(ancestors[r] for r in rewards))
            seen[rewards] = [g for g in transition.observation if g in union]
    lost = [a for a in transition.action if not seen[tuple(reaches[a])]]
    parents = {a: seen[tuple(reaches[a])] or (list(transition.observation) if unreached == "all" else [])
               for a in transition.action}
    if lost:
        what = "sees every observation group" if unreached == "all" else "gets no parents (a learned constant)"
        shown = ", ".join(map(repr, lost[:6])) + (f" and {len(lost) - 6} more" if len(lost) > 6 else "")
        warnings.warn(f"policy_graph: {len(lost)} action group(s) reach neither a reward component nor the "
                      f"termination, so no observation matters to them; each {what}: {shown}",
                      UnreachedActionWarning, stacklevel=2)
    n_obs = transition.n_obs
    return FactoredGraph({g: list(transition.inputs[g]) for g in transition.observation},
                         {a: [i - n_obs for i in transition.inputs[a]] for a in transition.action}, parents)


class UnreachedActionWarning(UserWarning):
    """An action group that reaches no reward, given no parents (or every observation) in a policy graph."""


def value_graph(transition: TransitionGraph) -> FactoredGraph:
    """Observation -> one value per reward component, from a :class:`TransitionGraph`.

    The value of reward component r depends on its ancestors (:meth:`TransitionGraph.ancestors`: every
    observation group that can reach r's parents through the dynamics); actions drop out, since a value is
    a function of the state alone. For Multi-CartPole that is cartpole k for reward k. A reward that reads nothing
    (RDDL CartPole's 1 a step) sums to the episode's length: its value reads what the termination does.
    """
    if not isinstance(transition, TransitionGraph):
        raise ValueError(f"value_graph needs a TransitionGraph (observation, action, rewards named), got "
                         f"{type(transition).__name__}")
    parents = {}
    ending = set().union(*(transition.ancestors(t) for t in transition.terminations))
    for r in transition.rewards:
        reach = transition.ancestors(r) or ending
        parents[r] = [g for g in transition.observation if g in reach]
    inputs = {name: list(transition.inputs[name]) for name in transition.observation}
    return FactoredGraph(inputs, {r: [k] for k, r in enumerate(transition.rewards)}, parents)
