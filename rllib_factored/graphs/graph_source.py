"""How a graph gets in: every place that takes a graph (a module's model_config, a tuned example, FactoredMCTS's
config, ``rllib graph check``, :class:`~rllib_factored.models.nn.FactoredMLP`) turns what it was given into a
:class:`~rllib_factored.graphs.graph.FactoredGraph` here, and nowhere else.

A graph arrives as one of:

- a :class:`FactoredGraph`, or its plain dict (``to_dict()``): used as it is;
- a graph file (``.yaml``, ``.yml``, ``.json``; ``rllib graph discover --out`` writes one): read with
  ``yaml.safe_load``; a transition graph in it gives every kind (:func:`graph_of_kind`);
- a graph *kind* of the env (``"policy"``, ``"value"``, ``"transition"``): what the env's
  ``factored_graph(kind)`` returns. Only the driver resolves kinds, where it can make the env; a module is
  given the graph itself, so that it builds and restores where no env is registered;
- ``"discover"`` (:data:`DISCOVER`): the trial finds it from its own first transitions before it builds its
  module (:mod:`rllib_factored.discovery.discover_in_run`).

:func:`graph_path` makes a file name absolute (a tuned example's are relative to the YAML) before the run, so
that a trial on another node reads the graph the driver checked; :func:`resolve_graph` turns any of the four
into the graph of the kind wanted, checking a file's sizes against the env's own graph; :func:`as_graph` is
the module side, which takes only a graph or a dict and says what to do with a file or a kind.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable, Mapping

import numpy as np

from rllib_factored.graphs.graph import FactoredGraph, TransitionGraph, policy_graph, value_graph

#: The graph value a trial resolves itself, by discovery.
DISCOVER = "discover"
#: A string ending so is a graph file (``model_config: {graph: graph.yaml}``); any other string is a graph kind.
GRAPH_FILE_SUFFIXES = (".yaml", ".yml", ".json")
#: The env's graph of a kind, or a ValueError where the env has none (the driver's way to an env's graphs).
EnvGraphs = Callable[[str], FactoredGraph]


def is_discover(value) -> bool:
    return isinstance(value, str) and value == DISCOVER


def is_graph_file(value) -> bool:
    return isinstance(value, str) and value.lower().endswith(GRAPH_FILE_SUFFIXES)


def graph_of_kind(graph: FactoredGraph, kind: str, where: str = "graph") -> FactoredGraph:
    """The ``kind`` graph that a graph file gives: a transition graph gives all three (:func:`policy_graph`,
    :func:`value_graph`, itself); any other graph is used as it is, as a policy or value graph."""
    if isinstance(graph, TransitionGraph):
        return {"policy": policy_graph, "value": value_graph, "transition": lambda g: g}[kind](graph)
    if kind == "transition":
        raise ValueError(f"{where} holds no transition graph (no 'transition' entry naming its observation, action "
                         f"and reward groups), and a transition graph is needed here")
    return graph


def as_graph(value, where: str = "graph", masks: bool = False) -> FactoredGraph:
    """A graph that is already a graph: a FactoredGraph or its dict (``masks``: or a 0/1 mask ``(n_outputs,
    n_inputs)``, one group per entry, as :class:`~rllib_factored.models.nn.FactoredMLP` takes).

    A file or a kind is refused with the way to give it: they are resolved on the driver
    (:func:`resolve_graph`, which ``with_factored_model`` and ``rllib train`` call)."""
    if isinstance(value, FactoredGraph):
        return value
    if is_graph_file(value):
        raise ValueError(f"{where} is the graph file {value!r}: a module takes the graph itself, as a dict. "
                         f"rllib train and with_factored_model read graph files (FactoredGraph.load reads one)")
    if is_discover(value):
        raise ValueError(f"{where} is 'discover', which a trial resolves before it builds its module: run the config "
                         f"with rllib train or Tune (trainable: rllib_factored.run.trial.trainable(its algorithm class)), "
                         f"or discover first (rllib graph discover --out graph.yaml) and give the graph")
    if isinstance(value, str):
        raise ValueError(f"{where} is the graph kind {value!r}: a module takes the graph itself, as a dict. Build "
                         f"model_config with rllib_factored.with_factored_model(config, ...), which resolves kinds of "
                         f"the config's env, or give the graph's to_dict()")
    try:
        if isinstance(value, Mapping):
            return FactoredGraph.from_dict(value)
        if masks:
            return FactoredGraph.from_matrix(np.asarray(value.detach().cpu() if hasattr(value, "detach") else value))
    except ValueError as e:
        raise ValueError(f"{where}: {e}") from None
    raise ValueError(f"{where} must be a factored graph dict, got {value!r}")


def graph_path(value: str, base_dir: Path, where: str) -> str:
    """A graph file's absolute path against ``base_dir``; a missing file is an error naming it."""
    path = (Path(base_dir) / Path(value).expanduser()).resolve()
    if not path.is_file():
        raise ValueError(f"{where} names the graph file {value!r}, which does not exist ({path})")
    return str(path)


def resolve_graph(value, kind: str, where: str, env_graphs: EnvGraphs | None = None,
                  env_name: str = "the env") -> FactoredGraph:
    """The ``kind`` graph that ``value`` gives: ``None`` or a kind name asks the env (``env_graphs``), a file is
    read and checked against the env's own graph of that kind where it has one, a graph or dict is itself."""
    if value is None:
        value = kind
    if is_graph_file(value):
        return _graph_file(value, kind, where, env_graphs, env_name)
    if isinstance(value, str):
        if env_graphs is None:
            return as_graph(value, where)  # the named refusal: no env here to ask
        return env_graphs(value)
    return as_graph(value, where)


def _graph_file(path: str, kind: str, where: str, env_graphs: EnvGraphs | None, env_name: str) -> FactoredGraph:
    where = f"{where}: graph file {path!r}"
    try:
        graph = graph_of_kind(FactoredGraph.load(path), kind, where)
    except ValueError as e:
        raise ValueError(f"{where}: {e}" if where not in str(e) and path not in str(e) else str(e)) from None
    if env_graphs is None:
        return graph
    try:
        own = env_graphs(kind)
    except ValueError:  # an env with no graphs of its own: the module's build checks the sizes
        return graph
    try:
        return graph.check_sizes(own.n_inputs, own.n_outputs, f"in {env_name}'s own {kind} graph (its env config's)")
    except ValueError as e:
        raise ValueError(f"{where}: {e}") from None
