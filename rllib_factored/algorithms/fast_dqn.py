"""FastDQN: RLlib's new-stack DQN with a flat-array transition replay that hands the learner a ready batch.

(On the old API stack FastDQN is RLlib's DQN as it is, with the replay buffer built without the crash of
ray-project/ray#60491.)

RLlib 2.60's DQN stores episodes, slices ``SingleAgentEpisode`` objects for every sampled transition and
rebuilds the train batch through learner connectors: most of an update's time. FastDQN keeps what DQN computes
- RLlib's env runners, learner, loss, double-Q, target network updates, epsilon schedule and RLModule, the
same sampling/updating ratio (``calculate_rr_weights``: ``training_intensity``, else one update of
``train_batch_size`` per ``rollout_fragment_length * num_envs`` sampled steps) and the same prioritized
replay rule (``alpha``, ``beta``, importance weights, new transitions at the maximum priority) - and stores
1-step transitions in numpy arrays instead.

When a round does k updates (``rollout_fragment_length=k`` with ``training_intensity=train_batch_size``: one
update per sampled step, as the paper's DQN runs), they go to the learner in one call as k consecutive
minibatches: the k minibatches are drawn from the replay together, their priorities are refreshed after the
k updates, and the target network is checked once per round (RLlib checks it after each of the k updates,
but with the same env-step count, so it can fire only once per round there too). With k = 1 the schedule
is RLlib's exactly.

    from rllib_factored.algorithms.fast_dqn import FastDQNConfig
    config = FastDQNConfig().environment(...).training(...)   # every DQNConfig setting; n_step must be 1
"""

from __future__ import annotations

import numpy as np
from ray.rllib.algorithms.dqn import DQN, DQNConfig
from ray.rllib.algorithms.dqn.dqn import calculate_rr_weights
from ray.rllib.core.columns import Columns
from ray.rllib.execution.rollout_ops import synchronous_parallel_sample
from ray.rllib.policy.sample_batch import DEFAULT_POLICY_ID, MultiAgentBatch, SampleBatch
from ray.rllib.utils.metrics import (
    ENV_RUNNER_RESULTS,
    ENV_RUNNER_SAMPLING_TIMER,
    LEARNER_RESULTS,
    LEARNER_UPDATE_TIMER,
    NUM_AGENT_STEPS_SAMPLED_LIFETIME,
    NUM_ENV_STEPS_SAMPLED_LIFETIME,
    REPLAY_BUFFER_ADD_DATA_TIMER,
    REPLAY_BUFFER_SAMPLE_TIMER,
    SYNCH_WORKER_WEIGHTS_TIMER,
    TD_ERROR_KEY,
    TIMERS,
)

from rllib_factored.algorithms.learners import FactoredDQNLearner
from rllib_factored.core import registry, upstream


