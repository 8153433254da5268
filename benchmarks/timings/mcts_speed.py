"""Factored MCTS search speed in the 8-cartpole setting of appendix Table 1: simulations per second and the share
of search time spent in the network, in one run.

    python benchmarks/timings/mcts_speed.py [--steps 30] [--rollouts 200] [--depth 2] [--cartpoles 8]
                                            [--factored-hidden 100 100] [--paths waves "every node" "whole network"]

A FactoredMCTS trainer on Multi-CartPole fits its model on warm-up data, then searches ``--steps`` real steps
from the same states. One simulation is one root-to-depth descent. Each model is timed with three searches:

- ``waves``: the trainer's search (``rllib_factored.algorithms.uct``): rollouts that try the root's untried actions run as
  one wave, one batched model call per level; where the wave is the whole search each node below the root is
  asked for the one child its path takes, else a node is expanded block by block when first needed;
- ``every node``: the search before waves: every node expanded, block by block (each block at the distinct
  values of its action parents), on its first visit, rollouts one at a time;
- ``whole network`` (factored modes): the same, every child through the whole network, the expansion before
  block-wise evaluation.

For ``every node`` the line also gives the rows the network evaluates per expansion and the share of the
network's time taken by the blocks that read every action (Multi-CartPole's ``done``): the network timed again
with those blocks' action parents dropped, so that each runs on one row. Torch uses one thread.

``--factored-hidden`` gives the factored models other hidden sizes (each block's), the ordinary model keeping the
trainer's (Table 1's); ``benchmarks/studies/transition_model_fit.py --factored-hidden`` gives the same models'
held-out losses. ``--paths`` times only the searches named.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np
import torch

import rllib_factored  # noqa: F401
from rllib_factored.algorithms.factored_mcts import FactoredMCTS
from rllib_factored.algorithms.uct import SearchModel, search
from rllib_factored.models.transition_model import TransitionModel


def timed_search(trainer, searched, expand, args, states) -> tuple[float, float, int, int]:
    """(seconds in all, seconds in the model, expansions, model calls) over a search from each state, with the
    search model ``searched(expand, step)`` makes of ``expand`` and the trainer's ``predict`` (each call counted
    and timed)."""
    in_model, calls = 0.0, {"expand": 0, "step": 0}

    def counted(kind, f):
        def call(*a):
            nonlocal in_model
            start = time.perf_counter()
            out = f(*a)
            in_model += time.perf_counter() - start
            calls[kind] += 1
            return out
        return call

    model = searched(counted("expand", expand), counted("step", trainer.predict))
    rng = np.random.default_rng(0)
    start = time.perf_counter()
    for obs in states:
        search(obs, model, len(trainer.joint_actions), args.rollouts, args.depth, 0.9, 6.4, rng)
    return time.perf_counter() - start, in_model, calls["expand"], calls["expand"] + calls["step"]


def every_node_expanded(expand, step) -> SearchModel:
    """The search before waves: a node's every child predicted on its first visit (one model call per node); the
    trainer's ``step`` goes unused."""
    def one_each(obs, joints):
        children = [expand(o) for o in obs]
        return tuple(np.stack([child[part][j] for child, j in zip(children, joints)]) for part in range(3))
    return SearchModel(expand=expand, step=one_each)


def whole_network(trainer):
    """Every child through the whole network: the expansion as it was before block-wise evaluation."""
    def expand(obs):
        rows = np.concatenate([np.repeat(obs[None], len(trainer.joint_actions), 0), trainer.joint_actions], 1)
        next_obs, reward, done = trainer.model.predict(torch.as_tensor(rows, dtype=torch.float32))
        return next_obs.numpy(), reward.numpy(), done.numpy()
    return expand


