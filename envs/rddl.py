"""The IPPC planning domains (RDDL) through pyRDDLGym, with flat spaces and the factored graphs the file states.

    env = gym.make("rllib_factored/RDDL-v0", domain="SysAdmin_MDP_ippc2011", instance=1)

``domain`` is a rddlrepository name (``SysAdmin_MDP_ippc2011``, ``Traffic_MDP_ippc2014``, ...) or the path of a
``domain.rddl``; ``instance`` a number of that domain's instances, or the path of an instance file (two paths:
a user's own problem; a repository name and a path: one of this project's instances in ``rddl_instances/``,
or the user's, of a repository domain).

The observation is a ``Box`` over the grounded state fluents in pyRDDLGym's order: booleans as 0/1, integers and
reals as they are, an enumerated fluent as one 0/1 column per value of its type (one-hot; its group is those
columns). The action is a ``MultiDiscrete`` over the grounded boolean, integer and enumerated action fluents (an
enumerated one is one component with a value per object), a ``Box`` where every action fluent is real, and
``Tuple((MultiDiscrete, Box))``, the discrete fluents first, where a domain has both (MarsRover): RLlib's PPO trains
it with a composite distribution. Groups are the grounded names (``running___c1``, ``reboot___c1``). The transition
graph is read from the grounded CPFs and reward with the instance's non-fluents evaluated (:mod:`rddl_graph`); the
reward's components are the terms of its top-level sum, reported in ``info["reward_components"]``. Where
pyRDDLGym's grounder cannot ground a domain that its simulator runs (PushYourLuck, Tamarisk, and the IPPC 2018
domains that sample a ``Discrete``), the graph is read from the lifted CPFs instead, a superset that is safe for a
mask, with the reward as one component (and a warning that says so). A ``done`` without a terminal condition
(most IPPC MDPs end only at their horizon) has no parents; several conditions are a termination in parts
(``done0``, ``done1``, ..., any of them ending the episode), each read on the next state, as pyRDDLGym checks it.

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
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from rllib_factored.envs import rddl_graph
from rllib_factored.envs.base import FactoredEnv
from rllib_factored.envs.joint_action import ActionConstraint
from rllib_factored.graphs.graph import FactoredGraph, TransitionGraph, policy_graph, transition_graph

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
        #: each grounded fluent's kind: "bool", "int", "real", or the objects of its enumerated type
        self._kinds = {n: _kind(env.model, r) for n, r in {**env.sampler.grounded_action_ranges,
                                                           **_grounded_state_ranges(env)}.items()}
        self.state_names = list(env.observation_space.spaces)
        #: each state fluent's observation columns: one, or one per value of an enumerated fluent (one-hot)
        self.state_columns, low, high = {}, [], []
        for name, space in env.observation_space.spaces.items():
            lo, hi = _bounds(name, space, self._kinds[name])
            self.state_columns[name] = list(range(len(low), len(low) + len(lo)))
            low, high = low + lo, high + hi
        self.observation_space = spaces.Box(np.array(low, np.float32), np.array(high, np.float32), dtype=np.float32)
        self.action_names, self.action_space, self._starts = _action_space(env.action_space, self._kinds)
        self._discrete = [n for n in self.action_names if self._kinds[n] != "real"]
        self._real = [n for n in self.action_names if self._kinds[n] == "real"]
        self._box = self.action_space[1] if isinstance(self.action_space, spaces.Tuple) else self.action_space
        from pyRDDLGym.core.debug.exception import RDDLValueOutOfRangeError

        self._out_of_range = RDDLValueOutOfRangeError  # what the simulator raises on a file's own bad value
        noop = env.sampler.grounded_noop_actions
        self._default = (np.array([int(noop[n]) - s for n, s in zip(self._discrete, self._starts)], np.int64)
                         if self._discrete else None)
        parts = ([self._default.copy()] if self._discrete else []) + \
            ([np.array([float(noop[n]) for n in self._real], np.float32)] if self._real else [])
        #: every action fluent at its RDDL default (the IPPC's "noop" policy), in this env's action space
        self.noop_action = parts[0] if len(parts) == 1 else tuple(parts)
        limit = int(env.max_allowed_actions)
        if limit < len(self.action_names) and self._real:
            raise ValueError(f"RDDL domain {domain!r}: max-nondef-actions {limit} over {len(self.action_names)} "
                             f"action fluents, some of them real; this wrapper limits only discrete actions")
        self.action_constraint = (ActionConstraint(self._default, limit)
                                  if self._default is not None and limit < len(self.action_names) else None)
        self._state = None
        #: the true model's own draws (:meth:`simulate`), apart from the episode's: seeded by ``reset(seed=)``
        self._model_rng = np.random.default_rng(0)

    # ------------------------------------------------------------------ gymnasium
    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        obs, _ = self._env.reset(seed=None if seed is None else int(seed))
        if seed is not None:
            self._model_rng = np.random.default_rng([int(seed), 1])
        self._state = obs
        return self._flat(obs), {}

    def step(self, action):
        discrete, real = self._parts(action)
        if self.action_constraint is not None:
            discrete = self._repaired(discrete)
        executed = discrete if real is None else real if discrete is None else (discrete, real)
        rddl_action = self._rddl_action(discrete, real)
        state = self._state
        try:
            obs, reward, terminated, truncated, _ = self._env.step(rddl_action)
        except self._out_of_range as e:  # CooperativeRecon_ippc2018's instances 4-20: a Bernoulli p over 1
            raise ValueError(f"RDDL {self.domain} instance {self.instance}: pyRDDLGym's simulator cannot take this "
                             f"step ({e}): the file's own values leave their range for this action, a limitation of "
                             f"the instance as pyRDDLGym simulates it, not of this wrapper") from None
        self._state = obs
        components = self._reward_components(state, rddl_action, float(reward))
        info = {"reward_components": components, "executed_action": executed}
        return self._flat(obs), float(reward), bool(terminated), bool(truncated), info

    def close(self):
        self._env.close()

    # ------------------------------------------------------------------ the true model
    def simulate(self, obs: np.ndarray, actions: np.ndarray):
        """The true dynamics as a batched model (``rllib_factored.algorithms.uct.Model``): pyRDDLGym's simulator stepped once
        from each row's state with each row's discrete action (B observations ``(B, n_obs)``, B joint actions of
        the ``MultiDiscrete`` ``(B, n_components)``) -> one sampled next observation each, the reward, and the
        terminal condition. Its draws are this env's model generator's, not the episode's, and the episode goes on
        as before the call. The action is taken as it is, unrepaired: a search expands valid joint actions only."""
        if self._real:
            raise ValueError(f"RDDL {self.domain}: simulate takes discrete actions; this domain has real ones")
        sampler = self._env.sampler
        saved = sampler.subs, sampler.state, sampler.rng
        sampler.rng = self._model_rng
        next_obs = np.zeros((len(obs), self.observation_space.shape[0]), np.float32)
        rewards, dones = np.zeros(len(obs)), np.zeros(len(obs), bool)
        try:
            for i, (row, action) in enumerate(zip(np.asarray(obs), np.asarray(actions, np.int64))):
                subs = sampler.subs = dict(saved[0])  # the non-fluents as they are, the state the row's
                for var, (columns, enum) in self._lifted_columns.items():
                    values = row[columns].argmax(-1) if enum else row[columns]
                    subs[var] = values.astype(saved[0][var].dtype).reshape(np.shape(saved[0][var]))
                _, rewards[i], dones[i] = sampler.step(self._sim_actions(action))
                for var, (columns, enum) in self._lifted_columns.items():
                    values = np.asarray(subs[var]).reshape(-1)
                    if enum:
                        next_obs[i, np.take_along_axis(columns, values[:, None].astype(np.int64), 1)[:, 0]] = 1.0
                    else:
                        next_obs[i, columns] = values
        finally:
            sampler.subs, sampler.state, sampler.rng = saved
        return next_obs, rewards, dones

    @functools.cached_property
    def _lifted_columns(self) -> dict[str, tuple[np.ndarray, bool]]:
        """Each lifted state fluent's observation columns in its value array's order (a row of one-hot columns per
        object of an enumerated fluent), and whether it is enumerated."""
        model, subs = self._env.model, self._env.sampler.subs
        out = {}
        for var in model.state_fluents:
            names = [n for n, _ in model.ground_var_with_values(var, subs[var])]
            enum = isinstance(self._kinds[names[0]], tuple)
            columns = np.array([self.state_columns[n] if enum else self.state_columns[n][0] for n in names])
            out[var] = (columns, enum)
        return out

    def _sim_actions(self, action: np.ndarray) -> dict:
        """A discrete joint action as pyRDDLGym's simulator takes it (lifted tensors), once per joint action."""
        key = action.tobytes()
        if key not in self._sim_action_memo:
            self._sim_action_memo[key] = self._env.sampler.prepare_actions_for_sim(self._rddl_action(action, None))
        return self._sim_action_memo[key]

    @functools.cached_property
    def _sim_action_memo(self) -> dict:
        return {}

    # ------------------------------------------------------------------ helpers
    def _flat(self, obs) -> np.ndarray:
        out = np.zeros(self.observation_space.shape, np.float32)
        for name, columns in self.state_columns.items():
            value = np.asarray(obs[name]).reshape(-1)[0]
            kind = self._kinds[name]
            if isinstance(kind, tuple):  # an enumerated fluent: the column of its value
                out[columns[_object_index(kind, value)]] = 1.0
            else:
                out[columns[0]] = float(value)
        return out

    def _parts(self, action):
        """``(discrete components, real components)`` of an action in this env's space (either may be None)."""
        if self._discrete and self._real:
            return np.asarray(action[0], np.int64), np.asarray(action[1], np.float64)
        if self._real:
            return None, np.asarray(action, np.float64)
        return np.asarray(action, np.int64), None

    def _rddl_action(self, discrete, real) -> dict:
        out = {}
        if real is not None:
            out.update({n: float(v) for n, v in zip(self._real, np.clip(real, self._box.low, self._box.high))})
        if discrete is not None:
            for n, v, s in zip(self._discrete, discrete, self._starts):
                kind = self._kinds[n]  # an enumerated action: pyRDDLGym takes its value's index
                out[n] = bool(v) if kind == "bool" else int(v) if isinstance(kind, tuple) else int(v + s)
        return out

    def _repaired(self, action: np.ndarray) -> np.ndarray:
        """At most ``max_nondefault`` non-default components: a uniformly random choice of them is kept."""
        off = np.flatnonzero(action != self._default)
        if len(off) <= self.action_constraint.max_nondefault:
            return action
        keep = self.np_random.choice(off, self.action_constraint.max_nondefault, replace=False)
        repaired = self._default.copy()
        repaired[keep] = action[keep]
        return repaired

    def _reward_components(self, state, action, reward: float) -> np.ndarray:
        """Each reward term's value at the step: the state before it, the action, the next state, and (where the
        reward reads them) the step's intermediate fluents from pyRDDLGym's substitutions. A graph read from the
        lifted file (:attr:`_grounded` is None) has the reward as its one component."""
        if self._grounded is None:
            return np.array([reward], np.float32)
        fluents = {}
        if self._reward_reads_interm:
            fluents.update(self._env.model.ground_vars_with_values(self._env.sampler.subs))
        fluents.update({n: self._value(n, state[n]) for n in self.state_names})
        fluents.update({n: self._value(n, v) for n, v in action.items()})
        fluents.update({f"{n}'": self._value(n, self._state[n]) for n in self.state_names})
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

    def _value(self, name: str, value):
        """A fluent's value as the grounded expressions compare it: an enumerated one as its ``@object``."""
        kind, value = self._kinds[name], _plain(value)
        return f"@{kind[_object_index(kind, value)]}" if isinstance(kind, tuple) else value

    @functools.cached_property
    def _component_reads(self) -> list[tuple[str, ...]]:
        """The fluents (state, action, next state) each reward component's terms read, after the non-fluents."""
        return [tuple(sorted(set().union(*(rddl_graph.term_parents(t, self._non_fluents, {}) for t in terms))))
                for terms in self._components]

    @functools.cached_property
    def _term_cache(self) -> list[dict | None]:
        discrete = {n for n, kind in self._kinds.items() if kind != "real"}
        discrete |= {f"{n}'" for n in discrete}
        return [{} if all(n in discrete for n in reads) and not self._reward_reads_interm
                else None for reads in self._component_reads]

    @functools.cached_property
    def _reward_reads_interm(self) -> bool:
        inner = set(self._grounded.interm_fluents) | set(self._grounded.derived_fluents)
        return bool(rddl_graph.term_parents(self._grounded.reward, {}, {}) & inner)

    # grounding takes up to a second (Traffic): done when a graph or the reward's terms are first asked for
    @functools.cached_property
    def _grounded(self):
        """The grounded model, or None where pyRDDLGym's grounder cannot ground the domain (PushYourLuck's
        ``Discrete`` sampling, Tamarisk's free parameter) though its simulator runs it: the graph is then read
        from the lifted CPFs (:func:`rddl_graph.lifted_parents`)."""
        from pyRDDLGym.core.debug.exception import RDDLNotImplementedError
        from pyRDDLGym.core.grounder import RDDLGrounder

        try:
            return RDDLGrounder(self._env.model.ast).ground()
        except RDDLNotImplementedError as e:
            warnings.warn(f"RDDL {self.domain}: pyRDDLGym's grounder cannot ground it ({e}); its graph is read from "
                          f"the lifted CPFs (each CPF's fluents over every object its variables range over, a "
                          f"superset of the grounded graph) and the reward is one component", RuntimeWarning)
            return None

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
        if self._grounded is None:
            return self._graph_from_lifted_file()
        return self._graph_from_grounded_file()

    def _graph_from_lifted_file(self) -> TransitionGraph:
        """Each next-state fluent's parents are the fluents its lifted CPF names (a next-state fluent it reads:
        that one's parents), the reward one component."""
        model, order = self._env.model, [*self.state_names, *self.action_names]
        known = set(order) | {f"{n}'" for n in self.state_names}

        def named(exprs, binding) -> set[str]:
            found = set().union(*(rddl_graph.lifted_parents(model, e, binding) for e in exprs))
            if found - known:
                raise ValueError(f"RDDL {self.domain}: the graph reads {sorted(found - known)[:3]}, which are "
                                 f"neither state nor action fluents of the instance")
            return found

        reads = {}
        for n in self.state_names:
            lifted, objects = model.parse_grounded(n)
            params, expr = model.cpfs[f"{lifted}'"]
            reads[f"{n}'"] = named([expr], {v: o for (v, _), o in zip(params, objects)})
        reads = _through_next_values(reads)

        def parents(found):
            found = set().union(*(reads.get(n, {n}) for n in found))
            return [n for n in order if n in found]

        def checked_after(found):  # a terminal condition is checked after the step: its state is the next one
            return parents({f"{n}'" if n in self.state_names else n for n in found})

        next_parents = {n: parents(reads[f"{n}'"]) or [n] for n in self.state_names}
        return transition_graph(dict(self.state_columns), {n: [i] for i, n in enumerate(self.action_names)},
                                next_parents, {"reward0": parents(named([model.reward], {}))},
                                _termination(model.terminations, lambda t: checked_after(named([t], {}))))

    def _graph_from_grounded_file(self) -> TransitionGraph:
        """Each next-state fluent's parents from its CPF, each reward component's from its terms, done's from
        the terminal conditions (read after the step, so through the next state's parents). An instance without one
        (most IPPC MDPs end only at the horizon, a truncation) never terminates: its done has no parents, a learned
        constant, so a model spends no block reading the state for it."""
        g, nf = self._grounded, self._non_fluents
        order = [*self.state_names, *self.action_names]

        def parents(*exprs, lookup=self._parents_of, found=frozenset()):
            found = found.union(*(rddl_graph.term_parents(e, nf, lookup) for e in exprs))
            unknown = found - set(order)
            if unknown:
                raise ValueError(f"RDDL {self.domain}: the graph reads {sorted(unknown)[:3]}, which are neither "
                                 f"state nor action fluents of the instance")
            return [n for n in order if n in found]

        obs = dict(self.state_columns)
        act = {n: [i] for i, n in enumerate(self.action_names)}
        reads = _through_next_values({f"{n}'": rddl_graph.term_parents(g.cpfs[f"{n}'"][1], nf, self._parents_of)
                                      for n in self.state_names})
        # a fluent whose next value reads nothing (a constant, a coin of fixed odds) keeps itself as its parent:
        # a graph output needs one, and it adds no information
        next_parents = {n: parents(found=frozenset(reads[f"{n}'"])) or [n] for n in self.state_names}
        # a reward or terminal condition that reads the next state reads that state's parents; a terminal
        # condition is checked after the step (pyRDDLGym's RDDLSimulator.step), so its state fluents are the next
        # state's too
        after = {**self._parents_of, **{f"{n}'": frozenset(p) for n, p in next_parents.items()}}
        checked_after = {**after, **{n: frozenset(p) for n, p in next_parents.items()}}
        rewards = {f"reward{k}": parents(*terms, lookup=after) for k, terms in enumerate(self._components)}
        done = _termination(g.terminations, lambda t: parents(t, lookup=checked_after))
        return transition_graph(obs, act, next_parents, rewards, done)

    def _policy_graph(self) -> FactoredGraph:
        return policy_graph(self._transition_graph())


