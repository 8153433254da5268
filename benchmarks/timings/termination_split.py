"""What one termination block per cart would buy Factored MCTS on Multi-CartPole-8 (issue 52, section 5), measured
before building it.

    python benchmarks/timings/termination_split.py [--cartpoles 8] [--rollouts 200] [--repeats 200]

Multi-CartPole's ``done`` is an OR over its carts, but the env's transition graph gives it one block that reads every
cart and every push. The search in waves (``rllib_factored.algorithms.uct``) makes two model calls a real step at
Table 1's 8-cartpole settings (``benchmarks/timings/mcts_speed.py``): the root's expansion, every joint action at
once with each block at the distinct values of its action parents (``FactoredMLP.block_rows``), and one call of a
row per rollout. This times both calls for four networks of the same hidden sizes:

- ``ordinary``: the graph dense, one block;
- ``factored``: the env's graph, ``done`` one block reading everything;
- ``done split``: the same with ``done`` as one block per cart, reading its cart and its push (what an OR over
  per-cart terminations would run; the OR itself costs nothing here);
- ``no done``: the env's graph without ``done``, the floor a termination of no cost would give.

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


def variants(graph) -> tuple[dict[str, FactoredGraph], int]:
    """The four graphs over the env's inputs (see the module docstring), and the observation's size."""
    n_obs = graph.n_obs
    outputs = {g: list(idx) for g, idx in graph.outputs.items() if g != "done"}
    parents = {g: list(p) for g, p in graph.parents.items() if g != "done"}
    done = graph.outputs["done"][0]
    carts = list(graph.observation)
    split_outputs = {**outputs, **{f"done_{c}": [done + k] for k, c in enumerate(carts)}}
    split_parents = {**parents, **{f"done_{c}": [c, a] for c, a in zip(carts, graph.action)}}
    inputs = {g: list(idx) for g, idx in graph.inputs.items()}
    return {"ordinary": graph.dense(), "factored": graph,
            "done split": FactoredGraph(inputs, split_outputs, split_parents),
            "no done": FactoredGraph(inputs, outputs, parents)}, n_obs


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
    graphs, n_obs = variants(graph)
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
    for name in ("factored", "done split", "no done"):
        print(f"{name}: the model's time a step at {times[name] / times['ordinary']:.2f}x the ordinary model's")


if __name__ == "__main__":
    main()
