"""Why discovery finds no `done` edge on Multi-CartPole: what termination depends on, and whether a model fits it.

    python benchmarks/investigations/termination_fit.py [--transitions 5000] [--cartpoles 4]

1. The rule. Multi-CartPole terminates when every cartpole has fallen. CartPole's Euler step moves the position and
   the angle by the *old* velocities, so whether a cartpole is down after the step is a function of the
   observation alone, not of the push. The script checks that on random transitions: the share of transitions
   whose ``done`` equals "every cartpole beyond its threshold after the Euler step of the observation".
2. The fit. An MLP like discovery's candidate models ((32, 32), Adam 3e-3, batch 256, early stopping on a held-out
   tenth, scored on a held-out fifth) predicts ``done`` from every input, with plain binary cross-entropy and
   class-balanced (``pos_weight`` (1 - p) / p, the logits shifted back by log pos_weight to score the likelihood).
   Printed: the held-out loss of the base rate and of each fit, in nats; and the gain of seeing cart 0 and push 0
   (the loss without the group minus the loss with every input), which is what discovery's edge test scores.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch
import torch.nn.functional as F

import rllib_factored  # noqa: F401  (registers the envs)
from rllib_factored.models.transitions import Transitions

X_LIMIT, THETA_LIMIT, TAU = 2.4, 12 * 2 * np.pi / 360, 0.02  # gymnasium CartPole-v1's


def rule_share(data: Transitions, k: int) -> float:
    """The share of transitions whose done is "every cartpole down after the Euler step of the observation"."""
    down = []
    for c in range(k):
        x, x_dot, theta, theta_dot = (data.obs[:, 4 * c + i].astype(np.float64) for i in range(4))
        fallen = (np.abs(x) > X_LIMIT) | (np.abs(theta) > THETA_LIMIT)  # frozen where it fell
        down.append(fallen | (np.abs(x + TAU * x_dot) > X_LIMIT) | (np.abs(theta + TAU * theta_dot) > THETA_LIMIT))
    return float((np.stack(down, 1).all(1) == data.done.astype(bool)).mean())


def fit_loss(x: torch.Tensor, y: torch.Tensor, split, mask: torch.Tensor, balanced: bool, seed: int = 0) -> float:
    """The held-out binary cross-entropy (nats) of an MLP that sees the inputs ``mask`` keeps."""
    test, valid, fit = split
    torch.manual_seed(seed)
    net = torch.nn.Sequential(torch.nn.Linear(x.shape[1], 32), torch.nn.ReLU(), torch.nn.Linear(32, 32),
                              torch.nn.ReLU(), torch.nn.Linear(32, 1))
    optimizer = torch.optim.Adam(net.parameters(), 3e-3)
    rate = y[fit].mean()
    weight = (1 - rate) / rate if balanced else torch.tensor(1.0)
    rng = np.random.default_rng(seed)
    loss = lambda rows: F.binary_cross_entropy_with_logits(net(x[rows] * mask).squeeze(1) - torch.log(weight), y[rows])
    best, state = float("inf"), None
    for step in range(3000):
        rows = torch.as_tensor(fit[rng.integers(0, len(fit), 256)])
        out = F.binary_cross_entropy_with_logits(net(x[rows] * mask).squeeze(1), y[rows], pos_weight=weight)
        optimizer.zero_grad()
        out.backward()
        optimizer.step()
        if step % 100 == 0:
            with torch.no_grad():
                held = loss(valid).item()
            if held < best:
                best, state = held, {k: v.clone() for k, v in net.state_dict().items()}
    net.load_state_dict(state)
    with torch.no_grad():
        return loss(test).item()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--transitions", type=int, default=5000)
    parser.add_argument("--cartpoles", type=int, default=4)
    args = parser.parse_args()
    n, k = args.transitions, args.cartpoles
    data = Transitions.collect("rllib_factored/MultiCartPole-v0", n, {"num_cartpoles": k}, seed=0)
    p = float(data.done.mean())
    print(f"Multi-CartPole-{k}, {n:,} random transitions: done in {p:.2%} (entropy {-(p * np.log(p) + (1 - p) * np.log(1 - p)):.3f} nats)")
    print(f"1. done == every cartpole down after the Euler step of the observation alone: {rule_share(data, k):.2%}")
    x = data.inputs
    x = torch.as_tensor((x - x.mean(0)) / x.std(0).clip(1e-6), dtype=torch.float32)
    y = torch.as_tensor(data.done, dtype=torch.float32)
    order = np.random.default_rng(0).permutation(n)
    split = order[:n // 5], order[n // 5:n // 5 + n // 10], order[n // 5 + n // 10:]
    base = F.binary_cross_entropy(y[split[2]].mean().expand(len(split[0])), y[split[0]]).item()
    print(f"2. held-out loss of the base rate {base:.4f} nats")
    for balanced in (False, True):
        every = torch.ones(x.shape[1])
        full = fit_loss(x, y, split, every, balanced)
        gains = []
        for name, columns in (("cart0", [0, 1, 2, 3]), ("push0", [4 * k])):
            without = every.clone()
            without[columns] = 0
            gains.append(f"{name} {fit_loss(x, y, split, without, balanced) - full:+.4f}")
        print(f"   {'class-balanced' if balanced else 'plain'} BCE: every input {full:.4f} nats; gain of "
              f"{', '.join(gains)} nats")


if __name__ == "__main__":
    main()