def _through_next_values(reads: dict) -> dict:
    """Each next-state fluent's (``name'``) fluents read, where a next value another CPF reads (MountainCar's
    ``pos' = pos + vel'``) stands for what that one reads."""
    while True:
        resolved = {k: set().union(*(reads.get(n, {n}) for n in v)) - {k} for k, v in reads.items()}
        if resolved == reads:
            return reads
        reads = resolved


def _termination(conditions, parents) -> list[str] | dict[str, list[str]]:
    """``done``'s parents for :func:`transition_graph`: none where there is no terminal condition, those of the one
    there is, and for several (pyRDDLGym ends an episode when any holds) a part per condition with its own
    parents, ``done0``, ``done1``, ..., combined as ``"any"``: each is a block that reads only its condition's."""
    if len(conditions) < 2:
        return parents(conditions[0]) if conditions else []
    return {f"done{k}": parents(c) for k, c in enumerate(conditions)}


def _plain(value):
    value = np.asarray(value).reshape(-1)[0] if np.ndim(value) else value
    return value.item() if hasattr(value, "item") else value


def _kind(model, prange: str):
    """``"bool"``, ``"int"`` or ``"real"``, or the objects of an enumerated type (a tuple)."""
    if prange in ("bool", "int", "real"):
        return prange
    if prange in model.type_to_objects:
        return tuple(model.type_to_objects[prange])
    raise ValueError(f"RDDL fluent range {prange!r} is neither bool, int, real nor an enumerated type")


