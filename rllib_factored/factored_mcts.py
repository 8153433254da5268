"""FactoredMCTS (paper §5, §8.1): UCT search with a learned Factored-NN environment model, as a Tune trainable.

Each iteration acts ``env_steps_per_iteration`` real steps (random for the first ``warmup_steps``, then UCT
with the model), storing the transitions, then fits the model with ``updates_per_iteration`` gradient steps on
minibatches of ``batch_size`` from the replay buffer. Every ``held_out_every``-th transition goes to a held-out
set instead, on which the model's loss is reported (Fig. 3, first row). ``dense: true`` is the ordinary NN.

    rllib train -f tuned_examples/mcts_cartpole.yaml          # run: FactoredMCTS
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from ray import tune

from rllib_factored.envs import make_env
from rllib_factored.envs.joint_action import JointActionCodec
from rllib_factored.transition_model import TransitionModel, transition_row
from rllib_factored.uct import search


@dataclass(frozen=True)
class MCTSConfig:
    env: str = "rllib_factored/MultiCartPole-v0"
    env_config: dict = field(default_factory=dict)
    rollouts: int = 50             # Table 1: "MCTS rollouts"
    gamma: float = 0.9
    ucb_constant: float = 6.4
    batch_size: int = 64
    lr: float = 0.0005
    horizon: int = 2
    warmup_steps: int = 100
    fcnet_hiddens: tuple = (100, 100)
    buffer_size: int = 1_000_000
    dense: bool = False
    mode: str = "masked"
    env_steps_per_iteration: int = 200     # not in the paper's tables
    updates_per_iteration: int = 200       # not in the paper's tables
    held_out_every: int = 10
    seed: int = 0

    @classmethod
    def from_dict(cls, config: dict) -> "MCTSConfig":
        fields = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(config) - fields)
        if unknown:
            raise ValueError(f"Unknown FactoredMCTS config key(s) {unknown}; the keys are {sorted(fields)}")
        values = dict(config)
        if "fcnet_hiddens" in values:
            values["fcnet_hiddens"] = tuple(values["fcnet_hiddens"])
        for key in ("rollouts", "horizon", "batch_size", "env_steps_per_iteration", "held_out_every"):
            if key in values and (not isinstance(values[key], int) or values[key] < 1):
                raise ValueError(f"FactoredMCTS config {key!r} must be a positive int, got {values[key]!r}")
        return cls(**values)


class FactoredMCTS(tune.Trainable):
    def setup(self, config: dict):
        self.cfg = MCTSConfig.from_dict(config)
        self.rng = np.random.default_rng(self.cfg.seed)
        torch.manual_seed(self.cfg.seed)
        self.env = make_env(self.cfg.env, self.cfg.env_config)
        space = self.env.action_space
        self.nvec = tuple(int(n) for n in space.nvec) if isinstance(space, gym.spaces.MultiDiscrete) else (
            (int(space.n),) if isinstance(space, gym.spaces.Discrete) else None)
        if self.nvec is None:
            raise ValueError(f"FactoredMCTS searches discrete actions; {self.cfg.env} has {space}")
        self.joint_actions = JointActionCodec(self.nvec).table().astype(np.float32)  # row j: joint action j
        graph = self.env.unwrapped.factored_graph("transition")
        self.n_obs = self.env.observation_space.shape[0]
        self.model = TransitionModel(graph.dense() if self.cfg.dense else graph, self.cfg.fcnet_hiddens, self.cfg.mode)
        self.optimizer = torch.optim.Adam(self.model.parameters(), lr=self.cfg.lr)
        width_in, width_out = graph.n_inputs, graph.n_outputs
        self.train_data = _Buffer(self.cfg.buffer_size, width_in, width_out)
        self.held_out = _Buffer(max(self.cfg.buffer_size // self.cfg.held_out_every, 1), width_in, width_out)
        self.steps = self.episodes = 0
        self.returns: list[float] = []
        self._episode_return = 0.0
        self.obs, _ = self.env.reset(seed=self.cfg.seed)

    # ------------------------------------------------------------------ acting and learning
    def step(self) -> dict:
        search_time, searched = 0.0, 0
        for _ in range(self.cfg.env_steps_per_iteration):
            if self.steps < self.cfg.warmup_steps:
                joint = int(self.rng.integers(len(self.joint_actions)))
            else:
                start = time.perf_counter()
                joint, _ = search(self.obs, self._model_step, self.joint_actions, self.cfg.rollouts,
                                  self.cfg.horizon, self.cfg.gamma, self.cfg.ucb_constant, self.rng)
                search_time, searched = search_time + time.perf_counter() - start, searched + 1
            self._act(joint)
        if len(self.train_data) >= self.cfg.batch_size:
            self._fit()
        recent = self.returns[-100:]
        return {
            "env_runners": {"episode_return_mean": float(np.mean(recent)) if recent else float("nan"),
                            "num_episodes": len(self.returns)},
            "num_env_steps_sampled_lifetime": self.steps,
            "model_loss_held_out": self._held_out_loss(),
            "search_time_per_step_s": search_time / searched if searched else float("nan"),
        }

    def _act(self, joint: int) -> None:
        components = self.joint_actions[joint]
        action = components.astype(np.int64) if len(self.nvec) > 1 else int(components[0])
        next_obs, reward, terminated, truncated, info = self.env.step(action)
        row_in, row_out = transition_row(self.obs, components, next_obs, info, terminated)
        buffer = self.held_out if self.steps % self.cfg.held_out_every == self.cfg.held_out_every - 1 else self.train_data
        buffer.add(row_in, row_out)
        self.steps += 1
        self._episode_return += reward
        if terminated or truncated:
            self.returns.append(self._episode_return)
            self._episode_return = 0.0
            self.obs, _ = self.env.reset()
        else:
            self.obs = next_obs

    def _fit(self) -> None:
        inputs, targets = self.train_data.arrays()
        self.model.set_normalisation(inputs, targets)
        x, y = torch.as_tensor(inputs), torch.as_tensor(targets)
        for _ in range(self.cfg.updates_per_iteration):
            batch = torch.as_tensor(self.rng.integers(0, len(x), self.cfg.batch_size))
            loss = self.model.loss(x[batch], y[batch])
            self.optimizer.zero_grad()
            loss.backward()
            self.optimizer.step()

    def _held_out_loss(self) -> float:
        if not len(self.held_out) or not len(self.train_data):
            return float("nan")
        inputs, targets = self.held_out.arrays()
        with torch.no_grad():
            return float(self.model.loss(torch.as_tensor(inputs), torch.as_tensor(targets)))

    def _model_step(self, obs: np.ndarray, actions: np.ndarray):
        next_obs, reward, done = self.model.predict(torch.as_tensor(np.concatenate([obs, actions], 1)))
        return next_obs.numpy(), reward.numpy(), done.numpy()

    # ------------------------------------------------------------------ checkpoints
    def save_checkpoint(self, checkpoint_dir: str):
        torch.save({"model": self.model.state_dict(), "optimizer": self.optimizer.state_dict(),
                    "train": self.train_data.state(), "held_out": self.held_out.state(),
                    "steps": self.steps, "returns": self.returns, "rng": self.rng.bit_generator.state},
                   Path(checkpoint_dir) / "factored_mcts.pt")

    def load_checkpoint(self, checkpoint_dir: str):
        state = torch.load(Path(checkpoint_dir) / "factored_mcts.pt", weights_only=False)
        self.model.load_state_dict(state["model"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.train_data.load(state["train"])
        self.held_out.load(state["held_out"])
        self.steps, self.returns = state["steps"], list(state["returns"])
        self.rng.bit_generator.state = state["rng"]
        self.obs, _ = self.env.reset()  # a restored trainer starts a fresh episode


class _Buffer:
    """Rows of (model input, model target) in a ring of numpy arrays."""

    def __init__(self, capacity: int, width_in: int, width_out: int):
        self.inputs = np.zeros((capacity, width_in), np.float32)
        self.targets = np.zeros((capacity, width_out), np.float32)
        self.size = self.next = 0

    def __len__(self):
        return self.size

    def add(self, row_in, row_out):
        self.inputs[self.next], self.targets[self.next] = row_in, row_out
        self.next = (self.next + 1) % len(self.inputs)
        self.size = min(self.size + 1, len(self.inputs))

    def arrays(self):
        return self.inputs[:self.size], self.targets[:self.size]

    def state(self):
        return {"inputs": self.inputs[:self.size].copy(), "targets": self.targets[:self.size].copy(),
                "next": self.next}

    def load(self, state):
        n = len(state["inputs"])
        self.inputs[:n], self.targets[:n] = state["inputs"], state["targets"]
        self.size, self.next = n, state["next"]
