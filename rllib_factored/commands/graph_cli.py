"""``rllib graph``: discover a transition graph from an env's transitions, or check one against them.

    rllib graph discover --env ID [--env-config JSON] --steps N [--policy random|CHECKPOINT] [--seed S]
                         [--out graph.yaml] [--draw graph.png]
    rllib graph check --env ID [--graph graph.yaml] [--env-config JSON] --steps N [--seed S] [--screen]
    rllib graph check --scores found.json.gz (--graph graph.yaml | --env ID [--env-config JSON])

Both collect ``--steps`` transitions of a random policy (:meth:`rllib_factored.models.transitions.Transitions.collect`), or
of a trained one (``--policy CHECKPOINT``: :func:`rllib_factored.results.evaluate.transitions`, exploring as in training:
data that reaches what a random policy rarely does, such as BitFlip's goal), and fit
:func:`rllib_factored.discovery.discovery.discover`'s models, printing progress. ``discover`` prints the graph it found
with each edge's score and, where the env has a transition graph of its own, the edges where the two differ;
``--out`` writes it (a tuned example reads it as ``model_config: {graph: graph.yaml}``), ``--draw`` draws it with
those edges marked, ``--scores`` saves the whole discovery (:meth:`~rllib_factored.discovery.discovery.Discovery.save`).
``check`` prints, for a graph file, the edges the data does not support and the ones it shows that the graph
lacks: from a new fit, or from a discovery saved with ``--scores`` (no collection, no fit). The file may hold a
transition graph (checked edge by edge, with scores) or a policy or value graph, as PPO and DQN take (checked
against the one the discovered transition graph gives). Without ``--graph`` it checks the env's own transition
graph: the one its code (or, for an RDDL domain, its file) states. ``--screen`` checks a transition graph with one
test per output rather than per edge (:func:`rllib_factored.discovery.graph_screen.screen_graph`: for graphs of many groups,
where the edge-by-edge fit takes hours), naming the missing edges of the outputs it flags; it does not test the
graph's own edges.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from rllib_factored.core.outputs import check_file, ray_session
from rllib_factored.core.schema import json_object, positive_int
from rllib_factored.discovery import discovery
from rllib_factored.discovery.discover_in_run import groups_of
from rllib_factored.discovery.graph_screen import screen_graph
from rllib_factored.graphs.graph import FactoredGraph, TransitionGraph
from rllib_factored.models.model_config import discovery_steps, error_rate
from rllib_factored.models.transitions import Transitions, check_memory
from rllib_factored.results import checkpoints, evaluate
from rllib_factored.results.plots import draw_graph

HELP = "discover a transition graph from an env's transitions, or check one against them"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    commands = parser.add_subparsers(dest="graph_command", required=True)
    for name, help_text in (("discover", "find the transition graph the data supports"),
                            ("check", "check a graph file against the data")):
        sub = commands.add_parser(name, help=help_text)
        sub.add_argument("--env", required=name == "discover", help="the env id (registered, or gymnasium's)")
        sub.add_argument("--env-config", help="JSON: the env's config")
        sub.add_argument("--steps", type=int, default=5000, help="transitions to collect (default 5000)")
        sub.add_argument("--policy", default="random",
                         help="the policy that collects them: random (default), or a checkpoint rllib train wrote "
                              "of a policy in --env (a trial folder: its latest), acting as in training")
        sub.add_argument("--seed", type=int, default=0)
        sub.add_argument("--alpha", type=float, default=0.01, help="the family-wise error rate of the edge tests")
        sub.add_argument("--fit-steps", type=int, default=3000, help="the most gradient steps of the fit")
        if name == "discover":
            sub.add_argument("--out", type=Path, help="write the graph here (YAML)")
            sub.add_argument("--draw", type=Path, help="draw it here (PNG), edges that differ from the env's marked")
            sub.add_argument("--scores", type=Path,
                             help="save the discovery (the graph, every candidate edge's score) here (.json[.gz])")
        else:
            sub.add_argument("--graph", type=Path,
                             help="the graph file to check (YAML): a transition, policy or value graph; default: "
                                  "--env's own transition graph")
            sub.add_argument("--kind", choices=("policy", "value"),
                             help="what --graph holds, where --env states no transition graph and the graph's "
                                  "outputs could be the action's entries or the reward components")
            sub.add_argument("--scores", type=Path,
                             help="check against this saved discovery (rllib graph discover --scores) instead of "
                                  "collecting and fitting; --env and the collection flags are then not used")
            sub.add_argument("--screen", action="store_true",
                             help="one test per output, not per edge: does anything outside its parents tell more? "
                                  "(a transition graph; O x 5 models, not O x (G + 7): for graphs of many groups); "
                                  "names the missing edges of the outputs it flags, tests none of the graph's own")


def run(args) -> int:
    """Runs ``rllib graph``; a mistake in the arguments is a ValueError, which the caller prints."""
    env_config = json_object("--env-config", args.env_config)
    discovery_steps("--steps", args.steps)  # the rules model_config's discover key has
    positive_int("--fit-steps", args.fit_steps)
    error_rate("--alpha", args.alpha)
    for flag in ("out", "draw", "scores"):  # every file it will write, before the collection and the fit
        if args.graph_command == "discover" and getattr(args, flag) is not None:
            check_file(getattr(args, flag), f"--{flag}")
    graph, own, probe = None, None, None
    if args.env is not None:  # the env first: an id that does not resolve is the first error, not the graph's kind
        probe = Transitions.collect(args.env, 1, env_config, seed=args.seed)  # the layout, before the real work
        own = groups_of(args.env, env_config)
    if args.graph_command == "check":
        if args.graph is None and args.env is None:
            raise ValueError("rllib graph check needs --graph (a graph file) or --env (its own transition graph)")
        graph = FactoredGraph.load(args.graph) if args.graph is not None else _own_graph(args.env, own)
        if args.screen and args.scores is not None:
            raise ValueError("--screen fits its own models on new transitions: it does not read --scores")
        if args.screen and not isinstance(graph, TransitionGraph):
            raise ValueError(f"--screen checks a transition graph; {str(args.graph)!r} holds a "
                             f"{type(graph).__name__} (a policy or value graph): check it without --screen")
        if args.scores is not None:
            print(discovery.Discovery.load(args.scores).check(graph), flush=True)
            return 0
        if args.env is None:
            raise ValueError("rllib graph check needs --env (to collect and fit) or --scores (a saved discovery)")
        if not isinstance(graph, TransitionGraph) and own is None:
            own = groups_from(graph, probe, args.kind, f"graph file {str(args.graph)!r}")
        elif not isinstance(graph, TransitionGraph):  # before a single transition, as the check would after the fit
            discovery.derived_kind(graph, own)
    if isinstance(graph, TransitionGraph):
        graph.single_termination().check_sizes(probe.inputs.shape[1], probe.targets.shape[1], f"{args.env}'s transitions")
    check_memory(args.steps, probe, "--steps")
    say = lambda line: print(f"  {line}", flush=True)
    data = _collect(args, env_config, say)
    if graph is not None and args.screen:
        print("fitting the models of the screen", flush=True)
        print(screen_graph(graph, data, alpha=args.alpha, seed=args.seed, max_steps=args.fit_steps, progress=say),
              flush=True)
        return 0
    if graph is not None:
        print("fitting the models", flush=True)
        print(discovery.check_graph(graph, data, groups=own, alpha=args.alpha, seed=args.seed,
                                    max_steps=args.fit_steps, progress=say), flush=True)
        return 0
    print("fitting the models", flush=True)
    found = discovery.discover(data, own, alpha=args.alpha, seed=args.seed, max_steps=args.fit_steps,
                               progress=say)
    print(found)
    if own is not None:
        r = discovery.recovery(found, own)
        print(f"against {args.env}'s own transition graph: precision {r['precision']:.2f}, recall {r['recall']:.2f}")
        for title, edges in (("found, not in the env's graph", r["extra"]), ("in the env's graph, not found", r["missing"])):
            if edges:
                print(f"  {title}: " + ", ".join(f"{o} <- {i}" for o, i in edges))
    for path, write in ((args.out, found.graph.save), (args.scores, found.save)):
        if path is not None:
            write(path)
            print(f"wrote {path}")
    if args.draw is not None:
        draw_graph(found.graph, args.draw, title=f"{args.env}: discovered from {args.steps:,} transitions", reference=own)
        print(f"drew {args.draw}")
    return 0


def _own_graph(env: str, own: TransitionGraph | None) -> TransitionGraph:
    """The env's own transition graph, the one ``rllib graph check`` checks where no --graph is given."""
    if own is None:
        raise ValueError(f"--env {env} states no transition graph of its own: give --graph FILE (a transition graph, "
                         f"or the policy or value graph you train with)")
    return own


