"""What one node expansion and one search step cost as the joint action grows: time and memory at 2^10, 2^12,
2^14 and 2^16 children.

    python benchmarks/timings/mcts_expansion.py [--cartpoles 10 12 14 16] [--repeats 20] [--rollouts 200]

Multi-CartPole with n cartpoles has 2^n joint actions. For each n, the factored transition model (masked and
shared) and the ordinary one predict every child of one node (``TransitionModel.children``, block by block),
timed over ``--repeats`` expansions, beside the block rows the network evaluates and the memory a search node
holds (its arrays over all children: next observations, rewards, terminations, visit counts and values, as
``rllib_factored.algorithms.uct.Node`` keeps them). Then one search step as FactoredMCTS makes it (``--rollouts``, depth 2,
Table 1's 8-cartpole setting), timed over 5 steps, with the memory its tree holds. Torch uses one thread; the
model is untrained (its cost does not depend on its weights).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from rllib_factored.algorithms.uct import Node, SearchModel, search
from rllib_factored.envs.joint_action import JointActionCodec
from rllib_factored.envs.multi_cartpole import MultiCartPoleEnv
from rllib_factored.models.transition_model import TransitionModel


def node_bytes(n_children: int, n_obs: int) -> int:
    """A search node's arrays: next obs (float32), reward (float32), termination (bool), visits and values
    (float64 each)."""
    return n_children * (4 * n_obs + 4 + 1 + 8 + 8)


def tree_bytes(node: Node) -> int:
    """The arrays a search tree holds: each node's visits and values, an expanded node's children, the single
    children asked for."""
    own = node.n.nbytes + node.w.nbytes + sum(a.nbytes for a in (node.next_obs, node.rewards, node.dones)
                                              if a is not None)
    own += sum(obs.nbytes + 5 for obs, _, _ in node.known.values())
    return own + sum(tree_bytes(child) for child in node.children.values())


def search_step(model: TransitionModel, joint: torch.Tensor, plan, obs: np.ndarray, rollouts: int):
    """(seconds per search step, bytes of its tree) over 5 steps from ``obs``, every child predicted to go on
    (an untrained model's terminations would cut the tree at random)."""
    actions = joint.numpy()

    def expand(o):
        next_obs, reward, done = model.children(torch.as_tensor(o), joint, plan)
        return next_obs.numpy(), reward.numpy(), np.zeros(len(done), bool)

    def step(o, joints):
        rows = torch.as_tensor(np.concatenate([o, actions[joints]], 1))
        next_obs, reward, done = model.predict(rows)
        return next_obs.numpy(), reward.numpy(), np.zeros(len(done), bool)

    searched, rng = SearchModel(expand, step), np.random.default_rng(0)
    search(obs, searched, len(actions), rollouts, 2, 0.9, 6.4, rng)  # warm
    start = time.perf_counter()
    for _ in range(5):
        _, root = search(obs, searched, len(actions), rollouts, 2, 0.9, 6.4, rng)
    return (time.perf_counter() - start) / 5, tree_bytes(root)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cartpoles", type=int, nargs="+", default=[10, 12, 14, 16])
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--rollouts", type=int, default=200)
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
            seconds, tree = search_step(model, joint, plan, np.zeros(graph.n_obs, np.float32), args.rollouts)
            print(f"2^{n} = {len(joint):6,} children, {name:>16}: {per * 1e3:8.2f} ms per expansion, "
                  f"{plan.evaluated:7,} block rows (of {len(model.net.blocks)} x {len(joint):,}), "
                  f"plan made once in {planning:.2f} s; an expanded node holds "
                  f"{node_bytes(len(joint), graph.n_obs) / 2**20:.2f} MiB; a search step of {args.rollouts} rollouts "
                  f"{seconds * 1e3:7.1f} ms, its tree {tree / 2**20:6.1f} MiB", flush=True)


if __name__ == "__main__":
    main()
