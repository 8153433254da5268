"""A two-agent env of the tests' own: agent ``small`` flips a BitFlip-3, agent ``large`` a BitFlip-5, at once, each
with its own spaces and so its own factored graph (tests/test_multi_agent.py), in a module of its own so that
Ray's workers import it by name."""

from ray.rllib.env.multi_agent_env import MultiAgentEnv

from rllib_factored.envs.bitflip import BitFlipEnv

SIZES = {"small": 3, "large": 5}


class TwoBitFlips(MultiAgentEnv):
    def __init__(self, config=None):
        super().__init__()
        self.envs = {agent: BitFlipEnv(n_bits=n) for agent, n in SIZES.items()}
        self.agents = self.possible_agents = list(SIZES)
        self.observation_spaces = {a: e.observation_space for a, e in self.envs.items()}
        self.action_spaces = {a: e.action_space for a, e in self.envs.items()}

    def reset(self, *, seed=None, options=None):
        self.ended, self.terminated = set(), set()
        out = {a: e.reset(seed=None if seed is None else seed + i) for i, (a, e) in enumerate(self.envs.items())}
        return {a: o for a, (o, _) in out.items()}, {a: i for a, (_, i) in out.items()}

    def step(self, actions):
        obs, rewards, terminated, truncated, infos = {}, {}, {}, {}, {}
        for a, action in actions.items():
            obs[a], rewards[a], terminated[a], truncated[a], infos[a] = self.envs[a].step(action)
            self.ended |= {a} if terminated[a] or truncated[a] else set()
            self.terminated |= {a} if terminated[a] else set()
        over = self.ended == set(SIZES)  # the episode lasts until both agents' have ended
        terminated["__all__"] = over and self.terminated == set(SIZES)
        truncated["__all__"] = over and not terminated["__all__"]
        return obs, rewards, terminated, truncated, infos