def groups_from(graph: FactoredGraph, probe: Transitions, kind: str | None, where: str) -> dict:
    """The groups to discover over, for an env with no transition graph of its own, from the policy or value graph
    a user trains with: its inputs are the observation's groups, and its outputs the action's (a policy graph) or
    the reward components (a value graph)."""
    fits = {"policy": graph.n_outputs == probe.action.shape[1], "value": graph.n_outputs == probe.rewards.shape[1]}
    if graph.n_inputs != probe.obs.shape[1] or not any(fits.values()):
        raise ValueError(f"{where} reads {graph.n_inputs} inputs into {graph.n_outputs} outputs, and the env's "
                         f"transitions have {probe.obs.shape[1]} observation, {probe.action.shape[1]} action and "
                         f"{probe.rewards.shape[1]} reward entries: a policy graph reads the observation into the "
                         f"action, a value graph into the reward components")
    if kind is None:
        if all(fits.values()):
            raise ValueError(f"{where}'s {graph.n_outputs} outputs could be the action's entries (a policy graph) or "
                             f"the reward components (a value graph): say which with --kind policy|value")
        kind = "policy" if fits["policy"] else "value"
    elif not fits[kind]:
        raise ValueError(f"--kind {kind}: {where} has {graph.n_outputs} outputs, and the env's "
                         f"{'action' if kind == 'policy' else 'reward components'} "
                         f"{probe.action.shape[1] if kind == 'policy' else probe.rewards.shape[1]}")
    outputs = {name: list(idx) for name, idx in graph.outputs.items()}
    observation = {name: list(idx) for name, idx in graph.inputs.items()}
    return {"observation": observation, **({"action": outputs} if kind == "policy" else {"rewards": list(outputs)})}


def _collect(args, env_config, say):
    """``--steps`` transitions of ``--policy`` in ``--env``: random, or a checkpoint's policy (on a local Ray)."""
    if args.policy == "random":
        print(f"collecting {args.steps:,} transitions of a random policy in {args.env}", flush=True)
        return Transitions.collect(args.env, args.steps, env_config, seed=args.seed, progress=say)
    try:
        checkpoint = checkpoints.check_readable(args.policy)
    except ValueError as e:
        raise ValueError(f"--policy is 'random' or a checkpoint, and {e}") from None
    trained_in = checkpoints.checkpoint_env(checkpoint)
    if trained_in is not None and trained_in != args.env:
        raise ValueError(f"--policy {str(checkpoint)!r} is a policy of {trained_in!r}, not of --env {args.env!r}")
    print(f"collecting {args.steps:,} transitions of {checkpoint}'s policy in {args.env}", flush=True)
    with ray_session():  # RLlib restores the checkpoint's algorithm on it
        return evaluate.transitions(checkpoint, args.steps, env_config=env_config, seed=args.seed, progress=say)