def _grounded_state_ranges(env) -> dict[str, str]:
    """Each grounded state fluent's range, from its lifted fluent's (no grounding of the CPFs needed)."""
    return {n: env.model.state_ranges[env.model.parse_grounded(n)[0]] for n in env.observation_space.spaces}


def _object_index(objects: tuple, value) -> int:
    """The index of an enumerated fluent's value, given as its object (``"high"``, ``"@high"``) or its index."""
    if isinstance(value, (str, np.str_)):
        return objects.index(str(value).lstrip("@"))
    return int(value)


def _bounds(name: str, space: gym.Space, kind) -> tuple[list[float], list[float]]:
    """The observation columns' bounds of a state fluent: one column, or one 0/1 column per enumerated value."""
    if isinstance(kind, tuple):
        return [0.0] * len(kind), [1.0] * len(kind)
    if isinstance(space, spaces.Discrete):
        return [float(space.start)], [float(space.start + space.n - 1)]
    if isinstance(space, spaces.Box) and space.shape in ((), (1,)):
        return [float(np.asarray(space.low).reshape(-1)[0])], [float(np.asarray(space.high).reshape(-1)[0])]
    raise ValueError(f"RDDL state fluent {name!r} has the space {space}, which this wrapper does not take")


def _action_space(space: spaces.Dict, kinds: dict):
    """``(action names, space, each discrete component's first value)``: a ``MultiDiscrete`` over boolean,
    integer and enumerated fluents (an enumerated one has a value per object), a ``Box`` over real ones, or where
    a domain has both (MarsRover) ``Tuple((MultiDiscrete, Box))``, the discrete fluents first: the composite
    action RLlib's PPO takes."""
    discrete = [(n, s) for n, s in space.spaces.items() if kinds[n] != "real"]
    real = [(n, s) for n, s in space.spaces.items() if kinds[n] == "real"]
    names = [n for n, _ in discrete] + [n for n, _ in real]
    multi = spaces.MultiDiscrete([int(s.n) for _, s in discrete]) if discrete else None
    starts = np.array([int(s.start) for _, s in discrete]) if discrete else None
    if not real:
        return names, multi, starts
    low, high = zip(*(_bounds(n, s, "real") for n, s in real))
    box = spaces.Box(np.array(low, np.float32).reshape(-1), np.array(high, np.float32).reshape(-1), dtype=np.float32)
    return names, box if multi is None else spaces.Tuple((multi, box)), starts


