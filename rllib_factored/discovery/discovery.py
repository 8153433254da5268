"""Factored graphs from data: :func:`discover` a transition graph from logged transitions, :func:`check_graph` a
hand-written one against them.

The method is Causal Dynamics Learning's (Wang et al. 2022): an output of the transition (a next-state group, a
reward component, termination) depends on an input group when a model that sees the group predicts it better
on held-out transitions than one that does not (the gain, in nats per transition: an estimate of the
conditional mutual information). All ``O x (1 + G)`` models are one :class:`~.held_out.CandidateModels`, fit together.
An edge is kept where its gain beats that of shuffled copies of real inputs (decoys: the null) significantly,
Bonferroni-corrected so that the chance of any false edge is at most ``alpha``, and by at least ``min_gain``
nats per transition in which the input acts (``min_gain`` times its activity: the fraction of transitions in which
it is away from its most common value) and ``relative`` of the output's strongest input's. The rule, its
constants and the measurements behind them are in ``docs/guide.md``, "How discovery decides".
"""

from __future__ import annotations

import dataclasses
import gzip
import json
import time
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np
import pandas as pd

from rllib_factored.discovery.held_out import (
    held_out_loglik,
    input_activity,
    leave_one_out,
    over_the_null,
    with_decoys,
)
from rllib_factored.graphs.graph import FactoredGraph, TransitionGraph, policy_graph, transition_graph, value_graph
from rllib_factored.models.transitions import Progress, Transitions


# ------------------------------------------------------------------------------------------------- groups
def transition_groups(groups, transitions: Transitions) -> TransitionGraph:
    """The groups to discover over, as a dense :class:`TransitionGraph` of the transitions' widths.

    ``groups``: a TransitionGraph (an env's own: its groups, not its edges), or a dict
    ``{"observation": {name: [indices]}, "action": {name: [indices]}, "rewards": [names]}`` with any key left out
    meaning one group per entry (``obs0``, ``action0``, ``reward0``, ...), or None for all of them so.
    """
    n_obs, n_act, n_rew = transitions.obs.shape[1], transitions.action.shape[1], transitions.rewards.shape[1]
    if isinstance(groups, TransitionGraph):
        graph = groups.single_termination()
    else:
        if groups is not None and not isinstance(groups, Mapping):
            raise ValueError(f"discovery groups must be a TransitionGraph or a dict with 'observation', 'action', "
                             f"'rewards', got {type(groups).__name__}")
        groups = dict(groups or {})
        unknown = sorted(set(groups) - {"observation", "action", "rewards"})
        if unknown:
            raise ValueError(f"discovery groups: unknown key(s) {unknown}; the keys are observation, action, rewards")
        obs = groups.get("observation") or {f"obs{i}": [i] for i in range(n_obs)}
        act = groups.get("action") or {f"action{i}": [i] for i in range(n_act)}
        rewards = list(groups.get("rewards") or [f"reward{k}" for k in range(n_rew)])
        everything = [*obs, *act]
        graph = transition_graph(obs, act, {g: everything for g in obs}, {r: everything for r in rewards},
                                 everything)
    widths = (graph.n_obs, graph.n_inputs - graph.n_obs, graph.n_rewards)
    if widths != (n_obs, n_act, n_rew):
        raise ValueError(f"discovery groups cover {widths[0]} observation, {widths[1]} action and {widths[2]} reward "
                         f"entries, but the transitions have {n_obs}, {n_act} and {n_rew}")
    return graph.dense()


def derived_kind(graph: FactoredGraph, groups: TransitionGraph) -> str:
    """``"policy"`` or ``"value"``: what a graph that is not a transition graph is over ``groups``'s observation
    (the action groups, or the reward components); any other graph is an error naming both sides. ``rllib graph
    check`` asks it before it collects a transition, the check again against what was discovered."""
    kinds = {"policy": list(groups.action), "value": list(groups.rewards)}
    kind = next((k for k, outs in kinds.items() if sorted(graph.outputs) == sorted(outs)), None)
    if list(graph.inputs) != list(groups.observation) or kind is None:
        raise ValueError(f"check: a graph that is not a transition graph must be a policy graph (the observation "
                         f"groups {list(groups.observation)} -> the action groups {kinds['policy']}) or a value "
                         f"graph (-> the reward components {kinds['value']}); got {list(graph.inputs)} -> "
                         f"{list(graph.outputs)}")
    return kind


