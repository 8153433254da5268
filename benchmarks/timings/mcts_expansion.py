"""What one node expansion costs as the joint action grows: time and memory at 2^10, 2^12 and 2^14 children.

    python benchmarks/timings/mcts_expansion.py [--cartpoles 10 12 14] [--repeats 20]

Multi-CartPole with n cartpoles has 2^n joint actions. For each n, the factored transition model (masked and
shared) and the ordinary one predict every child of one node (``TransitionModel.children``, block by block),
timed over ``--repeats`` expansions, beside the block rows the network evaluates and the memory a search node
holds (its arrays over all children: next observations, rewards, terminations, visit counts and values, as
``rllib_factored.uct.Node`` keeps them). Torch uses one thread; the model is untrained (its cost does not depend
on its weights).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from rllib_factored.envs.joint_action import JointActionCodec
from rllib_factored.envs.multi_cartpole import MultiCartPoleEnv
from rllib_factored.transition_model import TransitionModel


def node_bytes(n_children: int, n_obs: int) -> int:
    """A search node's arrays: next obs (float32), reward (float32), termination (bool), visits and values
    (float64 each)."""
    return n_children * (4 * n_obs + 4 + 1 + 8 + 8)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cartpoles", type=int, nargs="+", default=[10, 12, 14])
    parser.add_argument("--repeats", type=int, default=20)
    args = parser.parse_args()
    torch.set_num_threads(1)
    for n in args.cartpoles:
        graph = MultiCartPoleEnv(n).factored_graph("transition")
        joint = torch.as_tensor(JointActionCodec([2] * n).table(), dtype=torch.float32)
        obs = torch.zeros(graph.n_obs)
        for name, g, mode in [("factored/masked", graph, "masked"), ("factored/shared", graph, "shared"),
                              ("ordinary", graph.dense(), "masked")]:
            model = TransitionModel(g, (100, 100), mode)
            start = time.perf_counter()
            plan = model.expansion(joint)
            planning = time.perf_counter() - start
            model.children(obs, joint, plan)  # warm
            start = time.perf_counter()
            for _ in range(args.repeats):
                model.children(obs, joint, plan)
            per = (time.perf_counter() - start) / args.repeats
            print(f"2^{n} = {len(joint):6,} children, {name:>16}: {per * 1e3:8.2f} ms per expansion, "
                  f"{plan.evaluated:7,} block rows (of {len(model.net.blocks)} x {len(joint):,}), "
                  f"plan made once in {planning:.2f} s; a node holds {node_bytes(len(joint), graph.n_obs) / 2**20:.2f} "
                  f"MiB", flush=True)


if __name__ == "__main__":
    main()
