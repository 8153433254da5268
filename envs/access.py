"""An env as RLlib would make it, read on the driver: its spaces, its graphs, its action components.

The driver checks a run before Ray starts (a trial's model builds for the env's spaces; a graph kind resolves
to the env's graph) with the env RLlib's env runners will make: a registered creator, one of this package's
ids, a gymnasium id, or an env class. Each reader makes the env, reads it and closes it.
"""

from __future__ import annotations

from typing import Mapping

import gymnasium as gym

from rllib_factored.core import upstream
from rllib_factored.envs import ENV_SPECS, env_error, make_env
from rllib_factored.graphs.graph import FactoredGraph


def make_env_as_rllib(env, env_config: Mapping | None):
    """The env RLlib would make for ``env`` (an id, registered or gymnasium's, or a class); a named error if not."""
    config = dict(env_config or {})
    try:
        if isinstance(env, type):
            return env(config)
        if env in ENV_SPECS:
            return make_env(env, config)
        if upstream.registered_env_creator(env) is not None:
            return upstream.registered_env_creator(env)(config)
        return gym.make(env, **config)
    except (gym.error.Error, TypeError, ImportError) as e:  # ImportError: a module:EnvId whose module is not there
        raise env_error(env if isinstance(env, str) else env_label(env), config, e) from None


def with_env(env, env_config: Mapping | None, read):
    """Makes the env as RLlib would, reads it, closes it."""
    made = make_env_as_rllib(env, env_config)
    try:
        return read(made)
    finally:
        made.close()


def env_graph(env, env_config: Mapping | None, kind: str) -> FactoredGraph:
    """The ``kind`` graph of the env RLlib would build for ``env`` (an id, registered or gymnasium's, or a class)."""
    return with_env(env, env_config, lambda made: made_env_graph(made, kind, env))


def made_env_graph(made, kind: str, env) -> FactoredGraph:
    """The ``kind`` graph of a made env (``env`` names it in the error where it has no graphs)."""
    source = made if hasattr(made, "factored_graph") else made.unwrapped
    if not hasattr(source, "factored_graph"):
        raise ValueError(f"env {env_label(env)} has no factored graphs (no factored_graph method): give 'graph' as "
                         f"a graph dict or file instead, or graph: discover (the trial finds it from its own first "
                         f"transitions)")
    return source.factored_graph(kind)


def env_spaces(env, env_config: Mapping | None) -> tuple[gym.Space, gym.Space]:
    """(observation space, action space) of the env RLlib would make."""
    return with_env(env, env_config, lambda made: (made.observation_space, made.action_space))


def action_components(made) -> tuple[int, ...]:
    """The sizes n_k of a made env's discrete action components (a joint ``Discrete`` action: its components)."""
    if hasattr(made, "nvec"):  # JointDiscreteAction
        return tuple(made.nvec)
    space = made.action_space
    if isinstance(space, gym.spaces.MultiDiscrete):
        return tuple(int(n) for n in space.nvec)
    if isinstance(space, gym.spaces.Discrete):
        return (int(space.n),)
    raise ValueError(f"The env's action space {space} has no discrete components")


def action_constraint(made) -> dict | None:
    """A made env's :class:`~rllib_factored.envs.joint_action.ActionConstraint` as a dict, or None."""
    constraint = getattr(made.unwrapped, "action_constraint", None)
    return None if constraint is None else constraint.to_dict()


def env_label(env) -> str:
    """How an error names an env: a class by its name, an id quoted."""
    return env.__name__ if isinstance(env, type) else repr(env)

