"""A trial fitted to the Ray it runs on: one that asks for more than a local Ray has samples on the learner's process
instead (or, with ``--exact-resources``, is refused by name); on a cluster the request stands, with a warning."""

from __future__ import annotations

import sys

from rllib_factored.run.experiment import Experiment


def fit_resources(experiment: Experiment, cluster: dict, attached: bool, exact: bool = False) -> None:
    """A trial that asks more than Ray has would wait forever in Tune.

    On a local Ray an RLlib trial whose env runners do not fit samples on the learner's process instead, with the
    same number of envs in total (``num_env_runners=0``, ``num_envs_per_env_runner`` = runners x envs each): the
    parallelism changes, not the algorithm; one line says so. ``exact`` (``--exact-resources``) keeps the request
    and makes it an error naming the setting. On an attached cluster, which an autoscaler may grow, the request
    stands and a warning says what it needs.
    """
    short = _shortfall(experiment, cluster)
    if short is None:
        return
    config = experiment.config
    runners, envs = getattr(config, "num_env_runners", 0), getattr(config, "num_envs_per_env_runner", 1)
    if not attached and not exact and isinstance(runners, int) and runners > 0 and isinstance(envs, int):
        config.env_runners(num_env_runners=0, num_envs_per_env_runner=runners * envs)
        print(f"rllib: {experiment.name}: {short}; sampling on the learner's process instead, with the same "
              f"{runners * envs} envs (num_env_runners=0, num_envs_per_env_runner={runners * envs}); "
              f"--exact-resources keeps the request", flush=True)
        short = _shortfall(experiment, cluster)
        if short is None:
            return
    message = (f"experiment {experiment.name!r}: {short}; lower it, e.g. --config '{{\"num_env_runners\": 0}}'")
    if attached:
        print(f"rllib: warning: {message}", file=sys.stderr)
        return
    raise ValueError(message)


def _shortfall(experiment: Experiment, cluster: dict) -> str | None:
    """What the first trial that does not fit asks for, in words; None when every trial fits."""
    for config in experiment.trial_configs():
        request = experiment.trainable.default_resource_request(config)
        if request is None:  # a plain Tune trainable: one CPU
            continue
        for resource, amount in request.required_resources.items():
            if amount > cluster.get(resource, 0):
                return (f"a trial needs {amount:g} {resource} (num_env_runners={config.num_env_runners}, plus the "
                        f"learner), but Ray has {cluster.get(resource, 0):g}")
    return None
