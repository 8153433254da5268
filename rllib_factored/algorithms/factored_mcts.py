"""FactoredMCTS (paper §5, §8.1): UCT search with a learned Factored-NN environment model, as a Tune trainable.

Each iteration acts ``env_steps_per_iteration`` real steps (random for the first ``warmup_steps``, then UCT
with the model), storing the transitions, then fits the model with ``updates_per_iteration`` gradient steps on
minibatches of ``batch_size`` from the replay buffer. Every ``held_out_every``-th transition goes to a held-out
set instead, on which the model's loss is reported (Fig. 3, first row), in units fixed by the warmup
transitions' target scale so that it compares across iterations and trials. ``dense: true`` is the ordinary
NN; ``graph`` takes a transition graph other than the env's (one discovered from data, say), or ``discover``:
the random warmup then lasts ``discover.steps`` (where longer than ``warmup_steps``), the graph is discovered from
its transitions (rllib_factored.discovery.discover_in_run; nothing else is collected) and the model is built with it; the
graph is written to the trial folder and carried in every checkpoint. ``model: simulator`` searches with the env's own
dynamics instead (its ``simulate``, as the RDDL domains' simulator gives it): no warmup and no learning, the
ceiling of a learned model under the same search settings.

    rllib train -f tuned_examples/mcts_cartpole.yaml          # run: FactoredMCTS
"""

from __future__ import annotations

import pickle
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from ray import tune

from rllib_factored.algorithms.uct import SearchModel, search, search_drawn, simulator
from rllib_factored.core import schema
from rllib_factored.discovery.discover_in_run import discover_from, most_graph, report, save_discovery, saved_discovery
from rllib_factored.discovery.graph_check_in_run import check_metrics
from rllib_factored.envs import make_env
from rllib_factored.envs.access import made_env_graph
from rllib_factored.envs.joint_action import JointActionCodec
from rllib_factored.graphs.graph import FactoredGraph
from rllib_factored.graphs.graph_source import is_discover, resolve_graph
from rllib_factored.models.model_config import DiscoverSettings, GraphCheckSettings, NetworkKeys
from rllib_factored.models.transition_model import TransitionModel, transition_row
from rllib_factored.models.transitions import Transitions

#: The most children of a search node (joint actions): past it a search step no longer fits in memory or time, as
#: the root's expansion and every visited node's statistics are arrays over all joint actions
#: (benchmarks/RESULTS-mcts-search.md measures a step at this size).
MAX_CHILDREN = 2 ** 16


def _optional_graph(name: str, value):
    """A transition graph (a dict, or a file ``rllib graph discover`` wrote), ``discover``, or None for the env's
    own."""
    return value if value is None or is_discover(value) else resolve_graph(value, "transition", name)


