"""Factored vs ordinary transition model fit on Multi-CartPole transitions: held-out loss per data budget.

    python benchmarks/studies/transition_model_fit.py [--cartpoles 4] [--sizes 250 1000 4000] [--steps 2000] [--seed 0]

The model is the one FactoredMCTS plans with (:class:`rllib_factored.transition_model.TransitionModel`: the
next-state change, the reward components and a termination logit, relu, inputs and targets standardised on the
training data), over the env's transition graph in each Factored NN mode and over the dense graph (the
ordinary NN), with the same hidden sizes, optimiser and number of steps (appendix Table 1: [100, 100], Adam
5e-4, batch 64). Random-action transitions; prints the held-out loss (MSE on the standardised change and
rewards plus BCE on termination, in the units of the training data, the same for every variant).
"""

from __future__ import annotations

import argparse

import torch

import rllib_factored  # noqa: F401  (registers the env)
from rllib_factored.nn import MODES
from rllib_factored.transition_model import TransitionModel, random_transitions


def fit(graph, mode, x, y, x_test, y_test, steps, seed):
    torch.manual_seed(seed)
    model = TransitionModel(graph, (100, 100), mode=mode)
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
        return model.loss(x_test, y_test).item()


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cartpoles", type=int, default=4)
    parser.add_argument("--sizes", type=int, nargs="+", default=[250, 1000, 4000])
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    graph, x_all, y_all = random_transitions("rllib_factored/MultiCartPole-v0", max(args.sizes) + 5000, args.seed,
                                             num_cartpoles=args.cartpoles)
    x_all, y_all = torch.as_tensor(x_all), torch.as_tensor(y_all)
    test = slice(max(args.sizes), None)
    print(f"Multi-CartPole-{args.cartpoles}: {graph.n_inputs} inputs -> {graph.n_outputs} outputs, "
          f"{args.steps} Adam steps per fit, held-out loss on {len(x_all[test])} transitions")
    variants = [(f"factored/{mode}", graph, mode) for mode in MODES] + [("ordinary", graph.dense(), "masked")]
    print(f"{'transitions':>11} " + " ".join(f"{name:>20}" for name, _, _ in variants) + "   ordinary/factored")
    for size in args.sizes:
        x, y = x_all[:size], y_all[:size]
        errors = [fit(g, mode, x, y, x_all[test], y_all[test], args.steps, args.seed) for _, g, mode in variants]
        ratio = errors[-1] / min(errors[:-1])
        print(f"{size:>11} " + " ".join(f"{e:>20.4f}" for e in errors) + f"   {ratio:>8.2f}x")


if __name__ == "__main__":
    main()
