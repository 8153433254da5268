"""``rllib evaluate CHECKPOINT``: what a trained policy does, in episodes, with no training.

    rllib evaluate CHECKPOINT [--episodes N] [--greedy | --explore] [--env-config JSON] [--seed S]
                   [--video DIR] [--address ADDR]

CHECKPOINT is what ``rllib train`` wrote: a trial's ``checkpoint_*`` folder, or the trial folder (its latest
checkpoint is taken). PPO and DQN/FastDQN checkpoints of RLlib's new API stack are restored whole (the module, and
the env-to-module connectors' state, such as MeanStdFilter's statistics) into the same algorithm sampling on
this process with one env; old-stack checkpoints act through ``Algorithm.compute_single_action``;
FactoredMCTS checkpoints search with their learned model. ``--greedy`` (the default) takes the policy's
deterministic action (PPO: the distribution's mode; DQN: argmax Q; MCTS: the search's choice), ``--explore``
samples as in training. It prints the mean ± std over episodes of the return and the episode length, and, where
the env reports ``info["reward_components"]``, each component's return. ``--video DIR`` writes an MP4 per
episode through gymnasium's ``RecordVideo``, from the env's ``rgb_array`` render (the PyBullet robots' camera,
Multi-CartPole's cartpoles side by side by CartPole's own renderer, BitFlip's bits, Taxi's map); it needs
``pip install 'rllib-factored[video]'`` (moviepy, and pygame for CartPole's and Taxi's drawing).

:func:`transitions` plays the same episodes for their transitions: what ``rllib graph discover --policy
CHECKPOINT`` learns a graph from.
"""

from __future__ import annotations

import contextlib
import functools
import itertools
import json
import pickle
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rllib_factored.algorithms.factored_mcts import FactoredMCTS
from rllib_factored.core import upstream
from rllib_factored.core.schema import positive_int
from rllib_factored.envs.access import make_env_as_rllib, with_env
from rllib_factored.models.transitions import Transitions
from rllib_factored.results.checkpoints import check_module_weights, checkpoint_kind, find_checkpoint, read_pickle
from rllib_factored.results.video import Recorder, require_video


@dataclass
class Episodes:
    """The evaluated episodes' returns, lengths and per-component returns (one row per episode)."""

    returns: list[float] = field(default_factory=list)
    lengths: list[int] = field(default_factory=list)
    components: list[np.ndarray] = field(default_factory=list)

    def add(self, rewards, infos, progress=None) -> None:
        self.returns.append(float(np.sum(rewards)))
        self.lengths.append(len(rewards))
        if progress is not None:
            progress(f"episode {len(self.returns)}: return {self.returns[-1]:.3f}, length {self.lengths[-1]}")
        parts = [np.asarray(i["reward_components"], float) for i in infos if isinstance(i, dict)
                 and "reward_components" in i]
        if parts:
            self.components.append(np.sum(parts, axis=0))

    def summary(self) -> str:
        r, n = np.asarray(self.returns), np.asarray(self.lengths)
        lines = [f"{len(r)} episodes: return {r.mean():.3f} ± {r.std():.3f} (min {r.min():.3f}, max {r.max():.3f}), "
                 f"length {n.mean():.1f} ± {n.std():.1f}"]
        if self.components and len(self.components) == len(r):
            parts = np.stack(self.components)
            lines.append("reward components (return each, mean ± std over episodes):")
            lines += [f"  {k:>3}: {m:9.3f} ± {s:.3f}" for k, (m, s) in enumerate(zip(parts.mean(0), parts.std(0)))]
        return "\n".join(lines)


def evaluate(checkpoint, episodes: int = 10, explore: bool = False, env_config: dict | None = None,
             seed: int = 0, video: Path | None = None, progress=None) -> Episodes:
    """Runs ``episodes`` episodes of the checkpoint's policy, episode k from a reset seeded ``seed + k`` (Ray must
    be initialised for RLlib checkpoints); ``progress(line)`` hears of each episode as it ends."""
    positive_int("--episodes", episodes)
    path = find_checkpoint(checkpoint)
    recorder = None
    if video is not None:
        require_video()
        recorder = Recorder(Path(video), episodes)
    out = Episodes()
    with contextlib.closing(played(path, explore, env_config, seed, recorder)) as source:
        for episode in itertools.islice(source, episodes):
            out.add(episode.rewards, episode.infos, progress)
    return out


