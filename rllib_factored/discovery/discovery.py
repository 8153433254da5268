"""Factored graphs from data: :func:`discover` a transition graph from logged transitions, :func:`check_graph` a
hand-written one against them.

The method is Causal Dynamics Learning's (Wang et al. 2022): an output of the transition (a next-state group, a
reward component, termination) depends on an input group when a model that sees the group predicts it better
on held-out transitions than one that does not (the gain, in nats per transition: an estimate of the
conditional mutual information). All ``O x (1 + G)`` models are one :class:`CandidateModels`, fit together.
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
import math
import time
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np
import pandas as pd
import torch
import torch.nn.functional as F

from rllib_factored.graphs.graph import (FactoredGraph, TransitionGraph, policy_graph, transition_graph,
                                  value_graph)
from rllib_factored.models.nn import BlockLinear
from rllib_factored.models.transitions import Progress, Transitions

#: The residual variance below which two fits count as equally exact, in units of the standardised target's.
VARIANCE_FLOOR = 0.01
#: The weight of the broad component (the target's own spread) in each entry's predictive density: a rare
#: transition the models all miss then costs each a bounded amount, rather than deciding the mean gain.
OUTLIERS = 0.01


# ------------------------------------------------------------------------------------------------- groups
def transition_groups(groups, transitions: Transitions) -> TransitionGraph:
    """The groups to discover over, as a dense :class:`TransitionGraph` of the transitions' widths.

    ``groups``: a TransitionGraph (an env's own: its groups, not its edges), or a dict
    ``{"observation": {name: [indices]}, "action": {name: [indices]}, "rewards": [names]}`` with any key left out
    meaning one group per entry (``obs0``, ``action0``, ``reward0``, ...), or None for all of them so.
    """
    n_obs, n_act, n_rew = transitions.obs.shape[1], transitions.action.shape[1], transitions.rewards.shape[1]
    if isinstance(groups, TransitionGraph):
        graph = groups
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


# ------------------------------------------------------------------------------------------------- the fit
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
        _check_rule("decide", alpha, min_gain, relative)
        edges = self.edges
        if transitions is not None:
            activity = _activity(self.graph, transitions)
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
    _check_rule("discover", alpha, min_gain, relative)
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
    with_decoys, data = _with_decoys(dense, transitions, [list(dense.inputs[g]) for g in _spread(dense, decoys)],
                                     seed)
    every_but_one = _leave_one_out(with_decoys)
    ll, _, n_fit, n_test = _held_out_loglik(with_decoys, data, {o: every_but_one for o in fitted}, hidden_sizes,
                                            max_steps, batch_size, lr, seed, progress)
    gain = (ll[:, :, :1] - ll[:, :, 1:]).mean(0)                   # (outputs, real inputs + decoys)
    real, null = gain[:, :len(dense.inputs)], gain[:, len(dense.inputs):]
    offset, spread, z = _over_the_null(real, null)
    forced = {(dense.next(g), g) for g in dense.observation}
    activity = _activity(dense, transitions)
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


def _over_the_null(real: np.ndarray, null: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
    """Each output's null (its decoys' mean gain: what a useless input scores), the null's spread pooled over the
    outputs, and each real gain's z over its output's null, ``real`` ``(outputs, inputs)``, ``null``
    ``(outputs, decoys)``: an output noisier than most is tested at its own spread."""
    offset = null.mean(1, keepdims=True)
    spread = float(np.sqrt(((null - offset) ** 2).sum() / (null.size - len(null))))
    own_spread = np.maximum(null.std(1, ddof=1), spread)[:, None]
    return offset, spread, (real - offset) / (own_spread * math.sqrt(1 + 1 / null.shape[1]))


def _check_rule(caller: str, alpha: float, min_gain: float, relative: float) -> None:
    if not 0 < alpha < 1:
        raise ValueError(f"{caller}: alpha must be in (0, 1), got {alpha!r}")
    if min_gain < 0:
        raise ValueError(f"{caller}: min_gain must be >= 0, got {min_gain!r}")
    if not 0 <= relative < 1:
        raise ValueError(f"{caller}: relative must be in [0, 1), got {relative!r}")


def _activity(groups: TransitionGraph, data: Transitions) -> dict[str, float]:
    """Per input group, the fraction of transitions in which it is away from its most common value: about 1 for a
    real-valued group (its values seldom repeat), 1/11 for one of SysAdmin-1's ten reboots under a random policy."""
    x = data.inputs
    activity = {}
    for name, idx in groups.inputs.items():
        _, counts = np.unique(x[:, list(idx)], axis=0, return_counts=True)
        activity[name] = float(1 - counts.max() / len(x))
    return activity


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


