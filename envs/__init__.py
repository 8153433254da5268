"""The paper's environments, each with its factored graphs, registered with gymnasium and RLlib.

Where each env's graphs are defined: ``bitflip.py``, ``multi_cartpole.py``, ``simple_taxi.py``,
``robots.py`` (HalfCheetah, Ant, Humanoid), each in its ``_policy_graph`` / ``_transition_graph``; the IPPC
planning domains' (``rddl.py``) are read from their RDDL files by ``rddl_graph.py``.
"""

from __future__ import annotations

import gymnasium as gym

from rllib_factored.envs.joint_action import JointDiscreteAction, with_joint_action

# Importing the package (rllib_factored) calls register_envs() and again after every ray.init().

#: gymnasium id -> (entry point, max_episode_steps); BitFlip truncates itself at 3n steps.
ENV_SPECS = {
    "rllib_factored/BitFlip-v0": ("rllib_factored.envs.bitflip:BitFlipEnv", None),
    "rllib_factored/MultiCartPole-v0": ("rllib_factored.envs.multi_cartpole:MultiCartPoleEnv", 200),
    "rllib_factored/SimpleTaxi-v0": ("rllib_factored.envs.simple_taxi:SimpleTaxiEnv", 200),
    "rllib_factored/HalfCheetahBullet-v0": ("rllib_factored.envs.robots:HalfCheetahEnv", 1000),
    "rllib_factored/AntBullet-v0": ("rllib_factored.envs.robots:AntEnv", 1000),
    "rllib_factored/HumanoidBullet-v0": ("rllib_factored.envs.robots:HumanoidEnv", 1000),
    "rllib_factored/RDDL-v0": ("rllib_factored.envs.rddl:RDDLEnv", None),  # the RDDL instance's horizon
}


def make_env(env_id: str, config: dict | None = None) -> gym.Env:
    """``gym.make(env_id, **config)``; ``joint_action: true`` in the config wraps it in JointDiscreteAction.

    This is the creator registered with RLlib, so ``config.environment(env_id, env_config={...})`` works
    in every Ray worker (the worker imports this package to unpickle it, which registers the ids there).
    """
    config = dict(config or {})
    joint = config.pop("joint_action", False)
    if not isinstance(joint, bool):
        raise ValueError(f"env_config 'joint_action' must be true or false, got {joint!r}")
    try:
        env = gym.make(env_id, **config)
    except (gym.error.Error, TypeError, ImportError) as e:  # ImportError: a module:EnvId whose module is not there
        raise env_error(env_id, config, e) from None
    return JointDiscreteAction(env) if joint else env


def env_error(env_id, config, error: Exception) -> ValueError:
    """A one-line error for an env that cannot be made: gymnasium's own message (with its suggestion for a
    renamed id, ``Pendulum-v0`` -> ``Pendulum-v1``), or the keyword the env does not take."""
    if isinstance(error, TypeError):
        return ValueError(f"env {env_id!r} does not take env_config {dict(config)}: {error}")
    return ValueError(f"env {env_id!r}: {error}")


def register_envs() -> None:
    """Registers every id with gymnasium (if not yet there) and with RLlib's ``register_env``."""
    from functools import partial

    from ray.tune.registry import register_env

    for env_id, (entry_point, max_steps) in ENV_SPECS.items():
        if env_id not in gym.registry:
            gym.register(env_id, entry_point=partial(with_joint_action, entry_point), max_episode_steps=max_steps)
        register_env(env_id, partial(make_env, env_id))

__all__ = ["ENV_SPECS", "JointDiscreteAction", "env_error", "make_env", "register_envs"]
