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
"""

from __future__ import annotations

import json
import pickle
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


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


def find_checkpoint(path) -> Path:
    """The checkpoint folder ``path`` names: itself, or a trial folder's latest ``checkpoint_*``."""
    path = Path(path).expanduser()
    if not path.exists():
        raise ValueError(f"checkpoint {str(path)!r} does not exist")
    if _kind(path) is None and path.is_dir():
        found = sorted(p for p in path.glob("checkpoint_*") if _kind(p) is not None)
        if found:
            return found[-1]
    if _kind(path) is None:
        raise ValueError(f"{str(path)!r} is not a checkpoint rllib train wrote (no rllib_checkpoint.json, "
                         f"algorithm_state.pkl or factored_mcts.pt, nor a checkpoint_* folder in it)")
    return path


def _kind(path: Path) -> str | None:
    if (path / "factored_mcts.pt").is_file():
        return "mcts"
    if (path / "class_and_ctor_args.pkl").is_file():
        return "new-stack"
    if (path / "algorithm_state.pkl").is_file() or (path / "rllib_checkpoint.json").is_file():
        return "old-stack"
    return None


def evaluate(checkpoint, episodes: int = 10, explore: bool = False, env_config: dict | None = None,
             seed: int = 0, video: Path | None = None, progress=None) -> Episodes:
    """Runs ``episodes`` episodes of the checkpoint's policy, episode k from a reset seeded ``seed + k`` (Ray must
    be initialised for RLlib checkpoints); ``progress(line)`` hears of each episode as it ends."""
    if episodes < 1:
        raise ValueError(f"--episodes must be a positive int, got {episodes}")
    path = find_checkpoint(checkpoint)
    recorder = None
    if video is not None:
        _require_video()
        recorder = Recorder(Path(video), episodes)
    kind = _kind(path)
    if kind == "mcts":
        return _evaluate_mcts(path, episodes, env_config, seed, recorder, progress)
    return (_evaluate_new_stack if kind == "new-stack" else _evaluate_old_stack)(
        path, episodes, explore, env_config, seed, recorder, progress)


def _config_with(config, env_config: dict | None, seed: int, recorder: "Recorder | None"):
    """The training config, sampling here with one env (so that episodes are sequential and seeded), its
    env_config updated, its env recorded where asked."""
    from rllib_factored.model_config import with_env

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


def _evaluate_new_stack(path, episodes, explore, env_config, seed, recorder, progress) -> Episodes:
    from rllib_factored import upstream

    with open(path / "class_and_ctor_args.pkl", "rb") as f:
        saved = pickle.load(f)
    algorithm_class = saved["class"]
    (config_dict, *_), _ = saved["ctor_args_and_kwargs"]
    config = algorithm_class.get_default_config().update_from_dict(config_dict)
    config = _config_with(config, env_config, seed, recorder)
    try:
        algo = config.build_algo()
    except ValueError as e:  # the checkpoint's module does not fit the env as overridden
        raise ValueError(f"--env-config {json.dumps(env_config)}: {e}" if env_config else str(e)) from None
    try:
        algo.restore_from_path(path)
        out = Episodes()
        for k in range(episodes):  # episode k from a reset seeded seed + k, as on the other paths
            upstream.seed_next_reset(algo.env_runner, seed + k)
            (episode,) = algo.env_runner.sample(num_episodes=1, explore=explore)
            out.add(episode.get_rewards(), episode.get_infos()[1:], progress)
        return out
    finally:
        algo.stop()  # closes the env, and with it the last video


def _evaluate_old_stack(path, episodes, explore, env_config, seed, recorder, progress) -> Episodes:
    from ray.rllib.algorithms.algorithm import Algorithm

    algo = Algorithm.from_checkpoint(str(path))
    try:
        config = algo.config
        env = _make(config.env, {**(config.env_config or {}), **(env_config or {})}, recorder)
        return _play(env, lambda obs: algo.compute_single_action(obs, explore=explore), episodes, seed, progress)
    finally:
        algo.stop()


def _evaluate_mcts(path, episodes, env_config, seed, recorder, progress) -> Episodes:
    from rllib_factored.factored_mcts import FactoredMCTS

    params = path.parent / "params.json"
    if not params.is_file():
        raise ValueError(f"{str(path)!r}: a FactoredMCTS checkpoint is read with its trial's params.json, which "
                         f"is not beside it")
    config = json.loads(params.read_text())
    config["env_config"] = {**config.get("env_config", {}), **(env_config or {})}
    trainer = FactoredMCTS(config={**config, "seed": seed})
    try:
        trainer.restore(str(path))
        env = _make(trainer.cfg.env, trainer.cfg.env_config, recorder)
        return _play(env, lambda obs: trainer.env_action(trainer.plan(obs)), episodes, seed, progress)
    finally:
        trainer.stop()


def _play(env, act, episodes: int, seed: int, progress=None) -> Episodes:
    """``episodes`` episodes of ``env`` (reset with seeds ``seed``, ``seed + 1``, ...), ``act(obs)`` acting; closes it."""
    out = Episodes()
    try:
        for k in range(episodes):
            obs, _ = env.reset(seed=seed + k)
            rewards, infos, done = [], [], False
            while not done:
                obs, reward, terminated, truncated, info = env.step(act(obs))
                rewards.append(reward), infos.append(info)
                done = terminated or truncated
            out.add(rewards, infos, progress)
    finally:
        env.close()
    return out


def _make(env_id, env_config: dict, recorder: "Recorder | None" = None):
    from rllib_factored.model_config import make_env_as_rllib

    if recorder is None:
        return make_env_as_rllib(env_id, env_config)
    return recorder.wrap(make_env_as_rllib(env_id, {**env_config, "render_mode": "rgb_array"}))


def _require_video() -> None:
    try:
        import moviepy  # noqa: F401  (gymnasium's RecordVideo writes MP4s with it)
    except ImportError:
        raise ValueError("--video needs moviepy: pip install 'rllib-factored[video]'") from None


@dataclass
class Recorder:
    """Records the first ``episodes`` episodes of an env into ``folder``, one MP4 each (RecordVideo)."""

    folder: Path
    episodes: int

    def wrap(self, env):
        from gymnasium.wrappers import RecordVideo

        if env.render_mode != "rgb_array":
            raise ValueError(f"--video: the env {env.spec.id if env.spec else type(env.unwrapped).__name__} does "
                             f"not render rgb_array frames")
        self.folder.mkdir(parents=True, exist_ok=True)
        episodes = self.episodes  # not the episode the env runner starts after the last one asked for
        return RecordVideo(env, str(self.folder), episode_trigger=lambda k: k < episodes, disable_logger=True)

    def registered(self, env_id) -> str:
        """A Tune env name whose creator makes ``env_id`` rendering and recorded (for RLlib's env runner)."""
        from ray.tune.registry import register_env

        name = f"rllib_factored/recorded/{env_id}"
        register_env(name, _RecordedEnv(env_id, self))
        return name


class _RecordedEnv:
    """A picklable env creator: ``env_id`` made as RLlib would, rendering rgb_array, recorded."""

    def __init__(self, env_id, recorder: Recorder):
        self.env_id, self.recorder = env_id, recorder

    def __call__(self, env_config):
        return _make(self.env_id, dict(env_config), self.recorder)
