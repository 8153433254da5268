"""The IPPC planning domains (RDDL) through pyRDDLGym, with flat spaces and the factored graphs the file states.

    env = gym.make("rllib_factored/RDDL-v0", domain="SysAdmin_MDP_ippc2011", instance=1)

``domain`` is a rddlrepository name (``SysAdmin_MDP_ippc2011``, ``Traffic_MDP_ippc2014``, ...) or the path of a
``domain.rddl``; ``instance`` a number of that domain's instances, or the path of an instance file (two paths:
a user's own problem; a repository name and a path: one of this project's instances in ``rddl_instances/``,
or the user's, of a repository domain).

The observation is a ``Box`` over the grounded state fluents in pyRDDLGym's order (booleans as 0/1); the action
a ``MultiDiscrete`` over the grounded boolean and integer action fluents, or a ``Box`` where every action fluent
is real. Groups are the grounded names (``running___c1``, ``reboot___c1``). The transition graph is read from the
grounded CPFs and reward with the instance's non-fluents evaluated (:mod:`rddl_graph`); the reward's
components are the terms of its top-level sum, reported in ``info["reward_components"]``.

``max-nondef-actions`` below the number of action fluents is the env's ``action_constraint``. Factored DQN's
greedy and exploration keep to it, and the ordinary NN's joint action lists only the valid joint actions. An
action that breaks it (a uniformly random one) is repaired before it reaches the simulator: a uniformly random
``max_nondefault`` of its non-default components are kept, the others set to their defaults, and
``info["executed_action"]`` says what ran. pyRDDLGym's ``RDDLInvalidActionError`` is never raised.
"""

from __future__ import annotations

import collections
import functools
import os
from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from rllib_factored.envs import rddl_graph
from rllib_factored.envs.base import FactoredEnv
from rllib_factored.envs.joint_action import ActionConstraint
from rllib_factored.graph import FactoredGraph, TransitionGraph, policy_graph, transition_graph

#: This project's own instances, with the concurrency limit raised (their joint actions grow exponentially).
INSTANCES = Path(__file__).resolve().parent / "rddl_instances"


def _files(domain: str, instance) -> tuple[str, str]:
    """The domain and instance files of a repository name or a domain path, and a number or an instance path."""
    try:
        from rddlrepository.core.manager import RDDLRepoManager
    except ImportError:
        raise ValueError("rllib_factored/RDDL-v0 needs pyRDDLGym and rddlrepository: "
                         "pip install 'rllib-factored[rddl]'") from None
    domain, instance = str(domain), str(instance)
    own = INSTANCES / f"{domain}_{instance}.rddl"
    if not instance.endswith(".rddl") and own.is_file():
        instance = str(own)
    if os.path.isfile(domain) or domain.endswith(".rddl"):
        if not os.path.isfile(domain) or not os.path.isfile(instance):
            missing = domain if not os.path.isfile(domain) else instance
            raise ValueError(f"RDDL env_config: no file {missing!r} (a domain path needs an instance path)")
        return domain, instance
    problems = RDDLRepoManager(rebuild=False).list_problems()
    if domain not in problems:
        close = [p for p in problems if domain.lower().split("_")[0] in p.lower()]
        raise ValueError(f"RDDL env_config 'domain' {domain!r} is neither a file nor a rddlrepository problem"
                         + (f"; did you mean one of {close[:6]}" if close else ""))
    problem = RDDLRepoManager(rebuild=False).get_problem(domain)
    if instance.endswith(".rddl"):
        if not os.path.isfile(instance):
            raise ValueError(f"RDDL env_config 'instance': no file {instance!r}")
        return problem.get_domain(), instance
    if instance not in problem.list_instances():
        raise ValueError(f"RDDL env_config 'instance' {instance!r}: {domain} has instances "
                         f"{problem.list_instances()}")
    return problem.get_domain(), problem.get_instance(instance)


#: A memo of each instance's transition graph, a pure function of its two files (keyed by their paths and
#: modification times): grounding and folding take a second or two, and a Tune grid asks for every trial's graph.
_GRAPHS: dict[tuple, TransitionGraph] = {}