def reading_every_action_share(trainer, states, repeats: int = 50) -> float:
    """The share of the block-wise network time taken by the blocks that read every action: the same network
    timed again with those blocks' action parents dropped (each then runs on one row)."""
    graph, n_obs = trainer.model.net.graph, trainer.n_obs
    actions = {name for name, idx in graph.inputs.items() if min(idx) >= n_obs}
    full = [out for out, parents in graph.parents.items() if actions <= set(parents)]
    if not full:
        return 0.0
    cut = dataclasses.replace(graph, parents={o: [p for p in ps if o not in full or p not in actions]
                                              for o, ps in graph.parents.items()})
    x = torch.cat([torch.as_tensor(states[0], dtype=torch.float32).expand(len(trainer.joint_actions), -1),
                   trainer._children], 1)

    def seconds(net):
        plan = net.block_rows(x)
        with torch.no_grad():
            net.forward_at(x, plan)  # warm
            start = time.perf_counter()
            for _ in range(repeats):
                net.forward_at(x, plan)
        return time.perf_counter() - start

    same = TransitionModel(cut, trainer.cfg.fcnet_hiddens, trainer.cfg.mode).net
    return 1 - seconds(same) / seconds(trainer.model.net)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=30)
    parser.add_argument("--rollouts", type=int, default=200)
    parser.add_argument("--depth", type=int, default=2)
    parser.add_argument("--cartpoles", type=int, default=8)
    parser.add_argument("--factored-hidden", type=int, nargs="+")
    parser.add_argument("--paths", nargs="+", choices=("waves", "every node", "whole network"),
                        default=["waves", "every node", "whole network"])
    args = parser.parse_args()
    torch.set_num_threads(1)
    results = {}
    for dense, mode in [(False, "masked"), (False, "shared"), (False, "independent"), (True, "masked")]:
        trainer = FactoredMCTS(config={"env_config": {"num_cartpoles": args.cartpoles}, "rollouts": args.rollouts,
                                       "search_depth": args.depth, "dense": dense, "mode": mode,
                                       "warmup_steps": 400, "env_steps_per_iteration": 400,
                                       **({"fcnet_hiddens": args.factored_hidden}
                                          if args.factored_hidden and not dense else {})})
        trainer.train()  # warm-up data and a model fit
        states = trainer.train_data.arrays()[0][:args.steps, :trainer.n_obs]  # the same states for every model
        name = "ordinary" if dense else f"factored/{mode}"
        paths = [("waves", SearchModel, trainer.expand), ("every node", every_node_expanded, trainer.expand)]
        if not dense:
            paths.append(("whole network", every_node_expanded, whole_network(trainer)))
        for path, searched, expand in [p for p in paths if p[0] in args.paths]:
            total, in_model, expansions, calls = timed_search(trainer, searched, expand, args, states)
            results[(name, path)] = len(states) * args.rollouts / total
            line = (f"{name:>20} {path:>13}: {results[(name, path)]:8.0f} simulations/s, {total / len(states) * 1e3:6.1f}"
                    f" ms per real step, {expansions / len(states):5.1f} expansions and {calls / len(states):5.1f} "
                    f"model calls per step, {100 * in_model / total:4.1f}% of the time in the model")
            if path == "every node" and not dense:  # the ordinary model is one block that reads every action
                line += (f"; {trainer._expansion.evaluated} block rows per expansion (of "
                         f"{len(trainer.model.net.blocks)} x {len(trainer.joint_actions)}), "
                         f"{100 * reading_every_action_share(trainer, states):.0f}% of the network's time in the "
                         f"blocks that read every action")
            print(line, flush=True)
        trainer.stop()
    for path in [p for p in ("waves", "every node") if p in args.paths]:
        ordinary = results[("ordinary", path)]
        for (name, p), value in results.items():
            if name != "ordinary" and p == path:
                print(f"{path}: {name} at {value / ordinary:.2f}x the ordinary model's simulations/s")
    for (name, p), value in results.items():
        if p == "waves" and "every node" in args.paths:
            print(f"{name}: waves at {value / results[(name, 'every node')]:.1f}x every node expanded"
                  + (f", {value / results[(name, 'whole network')]:.1f}x through the whole network"
                     if (name, "whole network") in results else ""))


if __name__ == "__main__":
    main()
