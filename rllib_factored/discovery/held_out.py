"""The statistical fit behind discovery and the screen: candidate models, each seeing every input but one group (or
what a mask says), fit together as one batched network and scored by their log-likelihood on held-out
transitions; decoy inputs (shuffled copies of real ones) for the null the gains are compared against."""

from __future__ import annotations

import dataclasses
import math
from typing import Mapping, Sequence

import numpy as np
import torch
import torch.nn.functional as F

from rllib_factored.graphs.graph import TransitionGraph, transition_graph
from rllib_factored.models.nn import BlockLinear
from rllib_factored.models.transitions import Transitions

#: The residual variance below which two fits count as equally exact, in units of the standardised target's.
VARIANCE_FLOOR = 0.01


#: The weight of the broad component (the target's own spread) in each entry's predictive density: a rare
#: transition the models all miss then costs each a bounded amount, rather than deciding the mean gain.
OUTLIERS = 0.01


def over_the_null(real: np.ndarray, null: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
    """Each output's null (its decoys' mean gain: what a useless input scores), the null's spread pooled over the
    outputs, and each real gain's z over its output's null, ``real`` ``(outputs, inputs)``, ``null``
    ``(outputs, decoys)``: an output noisier than most is tested at its own spread."""
    offset = null.mean(1, keepdims=True)
    spread = float(np.sqrt(((null - offset) ** 2).sum() / (null.size - len(null))))
    own_spread = np.maximum(null.std(1, ddof=1), spread)[:, None]
    return offset, spread, (real - offset) / (own_spread * math.sqrt(1 + 1 / null.shape[1]))


def with_decoys(dense: TransitionGraph, data: Transitions, sources: Sequence[Sequence[int]],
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


def leave_one_out(dense: TransitionGraph) -> torch.Tensor:
    """``(1 + G, n_inputs)``: model 0 sees every input, model v every input but group v - 1."""
    sees = torch.ones(1 + len(dense.inputs), dense.n_inputs)
    for v, idx in enumerate(dense.inputs.values(), start=1):
        sees[v, list(idx)] = 0.0
    return sees


def held_out_loglik(dense: TransitionGraph, data: Transitions, sees: Mapping[str, torch.Tensor], hidden_sizes,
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
            sees = {o: leave_one_out(dense) for o in dense.outputs}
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


def input_activity(groups: TransitionGraph, data: Transitions) -> dict[str, float]:
    """Per input group, the fraction of transitions in which it is away from its most common value: about 1 for a
    real-valued group (its values seldom repeat), 1/11 for one of SysAdmin-1's ten reboots under a random policy."""
    x = data.inputs
    activity = {}
    for name, idx in groups.inputs.items():
        _, counts = np.unique(x[:, list(idx)], axis=0, return_counts=True)
        activity[name] = float(1 - counts.max() / len(x))
    return activity