class RDDLEnv(FactoredEnv, gym.Env):
    metadata = {"render_modes": []}

    def __init__(self, domain: str = "SysAdmin_MDP_ippc2011", instance=1):
        import pyRDDLGym

        self._files = _files(domain, instance)
        self._env = env = pyRDDLGym.make(*self._files)
        self.domain, self.instance = str(domain), str(instance)
        if env.sampler.is_pomdp:
            raise ValueError(f"RDDL domain {domain!r} is a POMDP (observation fluents "
                             f"{list(env.model.observ_fluents)[:3]}...): the factored modules read the state")
        ranges = {**env.model.state_ranges, **env.model.action_ranges}
        odd = [n for n, r in ranges.items() if r not in ("bool", "int", "real")]
        if odd:
            raise ValueError(f"RDDL domain {domain!r}: fluent {odd[0]!r} has the enumerated type "
                             f"{ranges[odd[0]]!r}, which this wrapper does not take (bool, int and real ones)")
        self.state_names = list(env.observation_space.spaces)
        self.action_names = list(env.action_space.spaces)
        low, high = zip(*(_bounds(name, space) for name, space in env.observation_space.spaces.items()))
        self.observation_space = spaces.Box(np.array(low, np.float32), np.array(high, np.float32), dtype=np.float32)
        self.action_space, self._starts = _action_space(env.action_space)
        noop = env.sampler.grounded_noop_actions
        self._default = (None if self._starts is None else
                         np.array([int(noop[n]) - s for n, s in zip(self.action_names, self._starts)], np.int64))
        #: every action fluent at its RDDL default (the IPPC's "noop" policy), in this env's action space
        self.noop_action = (self._default.copy() if self._default is not None else
                            np.array([float(noop[n]) for n in self.action_names], np.float32))
        limit = int(env.max_allowed_actions)
        self.action_constraint = (ActionConstraint(self._default, limit)
                                  if self._default is not None and limit < len(self.action_names) else None)
        if self._starts is None and limit < len(self.action_names):
            raise ValueError(f"RDDL domain {domain!r}: max-nondef-actions {limit} over {len(self.action_names)} "
                             f"real action fluents; this wrapper limits only discrete actions")
        self._state = None

    # ------------------------------------------------------------------ gymnasium
    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        obs, _ = self._env.reset(seed=None if seed is None else int(seed))
        self._state = obs
        return self._flat(obs), {}

    def step(self, action):
        action = np.asarray(action)
        executed = self._repaired(action) if self.action_constraint is not None else action
        rddl_action = self._rddl_action(executed)
        state = self._state
        obs, reward, terminated, truncated, _ = self._env.step(rddl_action)
        self._state = obs
        components = self._reward_components(state, rddl_action)
        info = {"reward_components": components, "executed_action": executed}
        return self._flat(obs), float(reward), bool(terminated), bool(truncated), info

    def close(self):
        self._env.close()

    # ------------------------------------------------------------------ helpers
    def _flat(self, obs) -> np.ndarray:
        return np.array([float(np.asarray(obs[n]).reshape(-1)[0]) for n in self.state_names], np.float32)

    def _rddl_action(self, action) -> dict:
        if self._starts is None:
            clipped = np.clip(np.asarray(action, np.float64), self.action_space.low, self.action_space.high)
            return {n: float(v) for n, v in zip(self.action_names, clipped)}
        kinds = self._env.sampler.grounded_action_ranges
        return {n: (bool(v) if kinds[n] == "bool" else int(v + s))
                for n, v, s in zip(self.action_names, np.asarray(action, np.int64), self._starts)}

    def _repaired(self, action: np.ndarray) -> np.ndarray:
        """At most ``max_nondefault`` non-default components: a uniformly random choice of them is kept."""
        off = np.flatnonzero(action != self._default)
        if len(off) <= self.action_constraint.max_nondefault:
            return action
        keep = self.np_random.choice(off, self.action_constraint.max_nondefault, replace=False)
        repaired = self._default.copy()
        repaired[keep] = action[keep]
        return repaired

    def _reward_components(self, state, action) -> np.ndarray:
        """Each reward term's value at the step: the state before it, the action, the next state, and (where the
        reward reads them) the step's intermediate fluents from pyRDDLGym's substitutions."""
        fluents = {}
        if self._reward_reads_interm:
            fluents.update(self._env.model.ground_vars_with_values(self._env.sampler.subs))
        fluents.update({n: _plain(state[n]) for n in self.state_names})
        fluents.update({n: _plain(v) for n, v in action.items()})
        fluents.update({f"{n}'": _plain(self._state[n]) for n in self.state_names})
        values = collections.ChainMap(fluents, self._non_fluents)  # no copy of the non-fluents a step
        out = np.zeros(len(self._components), np.float32)
        for k, (terms, reads, cache) in enumerate(zip(self._components, self._component_reads, self._term_cache)):
            if cache is None:  # it reads a real fluent: evaluated every step
                out[k] = sum(rddl_graph.term_value(t, values) for t in terms)
                continue
            key = tuple(values[n] for n in reads)
            if key not in cache:  # a few discrete fluents: each combination evaluated once (Traffic's terms are large)
                cache[key] = sum(rddl_graph.term_value(t, values) for t in terms)
            out[k] = cache[key]
        return out

    @functools.cached_property
    def _component_reads(self) -> list[tuple[str, ...]]:
        """The fluents (state, action, next state) each reward component's terms read, after the non-fluents."""
        return [tuple(sorted(set().union(*(rddl_graph.term_parents(t, self._non_fluents, {}) for t in terms))))
                for terms in self._components]

    @functools.cached_property
    def _term_cache(self) -> list[dict | None]:
        ranges = {**self._env.sampler.grounded_action_ranges,
                  **{n: r for n, r in self._grounded.state_ranges.items()},
                  **{f"{n}'": r for n, r in self._grounded.state_ranges.items()}}
        return [{} if all(ranges.get(n) in ("bool", "int") for n in reads) and not self._reward_reads_interm
                else None for reads in self._component_reads]

    @functools.cached_property
    def _reward_reads_interm(self) -> bool:
        inner = set(self._grounded.interm_fluents) | set(self._grounded.derived_fluents)
        return bool(rddl_graph.term_parents(self._grounded.reward, {}, {}) & inner)

    # grounding takes up to a second (Traffic): done when a graph or the reward's terms are first asked for
    @functools.cached_property
    def _grounded(self):
        from pyRDDLGym.core.grounder import RDDLGrounder

        return RDDLGrounder(self._env.model.ast).ground()

    @functools.cached_property
    def _non_fluents(self) -> dict:
        return dict(self._grounded.non_fluents)

    @functools.cached_property
    def _parents_of(self) -> dict:
        return rddl_graph.fluent_parents(self._grounded, self._non_fluents)

    @functools.cached_property
    def _components(self) -> list[list]:
        """The reward's components: one per term of its top-level sum that reads a fluent; the terms that read
        none (constants, once the non-fluents are evaluated) join the first component, so the components still
        sum to the reward."""
        terms = rddl_graph.reward_terms(self._grounded.reward)
        reads = [bool(rddl_graph.term_parents(t, self._non_fluents, self._parents_of)) for t in terms]
        components = [[t] for t, r in zip(terms, reads) if r] or [[]]
        components[0] += [t for t, r in zip(terms, reads) if not r]
        return components

    # ------------------------------------------------------------------ factored graphs
    def _transition_graph(self) -> TransitionGraph:
        key = (*self._files, *(os.stat(f).st_mtime_ns for f in self._files))
        if key not in _GRAPHS:
            _GRAPHS[key] = self._graph_from_file()
        return _GRAPHS[key]

    def _graph_from_file(self) -> TransitionGraph:
        """Each next-state fluent's parents from its CPF, each reward component's from its terms, done's from
        the terminal conditions (where these read the next state, through its parents). An instance without one (most IPPC MDPs end only at the horizon) never
        terminates; as a graph output needs a parent, its done reads the state and learns the constant."""
        g, nf = self._grounded, self._non_fluents
        order = [*self.state_names, *self.action_names]

        def parents(*exprs, lookup=self._parents_of):
            found = frozenset().union(*(rddl_graph.term_parents(e, nf, lookup) for e in exprs))
            unknown = found - set(order)
            if unknown:
                raise ValueError(f"RDDL {self.domain}: the graph reads {sorted(unknown)[:3]}, which are neither "
                                 f"state nor action fluents of the instance")
            return [n for n in order if n in found]

        obs = {n: [i] for i, n in enumerate(self.state_names)}
        act = {n: [i] for i, n in enumerate(self.action_names)}
        # a fluent whose next value reads nothing (a constant, a coin of fixed odds) keeps itself as its parent:
        # a graph output needs one, and it adds no information
        next_parents = {n: parents(g.cpfs[f"{n}'"][1]) or [n] for n in self.state_names}
        # a reward or terminal condition that reads the next state reads that state's parents
        after = {**self._parents_of, **{f"{n}'": frozenset(p) for n, p in next_parents.items()}}
        rewards = {f"reward{k}": parents(*terms, lookup=after) for k, terms in enumerate(self._components)}
        done = (parents(*g.terminations, lookup=after) if g.terminations else []) or list(self.state_names)
        return transition_graph(obs, act, next_parents, rewards, done)

    def _policy_graph(self) -> FactoredGraph:
        return policy_graph(self._transition_graph())


