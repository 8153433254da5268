"""Forward+backward time of FactoredMLP's modes against three references, in one run.

    python benchmarks/timings/factored_mlp_speed.py [--hidden 64 64] [--threads 1]

Times are forward+backward (the issue's measure); "no_grad" is the forward alone, as an env runner acts.
References, on the same graph and hidden sizes:
  floor     one sub-network-sized MLP (largest block's inputs and outputs) on a batch G times larger:
            the arithmetic any G-block Factored NN must do
  loop      G separate ordinary MLPs called in a Python loop, outputs concatenated
  ordinary  one ordinary MLP from all inputs to all outputs (the dense-graph baseline's cost)
Targets (issue 2): at batch 1024 every mode <= 1.5x floor (masked <= 2x); at batch 1 and 32, independent and
shared >= 3x faster than the loop and <= 1.5x the ordinary MLP.
"""

from __future__ import annotations

import argparse

import torch
from torch import nn
from torch.utils.benchmark import Timer

from rllib_factored import FactoredMLP
from rllib_factored.envs.multi_cartpole import MultiCartPoleEnv
from rllib_factored.envs.robots import HUMANOID
from rllib_factored.models.nn import MODES

GRAPHS = {"Multi-CartPole-8": MultiCartPoleEnv(8).factored_graph("policy"), "Humanoid": HUMANOID.policy_graph()}
BATCHES = (1, 32, 1024)


def mlp(sizes):
    layers = []
    for a, b in zip(sizes[:-1], sizes[1:]):
        layers += [nn.Linear(a, b), nn.Tanh()]
    return nn.Sequential(*layers[:-1])


class Loop(nn.Module):
    def __init__(self, blocks, hidden):
        super().__init__()
        self.index = [torch.tensor(b.inputs) for b in blocks]
        self.nets = nn.ModuleList(mlp([len(b.inputs), *hidden, len(b.outputs)]) for b in blocks)

    def forward(self, x):
        return torch.cat([net(x.index_select(1, idx)) for net, idx in zip(self.nets, self.index)], dim=1)


def seconds(net, x, threads, stmt="net(x).sum().backward()"):
    return Timer(stmt, globals={"net": net, "x": x, "torch": torch}, num_threads=threads).blocked_autorange(
        min_run_time=0.4).median


def acting_seconds(net, x, threads):
    return seconds(net, x, threads, stmt="with torch.no_grad(): net(x)")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hidden", type=int, nargs="+", default=[64, 64])
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.manual_seed(0)
    print(f"hidden={args.hidden} threads={args.threads} torch={torch.__version__}; times are forward+backward")
    failures = 0
    for name, graph in GRAPHS.items():
        nets = {mode: FactoredMLP(graph, args.hidden, mode=mode) for mode in MODES}
        blocks = graph.blocks()
        d, k = max(len(b.inputs) for b in blocks), max(len(b.outputs) for b in blocks)
        refs = {"floor": mlp([d, *args.hidden, k]), "loop": Loop(blocks, args.hidden),
                "ordinary": mlp([graph.n_inputs, *args.hidden, graph.n_outputs])}
        print(f"\n{name}: {graph.n_inputs} inputs, {graph.n_outputs} outputs, G={len(blocks)} blocks")
        print(f"{'batch':>6} {'net':>12} {'time us':>9} {'x floor':>8} {'loop/x':>7} {'x ordinary':>10} "
              f"{'no_grad us':>10} {'x ordinary':>10}  target")
        for batch in BATCHES:
            x = torch.randn(batch, graph.n_inputs)
            t = {key: seconds(net, x, args.threads) for key, net in nets.items()}
            t["floor"] = seconds(refs["floor"], torch.randn(batch * len(blocks), d), args.threads)
            t["loop"] = seconds(refs["loop"], x, args.threads)
            t["ordinary"] = seconds(refs["ordinary"], x, args.threads)
            fwd = {key: acting_seconds(net, x, args.threads) for key, net in nets.items()}
            fwd["floor"] = acting_seconds(refs["floor"], torch.randn(batch * len(blocks), d), args.threads)
            fwd["loop"] = acting_seconds(refs["loop"], x, args.threads)
            fwd["ordinary"] = acting_seconds(refs["ordinary"], x, args.threads)
            for key in (*MODES, "floor", "loop", "ordinary"):
                r_floor, r_loop, r_ord = t[key] / t["floor"], t["loop"] / t[key], t[key] / t["ordinary"]
                target = ""
                if key in MODES and batch >= 1024:
                    limit = 2.0 if key == "masked" else 1.5
                    target = f"x floor <= {limit}: {'ok' if r_floor <= limit else 'MISSED'}"
                    failures += r_floor > limit
                elif key in ("independent", "shared") and batch < 1024:
                    good = r_loop >= 3 and r_ord <= 1.5
                    target = f"loop/x >= 3, x ordinary <= 1.5: {'ok' if good else 'MISSED'}"
                    failures += not good
                print(f"{batch:>6} {key:>12} {t[key] * 1e6:>9.1f} {r_floor:>8.2f} {r_loop:>7.2f} {r_ord:>10.2f} "
                      f"{fwd[key] * 1e6:>10.1f} {fwd[key] / fwd['ordinary']:>10.2f}  {target}")
    print(f"\n{failures} target(s) missed")


if __name__ == "__main__":
    main()
