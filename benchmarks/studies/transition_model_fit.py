"""Factored vs ordinary transition model fit: held-out error per data budget, on Multi-CartPole or an IPPC domain.

    python benchmarks/studies/transition_model_fit.py [--env multi-cartpole-4] [--sizes 250 1000 4000]
                                                      [--steps 2000] [--seed 0] [--modes masked independent shared]
                                                      [--factored-hidden 100 100]

The model is the one FactoredMCTS plans with (:class:`rllib_factored.models.transition_model.TransitionModel`: the next
state, the reward components and a termination logit, relu, inputs and targets standardised on the training data),
over the env's transition graph in each Factored NN mode and over the dense graph (the ordinary NN), with the same
hidden sizes, optimiser and number of steps (appendix Table 1: [100, 100], Adam 5e-4, batch 64); ``--factored-hidden``
gives the factored models other hidden sizes (each block's, in every mode), the ordinary NN keeping Table 1's. Where the env's
graph lacks identity edges ``next_g <- g`` (an RDDL fluent the file overwrites), a variant ``factored+identity``
adds them all, so that every next-state group is learned as a change, as the dense graph learns it.
Random-action transitions. Two tables of held-out figures:

- the loss the model trains on (MSE on the standardised targets and rewards plus BCE on termination, in the units
  of the training data): the same units for every variant only where every graph learns the same groups as
  changes, so it is printed only then;
- the relative error: per next-state entry and reward component, the MSE of the prediction in the env's units
  over the held-out variance, averaged over the entries that vary (next state) and the components (reward). The
  same units for every graph;
- the held-out cross-entropy of the termination alone (the env's graph may give it in parts, which the dense
  graph merges into one ``done``).
"""

from __future__ import annotations

import argparse
import dataclasses

import torch
import torch.nn.functional as F

import rllib_factored  # noqa: F401  (registers the envs)
from rllib_factored.algorithms.factored_mcts import MCTSConfig
from rllib_factored.models.nn import MODES
from rllib_factored.models.transition_model import TransitionModel, random_transitions

TABLE_1_HIDDEN = MCTSConfig.from_dict({}).fcnet_hiddens  # FactoredMCTS's default, appendix Table 1's
ENVS = {
    "multi-cartpole-4": ("rllib_factored/MultiCartPole-v0", {"num_cartpoles": 4}),
    "multi-cartpole-8": ("rllib_factored/MultiCartPole-v0", {"num_cartpoles": 8}),
    # IPPC domains, their graphs read from the RDDL: PowerGen and SkillTeaching overwrite fluents from others
    "rddl-power-gen-1": ("rllib_factored/RDDL-v0", {"domain": "PowerGen_ippc2023", "instance": "1"}),
    "rddl-skill-teaching-1": ("rllib_factored/RDDL-v0", {"domain": "SkillTeaching_MDP_ippc2014", "instance": "1"}),
    "rddl-sysadmin-1": ("rllib_factored/RDDL-v0", {"domain": "SysAdmin_MDP_ippc2011", "instance": "1"}),
}


def with_identity_edges(graph):
    """``graph`` with ``next_g <- g`` for every observation group: every next-state group learned as a change."""
    parents = {o: list(p) for o, p in graph.parents.items()}
    for g in graph.observation:
        if g not in parents[graph.next(g)]:
            parents[graph.next(g)].append(g)
    order = list(graph.inputs)
    return dataclasses.replace(graph, parents={o: sorted(p, key=order.index) for o, p in parents.items()})


def fit(graph, mode, hidden, x, y, x_test, y_test, steps, seed):
    """(held-out training loss, relative next-state error, relative reward error, termination cross-entropy) of
    one model."""
    torch.manual_seed(seed)
    model = TransitionModel(graph, hidden, mode=mode)
    model.set_normalisation(x.numpy(), y.numpy())
    opt = torch.optim.Adam(model.parameters(), lr=5e-4)
    gen = torch.Generator().manual_seed(seed)
    for _ in range(steps):
        batch = torch.randint(len(x), (64,), generator=gen)
        loss = model.loss(x[batch], y[batch])
        opt.zero_grad()
        loss.backward()
        opt.step()
    with torch.no_grad():
        next_obs, rewards, _ = model.predict_outputs(x_test)
        n_obs = graph.n_obs
        relative = lambda p, t: ((p - t) ** 2).mean(0)[t.var(0) > 1e-8] / t.var(0)[t.var(0) > 1e-8]
        ends = F.binary_cross_entropy_with_logits(model.termination_logit(model(x_test)), y_test[:, -1])
        return (model.loss(x_test, y_test).item(), relative(next_obs, y_test[:, :n_obs]).mean().item(),
                relative(rewards, y_test[:, n_obs:-1]).mean().item(), ends.item())


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", choices=list(ENVS), default="multi-cartpole-4")
    parser.add_argument("--sizes", type=int, nargs="+", default=[250, 1000, 4000])
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--modes", nargs="+", choices=MODES, default=list(MODES))
    parser.add_argument("--factored-hidden", type=int, nargs="+", default=list(TABLE_1_HIDDEN))
    args = parser.parse_args()
    env, config = ENVS[args.env]
    graph, x_all, y_all = random_transitions(env, max(args.sizes) + 5000, args.seed, **config)
    x_all, y_all = torch.as_tensor(x_all), torch.as_tensor(y_all)
    test = slice(max(args.sizes), None)
    variants = [(f"factored/{mode}", graph, mode) for mode in args.modes]
    if not graph.carried().all():
        variants.append(("factored+identity", with_identity_edges(graph), "masked"))
    variants.append(("ordinary", graph.dense(), "masked"))
    comparable = all((g.carried() == variants[0][1].carried()).all() for _, g, _ in variants)
    hidden = lambda name: tuple(args.factored_hidden) if name != "ordinary" else TABLE_1_HIDDEN
    print(f"{args.env}: {graph.n_inputs} inputs -> {graph.n_outputs} outputs, {int((~graph.carried()).sum())} of "
          f"{graph.n_obs} next-state entries learned as levels (no identity edge), {args.steps} Adam steps per fit, "
          f"held out: {len(x_all[test])} transitions; hidden sizes: factored {list(hidden('factored'))}, ordinary "
          f"{list(TABLE_1_HIDDEN)}")
    rows = {size: [fit(g, mode, hidden(name), x_all[:size], y_all[:size], x_all[test], y_all[test], args.steps,
                       args.seed) for name, g, mode in variants] for size in args.sizes}
    header = f"{'transitions':>11} " + " ".join(f"{name:>20}" for name, _, _ in variants)
    if comparable:
        print("\nheld-out loss\n" + header + "   ordinary/factored")
        for size, errors in rows.items():
            losses = [e[0] for e in errors]
            print(f"{size:>11} " + " ".join(f"{e:>20.4f}" for e in losses)
                  + f"   {losses[-1] / min(losses[:-1]):>8.2f}x")
    print("\nrelative error, next state / reward\n" + header)
    for size, errors in rows.items():
        print(f"{size:>11} " + " ".join(f"{f'{e[1]:.4f} / {e[2]:.4f}':>20}" for e in errors))
    print("\nheld-out termination cross-entropy\n" + header)
    for size, errors in rows.items():
        print(f"{size:>11} " + " ".join(f"{e[3]:>20.4f}" for e in errors))


if __name__ == "__main__":
    main()