def _plain(value):
    value = np.asarray(value).reshape(-1)[0] if np.ndim(value) else value
    return value.item() if hasattr(value, "item") else value


def _bounds(name: str, space: gym.Space) -> tuple[float, float]:
    if isinstance(space, spaces.Discrete):
        return float(space.start), float(space.start + space.n - 1)
    if isinstance(space, spaces.Box) and space.shape in ((), (1,)):
        return float(np.asarray(space.low).reshape(-1)[0]), float(np.asarray(space.high).reshape(-1)[0])
    raise ValueError(f"RDDL state fluent {name!r} has the space {space}, which this wrapper does not take")


def _action_space(space: spaces.Dict):
    """``(MultiDiscrete over the discrete fluents, each one's first value)`` or ``(Box over real ones, None)``."""
    items = list(space.spaces.items())
    discrete = [isinstance(s, spaces.Discrete) for _, s in items]
    if all(discrete):
        return (spaces.MultiDiscrete([int(s.n) for _, s in items]), np.array([int(s.start) for _, s in items]))
    if not any(discrete):
        low, high = zip(*(_bounds(n, s) for n, s in items))
        return spaces.Box(np.array(low, np.float32), np.array(high, np.float32), dtype=np.float32), None
    mixed = [n for (n, _), d in zip(items, discrete) if not d][:3]
    raise ValueError(f"RDDL action fluents mix discrete and real ones ({mixed} are real): this wrapper takes "
                     f"all discrete (MultiDiscrete) or all real (Box)")