# ------------------------------------------------------------------------------------------------- discovery
@dataclass(frozen=True)
class Discovery:
    """What :func:`discover` found: the graph, and one row per candidate edge in ``edges`` (``output``, ``input``,
    ``gain`` in nats per transition, ``null`` the output's decoy gain, ``z`` and ``p_value`` of the gain over it,
    ``activity`` the input's fraction of transitions away from its most common value, ``shown`` where it passes the
    rule, ``kept``, ``forced`` for the identity edges ``next_g <- g`` (kept, shown or
    not), ``fallback`` for an output's best input kept because none passed).

    An identity edge's score is whether next_g's value depends on g (``identity_score`` ``"value"``). Discoveries
    saved before that scored g's change (``"change"``); they check every graph but one without an identity edge."""

    graph: TransitionGraph
    edges: pd.DataFrame
    alpha: float
    min_gain: float
    relative: float
    null_spread: float
    n_fit: int
    n_test: int
    seconds: float
    identity_score: str = "value"

    def check(self, graph: FactoredGraph) -> "GraphCheck":
        """This discovery's verdict on ``graph``: a transition graph over the same groups (:func:`check_graph`), or
        a policy or value graph over its observation groups, checked against the one the discovered transition
        graph gives (:func:`~rllib_factored.graphs.graph.policy_graph`, :func:`~rllib_factored.graphs.graph.value_graph`)."""
        if not isinstance(graph, TransitionGraph):
            return self._check_derived(graph)
        graph = graph.single_termination()  # the data shows only the OR of a termination's parts
        if list(graph.inputs) != list(self.graph.inputs) or list(graph.outputs) != list(self.graph.outputs):
            raise ValueError(f"check: the graph's groups {list(graph.inputs)} -> {list(graph.outputs)} are not the "
                             f"discovered ones {list(self.graph.inputs)} -> {list(self.graph.outputs)}")
        lacking = graph.without_identity()
        if lacking and self.identity_score != "value":
            raise ValueError(f"check: the graph has no identity edge next_g <- g for {lacking[:3]}"
                             f"{' ...' if len(lacking) > 3 else ''}, and this discovery scored identity edges on g's "
                             f"change, not on next_g's value (it was saved by an older rllib-factored): refit it")
        edges = self.edges.copy()
        edges["in_graph"] = [p in graph.parents[o] for o, p in zip(edges.output, edges.input)]
        # an identity edge the graph lacks is missing where the data shows next_g's value depends on g
        edges["verdict"] = np.select([edges.in_graph & edges.forced, edges.in_graph & edges.kept, edges.in_graph,
                                      edges.shown], ["identity", "supported", "unsupported", "missing"], "absent")
        return GraphCheck(self, edges)

    def _check_derived(self, graph: FactoredGraph) -> "GraphCheck":
        """A policy graph (observation -> action groups) or value graph (-> reward components) against the one
        derived from the discovered transition graph; each edge's ``via`` names the reward components behind it."""
        found = self.graph
        kind = derived_kind(graph, found)
        derived = (policy_graph if kind == "policy" else value_graph)(found)
        ancestors = {r: found.ancestors(r) for r in found.rewards}
        reached = {a: found.rewards_reached(a) for a in found.action} if kind == "policy" else {}

        def via(out: str, g: str) -> str:  # the reward components that give out <- g
            if kind == "value":
                return out if g in ancestors[out] else ""
            return " ".join(r for r in reached[out] if g in ancestors[r])

        edges = pd.DataFrame([{"output": o, "input": g, "in_graph": g in graph.parents[o],
                               "derived": g in derived.parents[o], "via": via(o, g)}
                              for o in graph.outputs for g in graph.inputs])
        edges["verdict"] = np.select([edges.in_graph & edges.derived, edges.in_graph, edges.derived],
                                     ["supported", "unsupported", "missing"], "absent")
        return GraphCheck(self, edges, kind)

    def decide(self, *, alpha: float | None = None, min_gain: float | None = None, relative: float | None = None,
               transitions: Transitions | None = None) -> "Discovery":
        """The rule applied again to these scores with other settings (None keeps this discovery's), without a
        refit. A discovery saved before the rule read each input's activity has none stored: it needs the
        ``transitions`` it was fit on, to measure it."""
        alpha, min_gain, relative = (self.alpha if alpha is None else alpha,
                                     self.min_gain if min_gain is None else min_gain,
                                     self.relative if relative is None else relative)
        check_rule("decide", alpha, min_gain, relative)
        edges = self.edges
        if transitions is not None:
            activity = input_activity(self.graph, transitions)
            edges = edges.assign(activity=edges.input.map(activity))
        elif "activity" not in edges:
            raise ValueError("decide: this discovery was saved before discovery measured each input's activity; "
                             "pass the transitions it was fit on (transitions=)")
        # done has no parent only where no transition terminated (otherwise its best input stands, as a fallback)
        graph, edges = _decide(self.graph, edges, alpha, min_gain, relative, never_done=not self.graph.parents["done"])
        return dataclasses.replace(self, graph=graph, edges=edges, alpha=alpha, min_gain=min_gain, relative=relative)

    def save(self, path) -> None:
        """Writes the graph, the scores and the rule's settings as JSON (gzipped where ``path`` ends in ``.gz``),
        so a graph can be checked against this discovery again without refitting."""
        meta = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name not in ("graph", "edges")}
        text = json.dumps({**meta, "graph": self.graph.to_dict(), "edges": self.edges.to_dict("list")})
        opener = gzip.open if str(path).endswith(".gz") else open
        with opener(path, "wt") as f:
            f.write(text)

    @classmethod
    def load(cls, path) -> "Discovery":
        """Reads what :meth:`save` wrote; a missing or foreign file is a ValueError naming it."""
        opener = gzip.open if str(path).endswith(".gz") else open
        try:
            with opener(path, "rt") as f:
                data = json.load(f)
            fields = {f.name for f in dataclasses.fields(cls)}
            if isinstance(data, dict) and set(data) == fields - {"identity_score"}:
                data["identity_score"] = "change"  # saved before identity edges were scored on the value
            if not isinstance(data, dict) or set(data) != fields:
                raise ValueError(f"it has keys {sorted(data) if isinstance(data, dict) else type(data).__name__}, "
                                 f"not {sorted(fields)}")
            return cls(**{**data, "graph": FactoredGraph.from_dict(data["graph"]),
                          "edges": pd.DataFrame(data["edges"])})
        except (OSError, EOFError, ValueError) as e:  # EOFError: a gzip cut short
            raise ValueError(f"discovery file {str(path)!r} cannot be read: {e}") from None

    def __str__(self) -> str:
        tested = int((~self.edges.forced).sum())
        lines = [f"{int(self.edges.kept.sum())} of {len(self.edges)} candidate edges kept ({tested} tested against "
                 f"decoys, at {self.alpha}/{tested}, gain over the null >= {self.min_gain} nats per transition "
                 f"in which the input acts and >= {self.relative} of the output's strongest; null spread {self.null_spread:.3g} nats); fit on {self.n_fit:,} transitions, scored on {self.n_test:,} held "
                 f"out, {self.seconds:.1f} s"]
        for out, rows in self.edges.groupby("output", sort=False):
            kept = rows[rows.kept | rows.fallback]
            parents = ", ".join(f"{r.input} ({'identity' if r.forced else f'{r.gain:.3g}, z {r.z:.1f}'}"
                                f"{': no input passes, the best stands' if r.fallback else ''})"
                                for r in kept.itertuples())
            lines.append(f"  {out} <- {parents or '(none: no transition terminates)'}")
        return "\n".join(lines)