@dataclass(frozen=True)
class MCTSConfig(NetworkKeys):
    """FactoredMCTS's keys (Tables 1 and 2 name most of them), checked by :func:`rllib_factored.core.schema.read`; the
    network's are a module's own (:class:`~rllib_factored.models.model_config.NetworkKeys`)."""

    RENAMED = {"horizon": ("search_depth", "the depth of a UCT rollout; the episode limit is env_config "
                                           "max_episode_steps")}

    env: str = schema.key("rllib_factored/MultiCartPole-v0", schema.text, "the env id (a discrete action)")
    env_config: dict = schema.key(None, schema.mapping, "the env's config", factory=dict)
    graph: Any = schema.key(None, _optional_graph, "the transition graph, as a dict or a graph file "
                            "(default: the env's `transition` kind), e.g. one that `rllib graph discover` wrote; "
                            "`discover`: found from the warmup's transitions")
    model: str = schema.key("learned", schema.one_of("learned", "simulator"), "the search's model: `learned`, the "
                            "Factored NN (or with `dense: true` the ordinary NN) fit to the real steps; `simulator`, "
                            "the true model: the env's own `simulate` (RDDL domains, Multi-CartPole), with no warmup and no learning")
    draw_each_visit: bool = schema.key(False, schema.boolean, "with `model: simulator`, each visit draws its action's "
                                       "outcome and leaf value anew (open-loop UCT), instead of keeping each child's "
                                       "first draw for every later visit")
    rollouts: int = schema.key(50, schema.positive_int, "UCT rollouts per real step (Table 1: \"MCTS rollouts\")")
    search_depth: int = schema.key(2, schema.positive_int, "the depth of a rollout (the tables' \"horizon\")")
    leaf_steps: int = schema.key(0, schema.non_negative_int, "uniformly random joint actions the model steps from "
                                 "each leaf, their discounted rewards the leaf's value (0: no value past the leaf)")
    gamma: float = schema.key(0.9, schema.discount, "the search's discount")
    ucb_constant: float = schema.key(6.4, schema.positive_number, "UCB1's exploration constant")
    batch_size: int = schema.key(64, schema.positive_int, "the model's minibatch")
    lr: float = schema.key(0.0005, schema.positive_number, "the model's Adam step size")
    warmup_steps: int = schema.key(100, schema.non_negative_int, "random actions before the search starts; "
                                   "the held-out loss is in units frozen from these")
    fcnet_hiddens: tuple = schema.key((100, 100), schema.sizes, "the model's hidden sizes (Table 1's)")
    buffer_size: int = schema.key(1_000_000, schema.positive_int, "the replay's capacity")
    env_steps_per_iteration: int = schema.key(200, schema.positive_int, "real steps per iteration (not in the "
                                              "paper's tables)")
    updates_per_iteration: int = schema.key(200, schema.non_negative_int, "model updates per iteration (not in "
                                            "the paper's tables)")
    held_out_every: int = schema.key(10, schema.positive_int, "every n-th transition goes to the held-out set")
    metrics_num_episodes_for_smoothing: int = schema.key(100, schema.positive_int, "the last this many episodes "
                                                         "make `episode_return_mean`, as RLlib's key of that name")
    seed: int = schema.key(0, schema.non_negative_int, "seeds the env, the search and torch")

    #: the keys that shape or feed a learned model, which ``model: simulator`` has none of
    LEARNED_ONLY = ("graph", "discover", "dense", "graph_check_interval", "graph_check")

    @classmethod
    def from_dict(cls, config: dict) -> "MCTSConfig":
        cfg = schema.read(cls, config, "FactoredMCTS config")
        if cfg.model == "simulator":
            given = [k for k in cls.LEARNED_ONLY if k in config and config[k] not in (None, False, 0)]
            if given:
                raise ValueError(f"FactoredMCTS config {given[0]!r} shapes a learned model, and 'model' is "
                                 f"simulator (the env's own dynamics): leave {given[0]!r} out, or use model: learned")
        if cfg.draw_each_visit and cfg.model != "simulator":
            raise ValueError("FactoredMCTS config 'draw_each_visit' draws a simulator's outcomes anew, and 'model' is "
                             "learned (a prediction, the same at every visit): leave it out, or use model: simulator")
        if cfg.discover is not None and not is_discover(cfg.graph):
            raise ValueError("FactoredMCTS config 'discover' says how graph: discover finds the graph, and 'graph' "
                             f"is {cfg.graph!r}: give graph: discover, or leave 'discover' out")
        return cfg

    @property
    def discovers(self) -> DiscoverSettings | None:
        """How the graph is found (``graph: discover``), else None."""
        return (self.discover or DiscoverSettings.read(None)) if is_discover(self.graph) else None

    @property
    def warmup(self) -> int:
        """Random steps before the search: ``warmup_steps``, or the discovery's where it is longer; none for the
        true model."""
        if self.model == "simulator":
            return 0
        return max(self.warmup_steps, self.discovers.steps) if self.discovers else self.warmup_steps