def transitions(checkpoint, n: int, explore: bool = True, env_config: dict | None = None, seed: int = 0,
                progress=None):
    """``n`` transitions of the checkpoint's policy (exploring, as in training, unless ``explore`` is False), from
    whole episodes seeded as :func:`evaluate`'s, the last one cut at n: what ``rllib graph discover --policy
    CHECKPOINT`` fits on, where a random policy rarely reaches what the graph is about (BitFlip's goal). A new-stack
    checkpoint's observations are its episodes' (an env-to-module connector that rewrites them, such as RLlib's
    MeanStdFilter, leaves them normalised: the same graph, each entry rescaled)."""
    if int(n) < 1:
        raise ValueError(f"transitions: n must be >= 1, got {n!r}")
    rows = {name: [] for name in ("obs", "action", "next_obs", "rewards", "done")}
    with contextlib.closing(played(find_checkpoint(checkpoint), explore, env_config, seed, None)) as source:
        for episode in source:
            obs, steps = np.asarray(episode.obs, np.float32), len(episode.actions)
            rows["obs"].append(obs[:-1]), rows["next_obs"].append(obs[1:])
            rows["action"].append(np.stack(episode.actions).reshape(steps, -1))
            rows["rewards"].append(np.stack([Transitions.reward_components(r, i)
                                             for r, i in zip(episode.rewards, episode.infos)]))
            rows["done"].append(np.arange(steps) == steps - 1 if episode.terminated else np.zeros(steps, bool))
            have, before = sum(map(len, rows["obs"])), sum(map(len, rows["obs"][:-1]))
            if progress and (have >= n or have * 10 // n > before * 10 // n):  # at each tenth of the way
                progress(f"collected {min(have, int(n)):,} / {int(n):,} transitions ({len(rows['obs'])} episodes)")
            if have >= n:
                break
    return Transitions(**{name: np.concatenate(parts)[:int(n)] for name, parts in rows.items()})


@dataclass
class Played:
    """One episode of a checkpoint's policy: ``obs`` (T + 1), the env's ``actions`` as their components (a joint
    action decoded), ``rewards`` and ``infos`` (T: each step's), whether it ended ``terminated``."""

    obs: list
    actions: list
    rewards: list
    infos: list
    terminated: bool


def played(path: Path, explore: bool, env_config: dict | None, seed: int, recorder: "Recorder | None"):
    """Episodes of the checkpoint's policy, one after the other, episode k from a reset seeded ``seed + k``, for
    as long as they are asked for; closing the generator stops the algorithm."""
    kind = checkpoint_kind(path)
    if kind == "mcts":
        return _played_mcts(path, env_config, seed, recorder)
    return (_played_new_stack if kind == "new-stack" else _played_old_stack)(path, explore, env_config, seed,
                                                                              recorder)


def _config_with(config, env_config: dict | None, seed: int, recorder: "Recorder | None"):
    """The training config, sampling here with one env (so that episodes are sequential and seeded), its
    env_config updated, its env recorded where asked."""
    merged = {**(config.env_config or {}), **(env_config or {})}
    try:
        with_env(config.env, merged, lambda env: None)  # the env must accept the overrides: a named error
    except ValueError as e:
        raise ValueError(f"--env-config {json.dumps(env_config)}: {e}") from None
    config = config.copy(copy_frozen=False)
    config.environment(env=recorder.registered(config.env) if recorder else config.env, env_config=merged)
    config.env_runners(num_env_runners=0, num_envs_per_env_runner=1)
    config.evaluation(evaluation_interval=None)
    config.debugging(seed=seed)
    return config


def _decoder(env_id, env_config: dict):
    """The env's action as its components: a joint action decoded by the env's codec, any other flattened (the
    env is made for its codec at the first action, so that evaluating makes none)."""
    @functools.cache
    def decode():
        codec = with_env(env_id, env_config, lambda env: getattr(env, "codec", None))
        return codec.decode if codec is not None else np.ravel

    return lambda action: decode()(action)


def _played_new_stack(path, explore, env_config, seed, recorder):
    check_module_weights(path)
    saved = read_pickle(path / "class_and_ctor_args.pkl")
    algorithm_class = saved["class"]
    (config_dict, *_), _ = saved["ctor_args_and_kwargs"]
    config = algorithm_class.get_default_config().update_from_dict(config_dict)
    decode = _decoder(config.env, {**(config.env_config or {}), **(env_config or {})})
    config = _config_with(config, env_config, seed, recorder)
    try:
        algo = config.build_algo()
    except ValueError as e:  # the checkpoint's module does not fit the env as overridden
        raise ValueError(f"--env-config {json.dumps(env_config)}: {e}" if env_config else str(e)) from None
    try:
        try:
            algo.restore_from_path(path)
        except (pickle.UnpicklingError, EOFError, OSError, KeyError, RuntimeError) as e:
            raise ValueError(f"checkpoint {str(path)!r} cannot be restored, a file in it is cut short or broken "
                             f"({type(e).__name__}: {str(e).strip().splitlines()[0] if str(e).strip() else ''})") \
                from None
        for k in itertools.count():  # episode k from a reset seeded seed + k, as on the other paths
            upstream.seed_next_reset(algo.env_runner, seed + k)
            (episode,) = algo.env_runner.sample(num_episodes=1, explore=explore)
            yield Played(episode.get_observations(), [decode(a) for a in episode.get_actions()],
                         episode.get_rewards(), episode.get_infos()[1:], episode.is_terminated)
    finally:
        algo.stop()  # closes the env, and with it the last video


def _played_old_stack(path, explore, env_config, seed, recorder):
    from ray.rllib.algorithms.algorithm import Algorithm

    algo = Algorithm.from_checkpoint(str(path))
    try:
        config = algo.config
        env_config = {**(config.env_config or {}), **(env_config or {})}
        env = _make(config.env, env_config, recorder)
        yield from _play(env, lambda obs: algo.compute_single_action(obs, explore=explore), seed,
                         _decoder(config.env, env_config))
    finally:
        algo.stop()


def _played_mcts(path, env_config, seed, recorder):
    params = path.parent / "params.json"
    if not params.is_file():
        raise ValueError(f"{str(path)!r}: a FactoredMCTS checkpoint is read with its trial's params.json, which "
                         f"is not beside it")
    config = json.loads(params.read_text())
    config["env_config"] = {**config.get("env_config", {}), **(env_config or {})}
    trainer = FactoredMCTS(config={**config, "seed": seed})
    try:
        trainer.load_checkpoint(str(path), episode=False)  # the weights, not the running episode (a pickle)
        env = _make(trainer.cfg.env, trainer.cfg.env_config, recorder)
        yield from _play(env, lambda obs: trainer.env_action(trainer.plan(obs)), seed,
                         _decoder(trainer.cfg.env, trainer.cfg.env_config))
    finally:
        trainer.stop()


def _play(env, act, seed: int, decode):
    """Episodes of ``env`` (reset with seeds ``seed``, ``seed + 1``, ...), ``act(obs)`` acting; closes it."""
    try:
        for k in itertools.count():
            obs, _ = env.reset(seed=seed + k)
            episode, done = Played([obs], [], [], [], False), False
            while not done:
                action = act(obs)
                obs, reward, terminated, truncated, info = env.step(action)
                episode.obs.append(obs), episode.actions.append(decode(action))
                episode.rewards.append(reward), episode.infos.append(info)
                done = terminated or truncated
            episode.terminated = bool(terminated)
            yield episode
    finally:
        env.close()


def _make(env_id, env_config: dict, recorder: "Recorder | None" = None):
    return make_env_as_rllib(env_id, env_config) if recorder is None else recorder.make(env_id, env_config)