def discover(transitions: Transitions, groups=None, *, alpha: float = 0.01, min_gain: float = 0.1,
             relative: float = 0.2, decoys: int = 6, hidden_sizes: Sequence[int] = (32, 32), max_steps: int = 3000, batch_size: int = 256,
             lr: float = 3e-3, seed: int = 0, outputs: Sequence[str] | None = None,
             progress: Progress | None = None) -> Discovery:
    """The transition graph the data supports, over ``groups`` (see :func:`transition_groups`), with a score
    per candidate edge (the module docstring states the score and the rule). ``outputs``: fit only these output
    groups' models (what :func:`~rllib_factored.discovery.graph_screen.screen_graph` names); the others keep every input,
    untested, and have no rows in ``edges``."""
    check_rule("discover", alpha, min_gain, relative)
    if int(max_steps) < 1:
        raise ValueError(f"discover: max_steps must be >= 1, got {max_steps!r}")
    if int(decoys) < 2:
        raise ValueError(f"discover: decoys must be >= 2 (the null's spread is estimated from them), got {decoys!r}")
    start = time.perf_counter()
    dense = transition_groups(groups, transitions)
    fitted = list(dense.outputs) if outputs is None else list(outputs)
    unknown = [o for o in fitted if o not in dense.outputs]
    if unknown or not fitted:
        raise ValueError(f"discover: outputs must name some of the output groups {list(dense.outputs)}, got "
                         f"{list(outputs)}")
    widened, data = with_decoys(dense, transitions, [list(dense.inputs[g]) for g in _spread(dense, decoys)], seed)
    every_but_one = leave_one_out(widened)
    ll, _, n_fit, n_test = held_out_loglik(widened, data, {o: every_but_one for o in fitted}, hidden_sizes,
                                           max_steps, batch_size, lr, seed, progress)
    gain = (ll[:, :, :1] - ll[:, :, 1:]).mean(0)                   # (outputs, real inputs + decoys)
    real, null = gain[:, :len(dense.inputs)], gain[:, len(dense.inputs):]
    offset, spread, z = over_the_null(real, null)
    forced = {(dense.next(g), g) for g in dense.observation}
    activity = input_activity(dense, transitions)
    from scipy import stats

    rows = []
    for o, out in enumerate(fitted):
        for g, name in enumerate(dense.inputs):
            rows.append({"output": out, "input": name, "gain": float(real[o, g]), "null": float(offset[o, 0]),
                         "z": float(z[o, g]), "p_value": float(stats.norm.sf(z[o, g])), "forced": (out, name) in forced,
                         "activity": activity[name]})
    # an env that never terminates: done is the same in every transition, and depends on nothing
    graph, edges = _decide(dense, pd.DataFrame(rows), alpha, min_gain, relative, never_done=not transitions.done.any())
    return Discovery(graph, edges, alpha, min_gain, relative, spread, n_fit, n_test, time.perf_counter() - start)


