"""Logged transitions of an env, in the layout of its transition graph: what graph discovery fits, what a
transition model learns from, and what ``rllib graph`` and ``rllib evaluate`` collect.

    data = Transitions.collect("rllib_factored/BitFlip-v0", 5000, {"n_bits": 4})   # a random policy
    data.inputs, data.targets        # (obs ‖ action), (next obs ‖ reward components ‖ done)
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Callable, Mapping

import gymnasium as gym
import numpy as np

from rllib_factored.envs.access import make_env_as_rllib
from rllib_factored.models.build_check import available_memory

#: Where a long collection or fit says how far it has come.
Progress = Callable[[str], None]


@dataclass(frozen=True)
class Transitions:
    """Logged transitions: ``obs`` and ``next_obs`` (N, n_obs), ``action`` (N, n_components), ``rewards`` the
    reward components (N, n_rewards), ``done`` terminations (N,). Truncations are not transitions of the dynamics:
    a step that was cut off is logged as it happened, with ``done`` false."""

    obs: np.ndarray
    action: np.ndarray
    next_obs: np.ndarray
    rewards: np.ndarray
    done: np.ndarray

    def __post_init__(self):
        arrays = {f.name: np.asarray(getattr(self, f.name), dtype=np.float32) for f in dataclasses.fields(self)}
        for name in ("action", "rewards"):
            if arrays[name].ndim == 1:
                arrays[name] = arrays[name][:, None]
        n = len(arrays["obs"])
        for name, a in arrays.items():
            want = 1 if name == "done" else 2
            if a.ndim != want or len(a) != n:
                raise ValueError(f"Transitions {name!r} must be {'(N,)' if want == 1 else '(N, width)'} with the "
                                 f"obs' N = {n}, got shape {a.shape}")
            if not np.isfinite(a).all():
                raise ValueError(f"Transitions {name!r} has non-finite values")
        if arrays["next_obs"].shape != arrays["obs"].shape:
            raise ValueError(f"Transitions 'next_obs' {arrays['next_obs'].shape} and 'obs' {arrays['obs'].shape} differ")
        for name, a in arrays.items():
            object.__setattr__(self, name, a)

    def __len__(self) -> int:
        return len(self.obs)

    @property
    def inputs(self) -> np.ndarray:
        """obs ‖ action: a transition graph's input layout."""
        return np.concatenate([self.obs, self.action], 1)

    @property
    def targets(self) -> np.ndarray:
        """next obs ‖ reward components ‖ done: a transition graph's output layout."""
        return np.concatenate([self.next_obs, self.rewards, self.done[:, None]], 1)

    def latest(self, n: int) -> "Transitions":
        """The last ``n`` transitions (all of them where there are fewer)."""
        return dataclasses.replace(self, **{f.name: getattr(self, f.name)[-int(n):] for f in dataclasses.fields(self)})

    @classmethod
    def from_rows(cls, inputs: np.ndarray, targets: np.ndarray, n_obs: int) -> "Transitions":
        """The transitions whose :attr:`inputs` and :attr:`targets` are these (a transition model's training rows)."""
        inputs, targets = np.asarray(inputs), np.asarray(targets)
        return cls(obs=inputs[:, :n_obs], action=inputs[:, n_obs:], next_obs=targets[:, :n_obs],
                   rewards=targets[:, n_obs:-1], done=targets[:, -1])

    @classmethod
    def collect(cls, env, n: int, env_config: Mapping | None = None, seed: int = 0,
                progress: Progress | None = None) -> "Transitions":
        """``n`` transitions of a random policy in ``env`` (an env id, registered or gymnasium's, or a class), made
        as RLlib would make it. Reward components are ``info["reward_components"]`` where the env reports them,
        else the reward; a joint ``Discrete`` action is logged as its components, and an action the env repaired
        (``info["executed_action"]``, as the RDDL env reports under max-nondef-actions) as what ran."""
        if int(n) < 1:
            raise ValueError(f"Transitions.collect needs n >= 1 transitions, got {n!r}")
        name = env if isinstance(env, str) else getattr(env, "__name__", repr(env))
        env = make_env_as_rllib(env, env_config)
        if not isinstance(env.observation_space, gym.spaces.Box):
            env.close()
            raise ValueError(f"{name}: transitions are logged over a Box observation, and its space is "
                             f"{env.observation_space} (gymnasium.wrappers.FlattenObservation makes it one)")
        codec = getattr(env, "codec", None)
        rows = {f.name: [] for f in dataclasses.fields(cls)}
        try:
            env.action_space.seed(seed)
            obs, _ = env.reset(seed=seed)
            every = max(int(n) // 10, 1)
            while len(rows["obs"]) < n:
                action = env.action_space.sample()
                next_obs, reward, terminated, truncated, info = env.step(action)
                if isinstance(info, Mapping) and "executed_action" in info:  # the env repaired it (a constraint)
                    action = codec.encode(info["executed_action"]) if codec else info["executed_action"]
                for name, value in (("obs", obs), ("next_obs", next_obs), ("done", float(terminated)),
                                    ("action", codec.decode(action) if codec else flat_action(action)),
                                    ("rewards", cls.reward_components(reward, info))):
                    rows[name].append(np.asarray(value, dtype=np.float32).ravel() if name != "done" else value)
                obs = env.reset()[0] if terminated or truncated else next_obs
                if progress and len(rows["obs"]) % every == 0:
                    progress(f"collected {len(rows['obs']):,} / {int(n):,} transitions")
        finally:
            env.close()
        return cls(**{name: np.array(values) for name, values in rows.items()})

    @staticmethod
    def reward_components(reward, info) -> np.ndarray:
        """A step's reward components: ``info["reward_components"]`` where the env reports them, else the reward."""
        parts = info.get("reward_components") if isinstance(info, Mapping) else None
        return np.asarray(parts if parts is not None else [reward], dtype=np.float32).ravel()

    def save(self, path) -> None:
        np.savez_compressed(path, **{f.name: getattr(self, f.name) for f in dataclasses.fields(self)})

    @classmethod
    def load(cls, path) -> "Transitions":
        with np.load(path) as data:
            missing = [f.name for f in dataclasses.fields(cls) if f.name not in data]
            if missing:
                raise ValueError(f"{path}: not a Transitions file (no {missing})")
            return cls(**{f.name: data[f.name] for f in dataclasses.fields(cls)})


def flat_action(action) -> np.ndarray:
    """An action as one row of floats: a composite ``Tuple((MultiDiscrete, Box))`` one as its parts side by side,
    in the order of the env's action groups."""
    if isinstance(action, tuple):
        return np.concatenate([np.ravel(np.asarray(part, np.float32)) for part in action])
    return np.ravel(action)


def check_memory(steps: int, probe: "Transitions", what: str, copies: int = 4) -> None:
    """``--steps`` transitions, held about ``copies`` times over (the rows, their inputs and targets, the fit's
    tensors), must fit in the memory this machine has available: a ValueError naming ``what`` (the flag or key that
    asked for them) otherwise, before a transition is collected."""
    row = sum(getattr(probe, name).nbytes for name in ("obs", "action", "next_obs", "rewards", "done"))
    need = steps * row * copies
    free = available_memory()
    if need > free:
        raise ValueError(f"{what} {steps:,}: {steps:,} transitions of {row} bytes need about {need / 2**30:.1f} GiB "
                         f"to collect and fit, and this machine has {free / 2**30:.1f} GiB available; ask for at most "
                         f"{free // (row * copies):,}")
