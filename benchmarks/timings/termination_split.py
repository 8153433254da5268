"""What Multi-CartPole's termination in parts buys Factored MCTS on 8 cartpoles (issue 52, section 5): the model's
time a search step, with its termination as one ``done`` and in parts.

    python benchmarks/timings/termination_split.py [--cartpoles 8] [--rollouts 200] [--repeats 200]

Multi-CartPole ends when every cartpole is down, and its transition graph says so: one termination part per
cartpole, reading that cartpole and its push (``TransitionGraph.terminations``, ``ends_when: all``). Before, ``done``
was one block that read every cart and every push. The search in waves (``rllib_factored.algorithms.uct``) makes two
model calls a real step at Table 1's 8-cartpole settings (``benchmarks/timings/mcts_speed.py``): the root's
expansion, every joint action at once with each block at the distinct values of its action parents
(``FactoredMLP.block_rows``), and one call of a row per rollout. This times both calls for four networks of the same
hidden sizes:

- ``ordinary``: the graph dense, one block;
- ``one done``: the env's graph with its termination merged into one ``done`` reading everything
  (``single_termination``), as it was;
- ``in parts``: the env's graph, a part per cartpole (the combination itself costs nothing here);
- ``no done``: the env's graph without a termination, the floor a termination of no cost would give.

The networks are untrained: the time of a forward pass does not depend on the weights. Torch uses one thread.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

import rllib_factored  # noqa: F401
from rllib_factored.envs.access import env_graph
from rllib_factored.graphs.graph import FactoredGraph
from rllib_factored.models.nn import FactoredMLP


def variants(graph) -> dict[str, FactoredGraph]:
    """The four graphs over the env's inputs (see the module docstring)."""
    kept = [g for g in graph.outputs if g not in graph.terminations]
    no_done = FactoredGraph({g: list(idx) for g, idx in graph.inputs.items()},
                            {g: list(graph.outputs[g]) for g in kept}, {g: list(graph.parents[g]) for g in kept})
    return {"ordinary": graph.dense(), "one done": graph.single_termination(), "in parts": graph, "no done": no_done}


def seconds(f, repeats: int) -> float:
    f()  # warm
    start = time.perf_counter()
    for _ in range(repeats):
        f()
    return (time.perf_counter() - start) / repeats


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cartpoles", type=int, default=8)
    parser.add_argument("--rollouts", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=200)
    args = parser.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    graph = env_graph("rllib_factored/MultiCartPole-v0", {"num_cartpoles": args.cartpoles}, "transition")
    graphs, n_obs = variants(graph), graph.n_obs
    rng = np.random.default_rng(0)
    joints = torch.as_tensor(np.array(np.meshgrid(*[[0, 1]] * args.cartpoles, indexing="ij")).reshape(
        args.cartpoles, -1).T, dtype=torch.float32)
    state = torch.as_tensor(rng.normal(size=n_obs), dtype=torch.float32)
    children = torch.cat([state.expand(len(joints), -1), joints], 1)
    rows = torch.cat([torch.as_tensor(rng.normal(size=(args.rollouts, n_obs)), dtype=torch.float32),
                      joints[rng.integers(0, len(joints), args.rollouts)]], 1)
    times = {}
    for name, g in graphs.items():
        net = FactoredMLP(g, (100, 100), activation="relu")
        plan = net.block_rows(children)
        with torch.no_grad():
            expansion = seconds(lambda: net.forward_at(children, plan), args.repeats)
            one_each = seconds(lambda: net(rows), args.repeats)
        times[name] = expansion + one_each
        print(f"{name:>10}: {len(net.blocks):2d} blocks, expansion of {len(joints)} joint actions "
              f"{expansion * 1e3:6.3f} ms ({plan.evaluated} block rows), {args.rollouts} rows one each "
              f"{one_each * 1e3:6.3f} ms, a step's two calls {times[name] * 1e3:6.3f} ms", flush=True)
    for name in ("one done", "in parts", "no done"):
        print(f"{name}: the model's time a step at {times[name] / times['ordinary']:.2f}x the ordinary model's")


if __name__ == "__main__":
    main()