def check_rule(caller: str, alpha: float, min_gain: float, relative: float) -> None:
    """The rule's constants in range, or a ValueError naming ``caller`` and the constant."""
    if not 0 < alpha < 1:
        raise ValueError(f"{caller}: alpha must be in (0, 1), got {alpha!r}")
    if min_gain < 0:
        raise ValueError(f"{caller}: min_gain must be >= 0, got {min_gain!r}")
    if not 0 <= relative < 1:
        raise ValueError(f"{caller}: relative must be in [0, 1), got {relative!r}")


def _decide(dense: TransitionGraph, edges: pd.DataFrame, alpha: float, min_gain: float, relative: float,
            never_done: bool) -> tuple[TransitionGraph, pd.DataFrame]:
    """The rule (module docstring) on the scores: the graph, and ``edges`` with ``shown``, ``kept`` and
    ``fallback`` set."""
    edges = edges.copy()
    over = edges.gain - edges.null
    tested = ~edges.forced
    strongest = over.where(tested, -np.inf).groupby(edges.output, sort=False).transform("max")
    # min_gain per transition in which the input acts; relative is of the output's strongest gain per transition
    # (scaled by activity too, it kept GameOfLife-1's far cells' set actions at 5,000: three false edges)
    threshold = np.maximum(min_gain * edges.activity, relative * strongest)
    edges["shown"] = (edges.p_value < alpha / int(tested.sum())) & (over >= threshold)
    edges["kept"] = edges.forced | edges.shown
    edges["fallback"] = False
    parents = dict(dense.parents)  # an output not fitted keeps every input
    for out, chosen in edges.groupby("output", sort=False):
        kept = chosen[chosen.kept]
        if kept.empty and out == "done" and never_done:
            parents[out] = []
            continue
        if kept.empty:  # the output varies, yet no input passes: the best-scoring one stands, marked (a constant
            kept = chosen.nlargest(1, "z")  # reward keeps it too: the policy graph is derived through the rewards)
            edges.loc[kept.index, "fallback"] = True
        parents[out] = list(kept.input)
    return dataclasses.replace(dense, parents=parents), edges


