"""Screening a transition graph against data: one test per output group, not one per candidate edge.

:func:`~rllib_factored.discovery.discovery.check_graph` fits ``O x (1 + G)`` models, one per output and input group left
out: hours on a 100-group instance here. Checking a graph asks less than discovering one: does anything outside an
output's parents in the graph tell more about it? Per output, a model that sees its parents is compared with one
that sees every input, and with ``decoys`` models that see its parents and a row-shuffled copy of every other input
(the null: as many inputs, no relation): ``O x (2 + decoys)`` models. An output is flagged where the gain over its
parents beats the null's significantly (Bonferroni over the outputs tested, as discovery is over the edges) and by at
least ``min_gain`` times the least active input outside its parents (no single edge under that line could pass
discovery's rule), unless its parents already predict it exactly (held-out squared error within
:data:`~rllib_factored.discovery.held_out.VARIANCE_FLOOR` of its variance: what more inputs gain there is the fit's
precision on a deterministic output, not information). Then the flagged outputs alone are fit edge by edge
(:func:`~rllib_factored.discovery.discovery.discover`'s ``outputs``), which names the edges. The screen does not test the
graph's own edges: it can say a graph lacks an edge, not that it has one too many.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Sequence

import numpy as np
import pandas as pd
import torch
from scipy import stats

from rllib_factored.discovery.discovery import GraphCheck, check_rule, discover, transition_groups
from rllib_factored.discovery.held_out import (
    VARIANCE_FLOOR,
    held_out_loglik,
    input_activity,
    over_the_null,
    with_decoys,
)
from rllib_factored.graphs.graph import TransitionGraph
from rllib_factored.models.transitions import Progress, Transitions


@dataclass(frozen=True)
class GraphScreen:
    """What :func:`screen_graph` found. ``outputs``: one row per output group (``outside``: the input groups outside
    its parents; ``gain`` in nats per transition of seeing them too, ``null`` its decoys' mean, ``z``, ``p_value``,
    ``line`` the least gain over the null that flags it, ``exact`` where its parents predict it within the
    variance floor, ``flagged``); ``named``: the edge-by-edge check of the flagged outputs (None where none is)."""

    outputs: pd.DataFrame
    named: GraphCheck | None
    alpha: float
    min_gain: float
    decoys: int
    n_fit: int
    n_test: int
    seconds: float

    @property
    def models(self) -> int:
        """How many models the screen fit (the edge-by-edge fit of the flagged outputs not counted)."""
        return int((self.outputs.outside > 0).sum()) * (2 + self.decoys)

    @property
    def missing(self) -> pd.DataFrame:
        """The edges the data shows that the graph lacks, as :class:`~rllib_factored.discovery.discovery.GraphCheck` rows."""
        if self.named is None:
            return pd.DataFrame(columns=["output", "input", "gain", "null", "z", "verdict"])
        return self.named.missing

    def __str__(self) -> str:
        tested = self.outputs[self.outputs.outside > 0]
        flagged = tested[tested.flagged]
        lines = [f"{len(tested) - len(flagged)} of {len(tested)} outputs screened show nothing outside their parents "
                 f"in the graph ({int(tested.exact.sum())} of them predicted exactly by their parents; "
                 f"{len(self.outputs) - len(tested)} have every input as a parent); "
                 f"{len(self.missing)} edges the data shows that the graph lacks (one test per output at "
                 f"{self.alpha}/{len(tested)}, gain over the decoys' null >= {self.min_gain} nats per transition in "
                 f"which the least active input outside acts; fit on {self.n_fit:,} transitions, scored on "
                 f"{self.n_test:,} held out, {self.models:,} models, {self.seconds:.1f} s; the graph's own edges are "
                 f"not tested)"]
        if len(flagged):
            lines.append("outputs that depend on inputs outside their parents:")
            lines.extend(f"  {r.output}: gain {r.gain:.3g} nats (null {r.null:.3g}), z = {r.z:.1f}"
                         for r in flagged.itertuples())
        if len(self.missing):
            lines.append("missing from the graph (the flagged outputs fit edge by edge):")
            lines.extend(f"  {r.output} <- {r.input}: gain {r.gain:.3g} nats (null {r.null:.3g}), z = {r.z:.1f}"
                         for r in self.missing.itertuples())
        elif len(flagged):
            lines.append("no single edge into them passes discovery's rule (the dependence is spread over inputs)")
        return "\n".join(lines)


def screen_models(graph: TransitionGraph, dense: TransitionGraph, transitions: Transitions, decoys: int,
                  seed: int) -> tuple[TransitionGraph, Transitions, dict[str, torch.Tensor]]:
    """The groups and transitions with ``decoys`` shuffled copies of every input appended, and per output with an
    input outside its parents what its ``2 + decoys`` models see: 0 its parents, 1 every input, 2 + j its parents and
    copy j of every other input."""
    n_in = dense.n_inputs
    wide, data = with_decoys(dense, transitions, [range(n_in)] * decoys, seed)
    sees = {}
    for out in dense.outputs:
        others = [i for g in dense.inputs if g not in graph.parents[out] for i in dense.inputs[g]]
        if not others:
            continue
        mask = torch.zeros(2 + decoys, wide.n_inputs)
        mask[:, [i for g in graph.parents[out] for i in dense.inputs[g]]] = 1.0
        mask[1, others] = 1.0
        for j in range(decoys):
            mask[2 + j, [n_in * (1 + j) + i for i in others]] = 1.0
        sees[out] = mask
    return wide, data, sees


def screen_graph(graph: TransitionGraph, transitions: Transitions, *, alpha: float = 0.01, min_gain: float = 0.1,
                 decoys: int = 3, hidden_sizes: Sequence[int] = (32, 32), max_steps: int = 3000,
                 batch_size: int = 256, lr: float = 3e-3, seed: int = 0,
                 progress: Progress | None = None) -> GraphScreen:
    """Screens ``graph`` (a transition graph over the transitions' groups) against ``transitions``, output by output
    (the module docstring states the test); the flagged outputs are then checked edge by edge at the same
    ``alpha``, ``min_gain``, fit settings and seed."""
    if not isinstance(graph, TransitionGraph):
        raise ValueError(f"screen_graph: the screen checks a transition graph, got a {type(graph).__name__} (check a "
                         f"policy or value graph with check_graph)")
    graph = graph.single_termination()  # the data shows only the OR of a termination's parts
    check_rule("screen_graph", alpha, min_gain, 0.0)
    if int(decoys) < 2:
        raise ValueError(f"screen_graph: decoys must be >= 2 (the null's spread is estimated from them), got "
                         f"{decoys!r}")
    start = time.perf_counter()
    dense = transition_groups(graph, transitions)
    wide, data, sees = screen_models(graph, dense, transitions, int(decoys), seed)
    activity = input_activity(dense, transitions)
    outside = {out: [g for g in dense.inputs if g not in graph.parents[out]] for out in dense.outputs}
    if sees:
        ll, residual, n_fit, n_test = held_out_loglik(wide, data, sees, hidden_sizes, max_steps, batch_size, lr,
                                                       seed, progress, copies=int(decoys))
        gain = (ll[:, :, 1:] - ll[:, :, :1]).mean(0)             # (outputs screened, 1 + decoys)
        offset, _, z = over_the_null(gain[:, :1], gain[:, 1:])
    else:
        n_fit = n_test = 0
    tested = {out: o for o, out in enumerate(sees)}
    rows = []
    for out in dense.outputs:
        o = tested.get(out)
        row = {"output": out, "outside": len(outside[out]), "gain": np.nan, "null": np.nan, "z": np.nan,
               "p_value": 1.0, "line": np.nan, "exact": False, "flagged": False}
        if o is not None:
            line = min_gain * min(activity[g] for g in outside[out])
            p = float(stats.norm.sf(z[o, 0]))
            # its parents predict it to within the floor: what more inputs gain is the fit's precision, not
            # information (SysAdmin-10's reboot costs, -0.75 reboot(c) with a reboot in 2% of steps, gained so)
            exact = bool(residual[o, 0] <= VARIANCE_FLOOR)
            row.update(gain=float(gain[o, 0]), null=float(offset[o, 0]), z=float(z[o, 0]), p_value=p, line=line,
                       exact=exact, flagged=bool(p < alpha / len(sees) and gain[o, 0] - offset[o, 0] >= line
                                                 and not exact))
        rows.append(row)
    table = pd.DataFrame(rows)
    flagged = list(table.output[table.flagged])
    named = None
    if flagged:
        if progress:
            progress(f"{len(flagged)} output(s) flagged: fitting them edge by edge")
        named = discover(transitions, dense, alpha=alpha, min_gain=min_gain, hidden_sizes=hidden_sizes,
                         max_steps=max_steps, batch_size=batch_size, lr=lr, seed=seed, outputs=flagged,
                         progress=progress).check(graph)
    return GraphScreen(table, named, alpha, min_gain, int(decoys), n_fit, n_test, time.perf_counter() - start)
