"""The class a trial runs: the algorithm ``run:`` names, with whole checkpoints (:mod:`rllib_factored.core.resumable`),
its returns where Tune can score checkpoints by them, and, for an RLlib algorithm, a graph it may discover before it
builds its model (:mod:`rllib_factored.discovery.discover_in_run`) and check as it trains
(:mod:`rllib_factored.discovery.graph_check_in_run`).

:func:`trainable` makes it once per algorithm, named as Tune names the algorithm (``PPO``: the trial folders do
not change) and found by pickle as ``rllib_factored.run.trial.Trial_<name>``, so an RLlib checkpoint, which pickles
its algorithm's class, loads back.
"""

from __future__ import annotations

import functools

from rllib_factored.core import upstream
from rllib_factored.core.resumable import WholeCheckpoints
from rllib_factored.discovery.discover_in_run import DiscoversGraph
from rllib_factored.discovery.graph_check_in_run import ChecksGraph

PREFIX = "Trial_"


class ScoredCheckpoints:
    """Results carry the returns at flat keys, so that Tune keeps the best checkpoints by them (``--keep-best``;
    :func:`rllib_factored.core.upstream.checkpoint_score_key`)."""

    def step(self):
        return upstream.with_checkpoint_scores(super().step(), (upstream.EPISODE_RETURN, upstream.EVAL_EPISODE_RETURN))


@functools.cache
def trainable(cls: type) -> type:
    """``cls`` with :class:`WholeCheckpoints` and, for an RLlib Algorithm, :class:`ChecksGraph` over
    :class:`DiscoversGraph` (a discovered graph is the one checked)."""
    from ray.rllib.algorithms.algorithm import Algorithm

    if issubclass(cls, WholeCheckpoints):
        return cls
    mixins = (WholeCheckpoints, ScoredCheckpoints, ChecksGraph, DiscoversGraph) if issubclass(cls, Algorithm) else \
        (WholeCheckpoints, ScoredCheckpoints)
    made = type(cls.__name__, (*mixins, cls), {"__module__": __name__})
    made.__qualname__ = PREFIX + cls.__name__
    return made


def __getattr__(name: str):
    """``Trial_<run>`` for pickle: the class :func:`trainable` made for ``run:``."""
    if name.startswith(PREFIX):
        from rllib_factored.core import registry

        try:
            return trainable(registry.algorithm_class(name[len(PREFIX):]))
        except ValueError:
            pass
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