def try_instance(domain: str, instance, steps: int = 200, seed: int = 0) -> dict:
    """Runs an instance end to end as a new user would: made through the registry, both factored graphs built,
    ``steps`` random steps with finite rewards whose components sum to the reward. Returns what was read (the
    graph's source, ``grounded`` or ``lifted``, and its sizes); raises on the first thing that fails. The slow
    test and ``benchmarks/studies/rddl_domains.py`` run every IPPC domain through it."""
    env = gym.make("rllib_factored/RDDL-v0", domain=domain, instance=instance).unwrapped
    try:
        transition, policy = env.factored_graph("transition"), env.factored_graph("policy")
        env.reset(seed=seed)
        env.action_space.seed(seed)
        for _ in range(steps):
            obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
            components = info["reward_components"]
            if not (np.isfinite(reward) and np.isfinite(obs).all()):
                raise ValueError(f"RDDL {domain} instance {instance}: a non-finite reward or observation")
            if not np.isclose(components.sum(), reward, rtol=1e-3, atol=1e-3):
                raise ValueError(f"RDDL {domain} instance {instance}: the reward components sum to "
                                 f"{components.sum()}, the reward is {reward}")
            if terminated or truncated:
                env.reset()
        mask = transition.mask()
        return {"graph": "grounded" if env._grounded is not None else "lifted", "observations": transition.n_obs,
                "actions": len(env.action_names), "rewards": transition.n_rewards,
                "density": float(mask.sum() / mask.size),
                "policy_parents": sum(len(p) for p in policy.parents.values())}
    finally:
        env.close()