def _with_decoys(dense: TransitionGraph, data: Transitions, sources: Sequence[Sequence[int]],
                 seed: int) -> tuple[TransitionGraph, Transitions]:
    """The groups and transitions with a decoy input group ``decoy{j}`` appended to the action per entry of
    ``sources``: a copy of those input columns with its rows shuffled, so that it has their values and no relation
    to anything."""
    rng = np.random.default_rng([seed, 1])
    x = data.inputs
    columns, decoy_groups = [], {}
    n_act = data.action.shape[1]
    for j, source in enumerate(sources):
        decoy_groups[f"decoy{j}"] = list(range(n_act + sum(map(len, decoy_groups.values())),
                                               n_act + sum(map(len, decoy_groups.values())) + len(source)))
        columns.append(x[rng.permutation(len(x))][:, list(source)])
    obs = {g: list(dense.inputs[g]) for g in dense.observation}
    act = {**{g: [i - dense.n_obs for i in dense.inputs[g]] for g in dense.action}, **decoy_groups}
    everything = [*obs, *act]
    graph = transition_graph(obs, act, {g: everything for g in obs}, {r: everything for r in dense.rewards}, everything)
    return graph, dataclasses.replace(data, action=np.concatenate([data.action, *columns], 1))


def _leave_one_out(dense: TransitionGraph) -> torch.Tensor:
    """``(1 + G, n_inputs)``: model 0 sees every input, model v every input but group v - 1."""
    sees = torch.ones(1 + len(dense.inputs), dense.n_inputs)
    for v, idx in enumerate(dense.inputs.values(), start=1):
        sees[v, list(idx)] = 0.0
    return sees