class TransitionReplay:
    """A ring buffer of (obs, action, reward, next_obs, terminated) in numpy arrays, prioritized or uniform."""

    def __init__(self, capacity: int, prioritized: bool = True, alpha: float = 0.6, seed: int | None = None):
        self.capacity, self.prioritized, self.alpha = int(capacity), prioritized, float(alpha)
        self.rng = np.random.default_rng(seed)
        self.size = self.next = 0
        self.columns: dict[str, np.ndarray] | None = None
        self.priorities = np.zeros(self.capacity)
        self.max_priority = 1.0

    def __len__(self) -> int:
        return self.size

    def add_episodes(self, episodes) -> int:
        """Adds every transition of the sampled episode chunks; returns how many."""
        added = 0
        for episode in episodes:
            obs = np.asarray(episode.get_observations())
            if len(obs) < 2:
                continue
            n = len(obs) - 1
            terminated = np.zeros(n, bool)
            terminated[-1] = episode.is_terminated
            self._add({Columns.OBS: obs[:-1], Columns.NEXT_OBS: obs[1:],
                       Columns.ACTIONS: np.asarray(episode.get_actions()),
                       Columns.REWARDS: np.asarray(episode.get_rewards(), np.float32),
                       Columns.TERMINATEDS: terminated})
            added += n
        return added

    def _add(self, rows: dict[str, np.ndarray]) -> None:
        n = len(rows[Columns.OBS])
        if self.columns is None:
            self.columns = {k: np.zeros((self.capacity, *v.shape[1:]), v.dtype) for k, v in rows.items()}
        index = (self.next + np.arange(n)) % self.capacity
        for key, value in rows.items():
            self.columns[key][index] = value
        self.priorities[index] = self.max_priority ** self.alpha
        self.next = int((self.next + n) % self.capacity)
        self.size = min(self.size + n, self.capacity)

    def sample(self, n: int, beta: float) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """``n`` transitions with P(i) ~ p_i^alpha and weights (N P(i))^-beta / max, as RLlib's prioritized buffers."""
        if self.prioritized:
            p = self.priorities[:self.size]
            cumulative = np.cumsum(p)
            index = np.searchsorted(cumulative, self.rng.random(n) * cumulative[-1], side="right")
            index = np.minimum(index, self.size - 1)
            probs = p[index] / cumulative[-1]
            weights = (self.size * probs) ** -beta / (self.size * p.min() / cumulative[-1]) ** -beta
        else:
            index = self.rng.integers(0, self.size, n)
            weights = np.ones(n)
        batch = {key: column[index] for key, column in self.columns.items()}
        batch["weights"] = weights.astype(np.float32)
        batch["n_step"] = np.ones(n, np.float32)
        return index, batch

    def update_priorities(self, index: np.ndarray, td_errors: np.ndarray) -> None:
        if self.prioritized:
            priority = np.abs(td_errors) + 1e-6
            self.priorities[index] = priority ** self.alpha
            self.max_priority = max(self.max_priority, float(priority.max()))

    def get_state(self) -> dict:
        """The stored rows, their priorities and the sampling RNG: what a checkpoint needs to go on exactly."""
        n = self.size
        return {"columns": None if self.columns is None else {k: v[:n].copy() for k, v in self.columns.items()},
                "priorities": self.priorities[:n].copy(), "next": self.next, "max_priority": self.max_priority,
                "rng": self.rng.bit_generator.state, "capacity": self.capacity}

    def set_state(self, state: dict) -> None:
        if state["capacity"] != self.capacity:
            raise ValueError(f"the checkpoint's replay holds {state['capacity']:,} transitions, this config's "
                             f"replay_buffer_config capacity is {self.capacity:,}: restore with the same capacity")
        self.size, self.next, self.max_priority = len(state["priorities"]), state["next"], state["max_priority"]
        self.columns = None if state["columns"] is None else {
            k: np.concatenate([v, np.zeros((self.capacity - len(v), *v.shape[1:]), v.dtype)])
            for k, v in state["columns"].items()}
        self.priorities[:] = 0
        self.priorities[:self.size] = state["priorities"]
        self.rng.bit_generator.state = state["rng"]


class FastDQNConfig(DQNConfig):
    def __init__(self, algo_class=None):
        super().__init__(algo_class=algo_class or FastDQN)
        # A resumed run goes on with the replay it had; RLlib's new-stack DQN checkpoints none (its default False).
        self.store_buffer_in_checkpoints = True

    def get_default_learner_class(self):
        return FactoredDQNLearner  # RLlib's DQNTorchLearner's loss on any other module

    def validate(self) -> None:
        super().validate()
        if not self.enable_env_runner_and_connector_v2:  # RLlib's own old-stack DQN, see FastDQN below
            if self.model.get("custom_model") == registry.Q.catalog_name and (self.hiddens or self.dueling):
                raise ValueError(f"The {registry.Q.catalog_name} model is the whole Q-function; RLlib would add "
                                 f"layers on top: "
                                 "set config.training(hiddens=[], dueling=False)")
            return
        if self.n_step not in (1, (1, 1)):
            raise ValueError(f"FastDQN's replay stores 1-step transitions: n_step must be 1, got {self.n_step!r}")
        kind = self.replay_buffer_config.get("type")
        if kind not in ("PrioritizedEpisodeReplayBuffer", "EpisodeReplayBuffer"):
            raise ValueError(f"FastDQN replaces replay_buffer_config type {kind!r}: use "
                             f"'PrioritizedEpisodeReplayBuffer' (prioritized) or 'EpisodeReplayBuffer' (uniform)")
        if self.num_learners > 0:
            raise ValueError("FastDQN trains on the local learner: set num_learners=0")