def _spread(dense: TransitionGraph, k: int) -> list[str]:
    """The ``k`` input groups discovery's decoys copy, spread over the inputs."""
    names = list(dense.inputs)
    return [names[j * len(names) // k] for j in range(k)]


# ------------------------------------------------------------------------------------------------- checking
def edges_of(graph: FactoredGraph) -> set[tuple[str, str]]:
    """The (output, input) edges of a graph, without a transition graph's identity edges ``next_g <- g``."""
    identity = {(TransitionGraph.next(g), g) for g in getattr(graph, "observation", ())}
    return {(out, p) for out, parents in graph.parents.items() for p in parents} - identity


def recovery(found, truth: FactoredGraph, without: Sequence[str] = ()) -> dict:
    """Edge precision and recall of ``found`` (a graph, or a :class:`Discovery`: its kept edges, an output's
    fallback parent not counted) against ``truth``, identity edges and the outputs ``without`` left out; and the
    edges each lacks."""
    if isinstance(found, Discovery):
        kept = found.edges[found.edges.kept & ~found.edges.forced]
        found_edges = set(zip(kept.output, kept.input))
    else:
        found_edges = edges_of(found)
    if isinstance(truth, TransitionGraph):  # discovered from data, which shows only a termination's OR
        truth = truth.single_termination()
    found_edges = {e for e in found_edges if e[0] not in without}
    true_edges = {e for e in edges_of(truth) if e[0] not in without}
    hits = len(found_edges & true_edges)
    return {"precision": hits / len(found_edges) if found_edges else 1.0,
            "recall": hits / len(true_edges) if true_edges else 1.0,
            "extra": sorted(found_edges - true_edges), "missing": sorted(true_edges - found_edges)}


@dataclass(frozen=True)
class GraphCheck:
    """A graph checked against data: ``edges`` is :class:`Discovery`'s table with ``in_graph`` and ``verdict``
    (``supported``, ``unsupported``: the graph has it, the data does not show it; ``missing``: the data shows it,
    the graph lacks it, an identity edge ``next_g <- g`` included where next_g's value depends on g; ``absent``;
    ``identity``: the graph has that edge, which is never tested as unsupported). For a transition graph the rows
    are :class:`Discovery`'s, with their scores; for a policy or value graph (``kind``) they say whether the
    discovered transition graph gives the edge (``derived``) and through which reward components (``via``)."""

    discovery: Discovery
    edges: pd.DataFrame
    kind: str = "transition"

    @property
    def missing(self) -> pd.DataFrame:
        return self.edges[self.edges.verdict == "missing"]

    @property
    def unsupported(self) -> pd.DataFrame:
        return self.edges[self.edges.verdict == "unsupported"]

    def __str__(self) -> str:
        d = self.discovery
        supported = int((self.edges.verdict == "supported").sum())
        if self.kind != "transition":
            lines = [f"{supported} of the {self.kind} graph's {supported + len(self.unsupported)} edges given by the "
                     f"discovered transition graph, {len(self.missing)} it gives that the graph lacks (an edge "
                     + ("a <- s where s reaches a reward component that a reaches" if self.kind == "policy" else
                        "r <- s where s reaches reward component r")
                     + f"; fit on {d.n_fit:,} transitions)"]
            why = lambda r: f" (via {r.via})" if r.via else ""
        else:
            lines = [f"{supported} of the graph's {supported + len(self.unsupported)} tested edges supported by the "
                     f"data, {len(self.missing)} edges the data shows that the graph lacks (fit on {d.n_fit:,} "
                     f"transitions, scored on {d.n_test:,} held out; rule: above the decoys' null at {d.alpha}/m, "
                     f"gain over it >= {d.min_gain} nats per transition in which the input acts and >= {d.relative} "
                     f"of the output's strongest)"]
            why = lambda r: f": gain {r.gain:.3g} nats (null {r.null:.3g}), z = {r.z:.1f}"
        for title, rows in (("missing from the graph (the data shows them)", self.missing),
                            ("in the graph, not shown by the data", self.unsupported)):
            if len(rows):
                lines.append(f"{title}:")
                lines.extend(f"  {r.output} <- {r.input}{why(r)}" for r in rows.itertuples())
        return "\n".join(lines)


def check_graph(graph: FactoredGraph, transitions: Transitions, groups=None, **discover_kwargs) -> GraphCheck:
    """Checks a hand-written graph against logged transitions: per edge, whether the data supports it, and the
    edges the data shows that the graph lacks. A transition graph is checked edge by edge, with scores; a policy
    or value graph (what PPO's and DQN's ``graph`` and ``value_graph`` are) against the one the discovered
    transition graph gives, over ``groups`` (the env's transition graph, or a dict: see :func:`transition_groups`).
    ``discover_kwargs`` go to :func:`discover`."""
    if isinstance(graph, TransitionGraph):
        groups = graph
    elif groups is None:
        raise ValueError(f"check_graph: a {type(graph).__name__} that is not a transition graph (a policy or value "
                         f"graph) is checked against a discovered transition graph, whose groups must be given "
                         f"(groups=: the env's transition graph)")
    return discover(transitions, groups, **discover_kwargs).check(graph)