def _held_out_loglik(dense: TransitionGraph, data: Transitions, sees: Mapping[str, torch.Tensor], hidden_sizes,
                     max_steps, batch_size, lr, seed, progress,
                     copies: int = 0) -> tuple[np.ndarray, np.ndarray, int, int]:
    """Per held-out transition, per output group of ``sees``, per model of it: the log-likelihood of the output
    under the model, ``(n_test, len(sees), V)``; each model's held-out squared error over its target's variance
    (``(len(sees), V)``, at the output's worst entry; inf for done); and the numbers of fit and test transitions.
    ``sees[o]`` is ``(V, n_inputs)``: which input columns each of o's V models sees (``copies``: see
    :class:`CandidateModels`)."""
    n = len(data)
    if n < 50:
        raise ValueError(f"discover needs at least 50 transitions, got {n}")
    x, y = data.inputs, data.targets
    n_obs = dense.n_obs
    t = np.concatenate([y[:, :n_obs] - x[:, :n_obs], y[:, n_obs:]], 1)  # the change of the obs, rewards, done
    order = np.random.default_rng(seed).permutation(n)
    n_test, n_valid = max(n // 5, 10), max(n // 10, 5)
    test, valid, fit = order[:n_test], order[n_test:n_test + n_valid], order[n_test + n_valid:]
    stats = lambda a: (a[fit].mean(0), np.where(a[fit].std(0) > 1e-6, a[fit].std(0), 1.0))
    (x_mean, x_std), (t_mean, t_std), (level_mean, level_std) = stats(x), stats(t[:, :-1]), stats(y[:, :n_obs])
    obs_now = torch.as_tensor(x[:, :n_obs], dtype=torch.float32)
    level = torch.as_tensor((y[:, :n_obs] - level_mean) / level_std, dtype=torch.float32)
    x, t[:, :-1] = (x - x_mean) / x_std, (t[:, :-1] - t_mean) / t_std
    x, t = torch.as_tensor(x, dtype=torch.float32), torch.as_tensor(t, dtype=torch.float32)

    net = CandidateModels(dense, hidden_sizes, seed, sees, copies)
    outputs = [list(dense.outputs[o]) for o in sees]
    read = torch.tensor([idx + [idx[-1]] * (net.width - len(idx)) for idx in outputs])  # (O, k), padded
    valid_rows = torch.tensor([[j < len(idx) for j in range(net.width)] for idx in outputs])
    done = dense.n_outputs - 1
    # a model of next_g that does not see g predicts next_g's value, not its change (which would read g): its
    # score is whether the value depends on g, what a graph without the identity edge claims it does not
    as_level = torch.zeros(net.shape, dtype=torch.bool)
    for o, out in enumerate(sees):
        g = next((g for g in dense.observation if dense.next(g) == out), None)
        if g is not None:
            as_level[o] = sees[out][:, list(dense.inputs[g])].sum(1) == 0
    read_obs = read.clamp_max(n_obs - 1)                          # (O, k): the entries of the obs outputs
    per_entry = lambda a: torch.as_tensor(a, dtype=torch.float32)[read_obs].unsqueeze(1)  # (O, 1, k)
    gain, shift, per_now = (per_entry(level_std / t_std[:n_obs]),
                            per_entry((level_mean - t_mean[:n_obs]) / t_std[:n_obs]), per_entry(1 / t_std[:n_obs]))

    def in_change_units(out, rows) -> torch.Tensor:  # the level models' outputs as predictions of the change
        change = out * gain + shift - obs_now[rows][:, read_obs].unsqueeze(2) * per_now
        return torch.where(as_level[None, :, :, None], change, out)

    def losses(rows) -> torch.Tensor:  # (O, 1 + G): each model's mean loss on these rows
        out = net(x[rows])                                        # (N, O, 1 + G, k)
        target = torch.where(as_level[None, :, :, None], level[rows][:, read_obs].unsqueeze(2),
                             t[rows][:, read].unsqueeze(2))       # (N, O, 1 + G, k)
        is_done = (read == done).view(1, len(outputs), 1, -1).expand_as(out)
        loss = torch.where(is_done, F.binary_cross_entropy_with_logits(out, target.clamp(0, 1), reduction="none"),
                           (out - target).pow(2))
        return (loss * valid_rows.view(1, len(outputs), 1, -1)).sum(-1).mean(0)

    optimizer = torch.optim.Adam(net.parameters(), lr=lr)
    best = [p.detach().clone() for p in net.parameters()]
    with torch.no_grad():
        best_loss = losses(valid)
    generator = torch.Generator().manual_seed(seed)
    every, patience, waited = 100, 8, 0
    fit_t = torch.as_tensor(fit)
    for step in range(1, max_steps + 1):
        rows = fit_t[torch.randint(len(fit), (min(batch_size, len(fit)),), generator=generator)]
        optimizer.zero_grad()
        losses(rows).sum().backward()  # the models share no weights: a sum trains each on its own loss
        optimizer.step()
        if step % every and step != max_steps:
            continue
        with torch.no_grad():
            loss = losses(valid)
            # o's models stop together, at o's best step (their summed loss): they stay a matched comparison
            better = loss.sum(1) < best_loss.sum(1)
            for p, b in zip(net.parameters(), best):  # every parameter is (models, ...), model (o, v) at o(1 + G) + v
                b.view(*net.shape, -1)[better] = p.detach().view(*net.shape, -1)[better]
            best_loss = torch.where(better[:, None], loss, best_loss)
        waited = 0 if better.any() else waited + 1
        if progress and (step % (10 * every) == 0 or waited >= patience or step == max_steps):
            progress(f"fit step {step:,}: stopping-set loss of model 0 of each output {best_loss[:, 0].sum():.4f}")
        if waited >= patience:
            break
    with torch.no_grad():
        for p, b in zip(net.parameters(), best):
            p.copy_(b)
        fitted, out = in_change_units(net(x[fit]), fit), in_change_units(net(x[test]), test)
        fit_target, target = t[fit][:, read].unsqueeze(2), t[test][:, read].unsqueeze(2).expand_as(out)
        variance = (fitted - fit_target).pow(2).mean(0).clamp_min(VARIANCE_FLOOR)   # (O, 1 + G, k)
        error = (out - target).pow(2)
        gauss = torch.logaddexp(math.log(1 - OUTLIERS) - 0.5 * (torch.log(2 * math.pi * variance) + error / variance),
                                math.log(OUTLIERS) - 0.5 * (math.log(2 * math.pi) + error))
        bern = -F.binary_cross_entropy_with_logits(out, target.clamp(0, 1), reduction="none")
        is_done = (read == done).view(1, len(outputs), 1, -1).expand_as(out)
        ll = (torch.where(is_done, bern, gauss) * valid_rows.view(1, len(outputs), 1, -1)).sum(-1)  # (n, O, 1 + G)
        # each model's held-out squared error in units of its target's variance, at its worst entry (done: inf)
        residual = torch.where(valid_rows[:, None, :], error.mean(0), -math.inf).amax(-1)
        residual[(read == done).any(1)] = math.inf
    return ll.numpy(), residual.numpy(), len(fit), n_test


class CandidateModels(torch.nn.Module):
    """The models discovery compares, one small MLP per (output group o, model v of it): ``O x V`` sub-networks of
    a Factored NN's ``independent`` mode, every layer one :class:`~rllib_factored.models.nn.BlockLinear`. ``sees[o]`` (``V x
    n_in``) masks what o's models see out of their first layer's weight; by default model ``(o, v)`` sees every
    input but group ``v - 1`` (``v = 0``: all), for every output. Each predicts o's entries (``width``: the largest
    group's, padded). ``(N, n_in) -> (N, O, V, width)``.

    ``copies``: the inputs are ``1 + copies`` blocks of the same columns, the real ones and shuffled copies (the
    screen's decoys); a model reads each column from one block at most, and its first layer has one weight per
    column, applied to the block it reads the column from (a model that reads no copy costs no more than one that
    reads none)."""

    def __init__(self, dense: TransitionGraph, hidden_sizes: Sequence[int], seed: int,
                 sees: Mapping[str, torch.Tensor] | None = None, copies: int = 0):
        super().__init__()
        if sees is None:
            sees = {o: _leave_one_out(dense) for o in dense.outputs}
        masks = torch.stack([torch.as_tensor(m, dtype=torch.float32) for m in sees.values()])  # (O, V, n_in)
        self.shape = tuple(masks.shape[:2])
        self.width = max(len(dense.outputs[o]) for o in sees)
        models, n_col = self.shape[0] * self.shape[1], dense.n_inputs // (1 + copies)
        blocks = masks.reshape(models, 1 + copies, n_col)
        if (blocks.sum(1) > 1).any():
            raise ValueError("CandidateModels: a model reads a column from two blocks (the real one and a copy)")
        self.register_buffer("sees", blocks.transpose(0, 1).unsqueeze(2), persistent=False)  # (1 + c, B, 1, n_col)
        self.readers = [torch.nonzero(blocks[:, j].any(-1)).flatten() for j in range(1, 1 + copies)]
        sizes = [n_col, *hidden_sizes, self.width]
        with torch.random.fork_rng(devices=[]):  # seeded weights; the caller's torch RNG is left as it was
            torch.manual_seed(seed)
            self.layers = torch.nn.ModuleList(BlockLinear(models, a, b) for a, b in zip(sizes[:-1], sizes[1:]))
        with torch.no_grad():  # o's models start as one: what differs at the end is what they see, not luck
            for p in self.parameters():
                p.view(*self.shape, -1)[:, 1:] = p.view(*self.shape, -1)[:, :1]

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        first, n_col = self.layers[0], self.sees.shape[-1]
        h = torch.baddbmm(first.bias, first.weight * self.sees[0], x[:, :n_col].t().expand(len(self.sees[0]), -1, -1))
        for j, models in enumerate(self.readers, start=1):  # the copies, each for the models that read it
            block = x[:, j * n_col:(j + 1) * n_col].t()
            h = h.index_add(0, models, torch.bmm(first.weight[models] * self.sees[j][models],
                                                 block.expand(len(models), -1, -1)))
        for layer in self.layers[1:]:  # in place: a layer's backward needs its input, not its output; 30% faster
            h = layer(F.relu(h, inplace=True))
        return h.permute(2, 0, 1).reshape(x.shape[0], *self.shape, self.width)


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