class FastDQN(DQN):
    @classmethod
    def get_default_config(cls) -> FastDQNConfig:
        return FastDQNConfig()

    def _create_local_replay_buffer_if_necessary(self, config):
        if not config.enable_env_runner_and_connector_v2:
            return upstream.old_stack_replay_buffer(config)  # RLlib's own crashes: ray-project/ray#60491
        buffer = config.replay_buffer_config
        return TransitionReplay(capacity=buffer.get("capacity", 50000),
                                prioritized=buffer.get("type") == "PrioritizedEpisodeReplayBuffer",
                                alpha=buffer.get("alpha", 0.6), seed=config.seed)

    REPLAY_STATE = "fast_dqn_replay"

    def get_state(self, components=None, *, not_components=None, **kwargs):
        state = super().get_state(components, not_components=not_components, **kwargs)
        if (self.config.store_buffer_in_checkpoints and isinstance(self.local_replay_buffer, TransitionReplay)
                and self._check_component(self.REPLAY_STATE, components, not_components)):
            state[self.REPLAY_STATE] = self.local_replay_buffer.get_state()
        return state

    def set_state(self, state) -> None:
        super().set_state(state)
        if self.REPLAY_STATE in state and isinstance(self.local_replay_buffer, TransitionReplay):
            self.local_replay_buffer.set_state(state[self.REPLAY_STATE])

    def load_checkpoint(self, checkpoint_dir: str) -> None:
        super().load_checkpoint(checkpoint_dir)
        if self.config.enable_env_runner_and_connector_v2:
            upstream.reseed_after_restore(self)

    def training_step(self) -> None:
        if not self.config.enable_env_runner_and_connector_v2:
            return super().training_step()
        store_weight, sample_and_train_weight = calculate_rr_weights(self.config)
        for _ in range(store_weight):
            with self.metrics.log_time((TIMERS, ENV_RUNNER_SAMPLING_TIMER)):
                episodes, env_runner_results = synchronous_parallel_sample(
                    worker_set=self.env_runner_group, concat=True, sample_timeout_s=self.config.sample_timeout_s,
                    _uses_new_env_runners=True, _return_metrics=True)
            self.metrics.aggregate(env_runner_results, key=ENV_RUNNER_RESULTS)
            with self.metrics.log_time((TIMERS, REPLAY_BUFFER_ADD_DATA_TIMER)):
                self.local_replay_buffer.add_episodes(episodes)

        sampled = self.metrics.peek((ENV_RUNNER_RESULTS, NUM_ENV_STEPS_SAMPLED_LIFETIME), default=0)
        if sampled < self.config.num_steps_sampled_before_learning_starts or not len(self.local_replay_buffer):
            return
        timesteps = {NUM_ENV_STEPS_SAMPLED_LIFETIME: sampled,
                     NUM_AGENT_STEPS_SAMPLED_LIFETIME: self.metrics.peek(
                         (ENV_RUNNER_RESULTS, NUM_AGENT_STEPS_SAMPLED_LIFETIME), default={})}
        size = self.config.total_train_batch_size
        with self.metrics.log_time((TIMERS, REPLAY_BUFFER_SAMPLE_TIMER)):
            index, columns = self.local_replay_buffer.sample(
                size * sample_and_train_weight, beta=self.config.replay_buffer_config.get("beta", 0.4))
            batch = MultiAgentBatch({DEFAULT_POLICY_ID: SampleBatch(columns)}, env_steps=len(index))
        with self.metrics.log_time((TIMERS, LEARNER_UPDATE_TIMER)):
            # The round's updates in one learner call: consecutive minibatches of train_batch_size, in order.
            results = self.learner_group.update(batch=batch, timesteps=timesteps, minibatch_size=size, num_epochs=1,
                                                shuffle_batch_per_epoch=False)
            # RLlib logs the TD errors as an item series: a list of floats per minibatch, made an array at once
            td_errors = [np.asarray(r[DEFAULT_POLICY_ID].pop(TD_ERROR_KEY).peek(), np.float64) for r in results
                         if TD_ERROR_KEY in r.get(DEFAULT_POLICY_ID, {})]
            self.metrics.aggregate(results, key=LEARNER_RESULTS)
        if td_errors:
            self.local_replay_buffer.update_priorities(index, np.concatenate(td_errors, axis=None))
        with self.metrics.log_time((TIMERS, SYNCH_WORKER_WEIGHTS_TIMER)):
            upstream.sync_weights_from_learners(self, policies=[DEFAULT_POLICY_ID], inference_only=True)