class FactoredMCTS(tune.Trainable):
    #: What every iteration reports (besides Tune's own keys): the stop keys a tuned example may use.
    RESULT_KEYS = ("env_runners/episode_return_mean", "env_runners/num_episodes", "num_env_steps_sampled_lifetime",
                   "model_loss_held_out", "search_time_per_step_s")

    @staticmethod
    def env_and_graph(cfg: MCTSConfig):
        """(env, joint-action codec, transition graph) for a config, or a ValueError saying why they do not fit."""
        env = make_env(cfg.env, cfg.env_config)
        space = env.action_space
        nvec = tuple(int(n) for n in space.nvec) if isinstance(space, gym.spaces.MultiDiscrete) else (
            (int(space.n),) if isinstance(space, gym.spaces.Discrete) else None)
        if nvec is None:
            env.close()
            raise ValueError(f"FactoredMCTS searches discrete actions; {cfg.env} has {space}")
        codec = JointActionCodec(nvec, getattr(env.unwrapped, "action_constraint", None))  # valid children only
        if cfg.model == "simulator" and not callable(getattr(env.unwrapped, "simulate", None)):
            env.close()
            raise ValueError(f"FactoredMCTS config 'model' is simulator, and {cfg.env} has no simulate(obs, "
                             f"actions) (its own dynamics as a batched model): use model: learned")
        if codec.size > MAX_CHILDREN:
            env.close()
            raise ValueError(f"FactoredMCTS expands every joint action of a node: {cfg.env} has {codec.size:,} "
                             f"({' x '.join(map(str, nvec))}), over the {MAX_CHILDREN:,} a search can "
                             f"enumerate. Use factored DQN or PPO, whose cost grows with the components' sizes")
        graph = (most_graph(cfg.env, cfg.env_config) if cfg.discovers else  # discover: the most it can find
                 resolve_graph(cfg.graph, "transition", "FactoredMCTS config 'graph'",
                               lambda kind: made_env_graph(env, kind, cfg.env), cfg.env))  # as PPO's and DQN's
        graph.check_sizes(env.observation_space.shape[0] + len(nvec), graph.n_outputs,
                          f"for {cfg.env}'s obs and action")
        lacking = graph.without_identity()
        if cfg.graph is not None and not cfg.discovers and not cfg.dense and lacking:
            warnings.warn(f"FactoredMCTS: the graph has no identity edge next_g <- g for {lacking}: the model learns "
                          f"their next values from their other parents alone, as values, not changes. Where a next "
                          f"value depends on the current one, add the edge (`rllib graph check` names it)")
        return env, codec, graph

    @classmethod
    def check_config(cls, cfg: MCTSConfig) -> None:
        """What ``rllib train`` checks on the driver before Ray starts: the env, its actions and the graph fit."""
        cls.env_and_graph(cfg)[0].close()

    def setup(self, config: dict):
        self.cfg = MCTSConfig.from_dict(config)
        self.rng = np.random.default_rng(self.cfg.seed)
        torch.manual_seed(self.cfg.seed)
        self.env, codec, graph = self.env_and_graph(self.cfg)
        self.nvec = codec.nvec
        self._discrete_action = isinstance(self.env.action_space, gym.spaces.Discrete)  # else MultiDiscrete
        self.joint_actions = codec.table().astype(np.float32)  # row j: joint action j
        self.n_obs = self.env.observation_space.shape[0]
        self._children = torch.as_tensor(self.joint_actions)
        self.learns = self.cfg.model == "learned"
        # the simulator is looked up at each call: a restored episode brings its own env; the ordinary NN, one
        # dense network, costs per call, not per row (uct.SearchModel.per_call)
        self.search_model = (SearchModel(expand=self.expand, step=self.predict, per_call=self.cfg.dense)
                             if self.learns else
                             simulator(lambda obs, actions: self.env.unwrapped.simulate(obs, actions), codec.table()))
        self.model = self.found = None  # with graph: discover, built once the warmup's transitions give the graph
        self._discovery_report = {}
        if self.learns and not self.cfg.discovers:
            self._build(graph)
        width_in, width_out = graph.n_inputs, graph.single_termination().n_outputs  # a transition's, one done
        self.train_data = _Buffer(self.cfg.buffer_size, width_in, width_out)
        self.held_out = _Buffer(max(self.cfg.buffer_size // self.cfg.held_out_every, 1), width_in, width_out)
        self.steps = 0
        self.loss_scale = None  # the held-out loss's units: the target scale of the warmup transitions, frozen
        self._warmup_rows = None
        self.returns: list[float] = []
        self._episode_return = 0.0
        self.obs, _ = self.env.reset(seed=self.cfg.seed)

    def _build(self, graph) -> None:
        """The model, its expansion plan and its optimizer, for transition graph ``graph``."""
        self.graph = graph.dense() if self.cfg.dense else graph  # the model's
        self.model = TransitionModel(self.graph, self.cfg.fcnet_hiddens, self.cfg.mode)
        self._expansion = self.model.expansion(self._children)  # which rows each block runs on, once
        self.optimizer = torch.optim.Adam(self.model.parameters(), lr=self.cfg.lr)

    def _discover(self) -> None:
        """The graph from the warmup's transitions (both buffers), or from the trial folder where an earlier start
        of this trial found it; then the model."""
        start = time.perf_counter()
        storage = getattr(self, "_storage", None)  # Tune's
        found = saved_discovery(storage)
        fresh = found is None
        if fresh:
            rows = [np.concatenate(parts) for parts in zip(self.train_data.arrays(), self.held_out.arrays())]
            data = Transitions.from_rows(*rows, self.n_obs)
            found = discover_from(data, self.cfg.env, self.cfg.env_config, self.cfg.discovers, self.cfg.seed)
            save_discovery(storage, found)
        self.found = found.graph
        self._build(self.found)
        self._discovery_report = report(found, self.steps, time.perf_counter() - start if fresh else 0.0)

    # ------------------------------------------------------------------ acting and learning
    def step(self) -> dict:
        search_time, searched = 0.0, 0
        for _ in range(self.cfg.env_steps_per_iteration):
            if self.steps < self.cfg.warmup:
                joint = int(self.rng.integers(len(self.joint_actions)))
            else:
                start = time.perf_counter()
                joint = self.plan(self.obs)
                search_time, searched = search_time + time.perf_counter() - start, searched + 1
            self._act(joint)
            if self.learns and self.model is None and self.steps >= self.cfg.warmup:  # discover, warmup over
                self._discover()
        if self.model is not None and len(self.train_data) >= self.cfg.batch_size:
            self._fit()
        recent = self.returns[-self.cfg.metrics_num_episodes_for_smoothing:]
        report_once, self._discovery_report = self._discovery_report, {}
        every = self.cfg.graph_check_interval
        if every and self.model is not None and (self.iteration + 1) % every == 0:
            report_once.update(self._graph_check())
        return {**report_once,
            "env_runners": {"episode_return_mean": float(np.mean(recent)) if recent else float("nan"),
                            "num_episodes": len(self.returns)},
            "num_env_steps_sampled_lifetime": self.steps,
            "model_loss_held_out": self._held_out_loss(),
            "search_time_per_step_s": search_time / searched if searched else float("nan"),
        }

    def _graph_check(self) -> dict:
        """The model's graph against the buffer's latest transitions (rllib_factored.discovery.graph_check_in_run)."""
        settings = self.cfg.graph_check or GraphCheckSettings.read(None)
        data = Transitions.from_rows(*(a[-settings.transitions:] for a in self.train_data.arrays()), self.n_obs)
        return check_metrics(self.graph, data, None, settings, self.cfg.seed)

    def plan(self, obs: np.ndarray) -> int:
        """The joint action the search picks at ``obs`` with its model."""
        searching = search_drawn if self.cfg.draw_each_visit else search
        joint, _ = searching(obs, self.search_model, len(self.joint_actions), self.cfg.rollouts, self.cfg.search_depth,
                             self.cfg.gamma, self.cfg.ucb_constant, self.rng, self.cfg.leaf_steps)
        return joint

    def env_action(self, joint: int):
        """Joint action ``joint`` as the env takes it: its components (a MultiDiscrete action, of one component
        too: an RDDL domain with one action fluent), or one int for a Discrete action."""
        components = self.joint_actions[joint]
        return int(components[0]) if self._discrete_action else components.astype(np.int64)

    def _act(self, joint: int) -> None:
        components = self.joint_actions[joint]
        next_obs, reward, terminated, truncated, info = self.env.step(self.env_action(joint))
        row_in, row_out = transition_row(self.obs, components, next_obs, info, terminated)
        buffer = self.held_out if self.steps % self.cfg.held_out_every == self.cfg.held_out_every - 1 else self.train_data
        buffer.add(row_in, row_out)
        self.steps += 1
        if self.steps == self.cfg.warmup:
            self._warmup_rows = len(self.train_data)
        self._episode_return += reward
        if terminated or truncated:
            self.returns.append(self._episode_return)
            self._episode_return = 0.0
            self.obs, _ = self.env.reset()
        else:
            self.obs = next_obs

    def _fit(self) -> None:
        inputs, targets = self.train_data.arrays()
        if self.loss_scale is None:  # so that losses compare across iterations and trials
            warm = self._warmup_rows if self._warmup_rows is not None else len(inputs)
            self.loss_scale = self.model.target_scale(inputs[:max(warm, 2)], targets[:max(warm, 2)])
        self.model.set_normalisation(inputs, targets)
        x, y = torch.as_tensor(inputs), torch.as_tensor(targets)
        for _ in range(self.cfg.updates_per_iteration):
            batch = torch.as_tensor(self.rng.integers(0, len(x), self.cfg.batch_size))
            loss = self.model.loss(x[batch], y[batch])
            self.optimizer.zero_grad()
            loss.backward()
            self.optimizer.step()

    def _held_out_loss(self) -> float:
        if self.model is None or not len(self.held_out) or not len(self.train_data):
            return float("nan")
        inputs, targets = self.held_out.arrays()
        with torch.no_grad():
            return float(self.model.loss(torch.as_tensor(inputs), torch.as_tensor(targets), scale=self.loss_scale))

    def expand(self, obs: np.ndarray):
        """Every child of a node at ``obs``, as the learned model predicts them (block by block)."""
        next_obs, reward, done = self.model.children(torch.as_tensor(obs, dtype=torch.float32), self._children,
                                                     self._expansion)
        return next_obs.numpy(), reward.numpy(), done.numpy()

    def predict(self, obs: np.ndarray, joints: np.ndarray):
        """One child each of the nodes at ``obs`` ``(B, n_obs)``: joint actions ``joints`` ``(B,)``, as the learned
        model predicts them."""
        rows = np.concatenate([obs, self.joint_actions[joints]], 1)
        next_obs, reward, done = self.model.predict(torch.as_tensor(rows, dtype=torch.float32))
        return next_obs.numpy(), reward.numpy(), done.numpy()

    # ------------------------------------------------------------------ checkpoints
    def save_checkpoint(self, checkpoint_dir: str):
        """Everything the next step depends on, the running episode included, so that a restored trainer goes on
        exactly as the uninterrupted one would (an env that cannot be pickled starts a fresh episode instead).

        ``factored_mcts.pt`` holds tensors and plain values only and loads with ``torch.load(weights_only=True)``:
        reading it runs no code. The running episode is the env itself, a pickle (``episode.pkl``), read only to
        go on training: a checkpoint is code there, as RLlib's own are."""
        try:
            episode = pickle.dumps((self.env, self.obs, self._episode_return))
        except Exception as e:  # an env of the user's that holds a handle (a simulator connection, say)
            warnings.warn(f"FactoredMCTS: {self.cfg.env} cannot be pickled ({type(e).__name__}: {e}); a restored "
                          f"trainer starts a fresh episode", stacklevel=2)
            episode = None
        model = {"model": self.model.state_dict(), "optimizer": self.optimizer.state_dict()} if self.model else {}
        torch.save({**model, "graph": self.found.to_dict() if self.found else None,
                    "train": self.train_data.state(), "held_out": self.held_out.state(),
                    "steps": int(self.steps), "returns": [float(r) for r in self.returns],
                    "rng": self.rng.bit_generator.state, "torch_rng": torch.get_rng_state(),
                    "loss_scale": self.loss_scale, "warmup_rows": self._warmup_rows},
                   Path(checkpoint_dir) / "factored_mcts.pt")
        if episode is not None:
            (Path(checkpoint_dir) / "episode.pkl").write_bytes(episode)

    def load_checkpoint(self, checkpoint_dir: str, episode: bool = True):
        """Restores a checkpoint; ``episode=False`` leaves out the running episode (a pickle: code) and starts a
        fresh one, as playing a policy needs."""
        file = Path(checkpoint_dir) / "factored_mcts.pt"
        try:
            state = torch.load(file, weights_only=True)
        except pickle.UnpicklingError as e:
            raise ValueError(f"checkpoint file {str(file)!r} holds more than tensors and plain values (written by "
                             f"an older rllib-factored, or altered); it is not loaded ({str(e).splitlines()[0]})") \
                from None
        if state.get("graph") is not None:  # discovered: the model is built with the graph the checkpoint carries
            self.found = FactoredGraph.from_dict(state["graph"])
            self._build(self.found)
        if "model" in state:
            try:
                self.model.load_state_dict(state["model"])
            except RuntimeError as e:  # torch's "Error(s) in loading state_dict ...", then one line a key
                lines = str(e).splitlines()
                raise ValueError(f"checkpoint file {str(file)!r} holds a model of another shape than this trainer's "
                                 f"graph, mode and fcnet_hiddens build (another config's, or a Multi-CartPole one "
                                 f"from before its termination in parts); it is not loaded "
                                 f"({lines[min(1, len(lines) - 1)].strip()})") from None
            self.optimizer.load_state_dict(state["optimizer"])
        self.train_data.load(state["train"])
        self.held_out.load(state["held_out"])
        self.steps, self.returns, self.loss_scale = state["steps"], list(state["returns"]), state["loss_scale"]
        self._warmup_rows = state["warmup_rows"]
        self.rng.bit_generator.state = state["rng"]
        torch.set_rng_state(state["torch_rng"])
        saved_episode = Path(checkpoint_dir) / "episode.pkl"
        if not (episode and saved_episode.is_file()):
            self.obs, _ = self.env.reset()
            self._episode_return = 0.0
        else:
            self.env.close()
            self.env, self.obs, self._episode_return = pickle.loads(saved_episode.read_bytes())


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
        return {"inputs": torch.from_numpy(self.inputs[:self.size].copy()),
                "targets": torch.from_numpy(self.targets[:self.size].copy()), "next": int(self.next)}

    def load(self, state):
        n = len(state["inputs"])
        self.inputs[:n], self.targets[:n] = np.asarray(state["inputs"]), np.asarray(state["targets"])
        self.size, self.next = n, state["next"]
