"""The first non-finite number stops a trial, with an error that says where it came from.

Left alone, a NaN reward trains iterations of NaN loss and ends far from its cause, a NaN observation fails deep in
torch ("probability tensor contains either inf, nan") as if the model were at fault, and an inf reward or a loss
gone to inf trains on and reports its numbers. :func:`with_finite_checks` adds two RLlib callbacks to a config:
every observation and reward an env runner records is checked as it arrives (the env, the episode's step, the
observation's key and index); every loss term the learners report is checked after each iteration.
"""

from __future__ import annotations

import numpy as np
import tree  # dm-tree, an RLlib dependency


class NonFiniteError(ValueError):
    """A NaN or an infinity where a trial needs a number."""


def check_episode_step(*, episode, env_runner=None, **kwargs) -> None:
    """An ``on_episode_start`` / ``on_episode_step`` callback: the episode's newest observation and reward."""
    step = episode.t  # the env step within the whole episode (len(episode) is this sample's chunk)
    obs = episode.get_observations(-1)
    if not _all_finite(obs):
        raise NonFiniteError(f"{_env_of(env_runner)}: the observation at step {step} of an episode has {_first_bad(obs)}")
    if step:
        reward = episode.get_rewards(-1)
        if not np.isfinite(reward):
            raise NonFiniteError(f"{_env_of(env_runner)}: the reward at step {step} of an episode is {reward}")


def check_train_result(*, algorithm=None, result=None, **kwargs) -> None:
    """An ``on_train_result`` callback: each learner's loss terms (RLlib's ``*loss*`` metrics) this iteration; the
    error names every term that is not finite, the total last."""
    for module_id, metrics in (result or {}).get("learners", {}).items():
        if not isinstance(metrics, dict):
            continue
        bad = sorted(((key, value) for key, value in metrics.items()
                      if "loss" in key and isinstance(value, (int, float, np.floating)) and not np.isfinite(value)),
                     key=lambda item: (item[0] == "total_loss", item[0]))
        if bad:
            iteration = (result or {}).get("training_iteration", getattr(algorithm, "iteration", "?"))
            terms = ", ".join(f"{key!r} is {value}" for key, value in bad)
            raise NonFiniteError(f"iteration {iteration}: the learner's loss term {terms} (module {module_id!r}): "
                                 f"training diverged (too large a learning rate?) or learned from non-finite data")


def with_finite_checks(config):
    """``config`` with both checks among its callbacks (once each)."""
    for event, hook in (("on_episode_start", check_episode_step), ("on_episode_step", check_episode_step),
                        ("on_train_result", check_train_result)):
        hooks = getattr(config, f"callbacks_{event}")
        hooks = [] if hooks is None else list(hooks) if isinstance(hooks, (list, tuple)) else [hooks]
        if hook not in hooks:
            config.callbacks(**{event: [*hooks, hook]})
    return config


def _all_finite(obs) -> bool:
    if isinstance(obs, np.ndarray) and obs.dtype.kind == "f":
        return bool(np.isfinite(obs).all())
    return all(np.isfinite(np.asarray(leaf, dtype=float)).all() for leaf in tree.flatten(obs)
               if np.asarray(leaf).dtype.kind in "fc")


def _first_bad(obs) -> str:
    for path, leaf in tree.flatten_with_path(obs):
        values = np.asarray(leaf, dtype=float).ravel()
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            key = "".join(f"[{p!r}]" for p in path)
            index = f"[{bad[0]}]" if np.ndim(leaf) else ""
            return f"{values[bad[0]]} at observation{key}{index}"
    return "a non-finite value"


def _env_of(env_runner) -> str:
    config = getattr(env_runner, "config", None)
    env, env_config = getattr(config, "env", None), getattr(config, "env_config", None)
    return f"env {env!r}" + (f" (env_config {dict(env_config)})" if env_config else "") if env else "the env"
