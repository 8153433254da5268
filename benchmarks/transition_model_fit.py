"""Factored vs ordinary transition model fit on Multi-CartPole transitions: held-out error per data budget.

    python benchmarks/transition_model_fit.py [--cartpoles 4] [--sizes 250 1000 4000] [--steps 2000] [--seed 0]

Random-action transitions (obs ‖ action -> next obs ‖ reward components ‖ done) are collected from the env;
one FactoredMLP per mode over the env's transition graph, and the same class over the dense graph (the
ordinary NN), are fitted with the same hidden sizes, optimiser and number of steps (appendix Table 1:
[100, 100], Adam 5e-4, batch 64). Prints the held-out mean squared error on standardised targets.
"""

from __future__ import annotations

import argparse

import torch

import rllib_factored  # noqa: F401  (registers the env)
from rllib_factored import FactoredMLP
from rllib_factored.nn import MODES
from rllib_factored.transition_model import random_transitions


def fit(graph, mode, x, y, x_test, y_test, steps, seed):
    torch.manual_seed(seed)
    net = FactoredMLP(graph, (100, 100), mode=mode)
    opt = torch.optim.Adam(net.parameters(), lr=5e-4)
    gen = torch.Generator().manual_seed(seed)
    for _ in range(steps):
        batch = torch.randint(len(x), (64,), generator=gen)
        loss = torch.nn.functional.mse_loss(net(x[batch]), y[batch])
        opt.zero_grad()
        loss.backward()
        opt.step()
    with torch.no_grad():
        return torch.nn.functional.mse_loss(net(x_test), y_test).item()


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cartpoles", type=int, default=4)
    parser.add_argument("--sizes", type=int, nargs="+", default=[250, 1000, 4000])
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    env_id = "rllib_factored/MultiCartPole-v0"
    graph, x_all, y_all = random_transitions(env_id, max(args.sizes) + 5000, args.seed, num_cartpoles=args.cartpoles)
    x_all, y_all = torch.as_tensor(x_all), torch.as_tensor(y_all)
    train, test = slice(0, max(args.sizes)), slice(max(args.sizes), None)
    mu_x, sd_x = x_all[train].mean(0), x_all[train].std(0).clamp_min(1e-6)
    mu_y, sd_y = y_all[train].mean(0), y_all[train].std(0).clamp_min(1e-6)
    x_all, y_all = (x_all - mu_x) / sd_x, (y_all - mu_y) / sd_y
    print(f"Multi-CartPole-{args.cartpoles}: {graph.n_inputs} inputs -> {graph.n_outputs} outputs, "
          f"{args.steps} Adam steps per fit, held-out MSE on {len(x_all[test])} transitions (standardised)")
    variants = [(f"factored/{mode}", graph, mode) for mode in MODES] + [("ordinary", graph.dense(), "masked")]
    print(f"{'transitions':>11} " + " ".join(f"{name:>20}" for name, _, _ in variants) + "   ordinary/factored")
    for size in args.sizes:
        x, y = x_all[:size], y_all[:size]
        errors = [fit(g, mode, x, y, x_all[test], y_all[test], args.steps, args.seed) for _, g, mode in variants]
        ratio = errors[-1] / min(errors[:-1])
        print(f"{size:>11} " + " ".join(f"{e:>20.4f}" for e in errors) + f"   {ratio:>8.2f}x")


if __name__ == "__main__":
    main()
