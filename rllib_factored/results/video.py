"""``--video DIR``: an MP4 per evaluated episode through gymnasium's ``RecordVideo``, from the env's ``rgb_array`` render."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from rllib_factored.envs.access import make_env_as_rllib


def require_video() -> None:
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

    def make(self, env_id, env_config: dict):
        """``env_id`` made as RLlib would, rendering rgb_array, recorded."""
        return self.wrap(make_env_as_rllib(env_id, {**env_config, "render_mode": "rgb_array"}))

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
        return self.recorder.make(self.env_id, dict(env_config))
