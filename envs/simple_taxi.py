"""Simplified Taxi (paper §8.1 and its footnote): Taxi-v3 with the passenger already aboard, near the goal.

The map, moves, walls and rewards are gymnasium's Taxi-v3 (its transition table is used as is). Each episode
starts with the passenger in the taxi and the taxi between 1 and ``max_distance`` moves (shortest path,
walls included) from the destination. Observation: the factored variables as floats, (taxi row, taxi
column, passenger location: 0-3 a landmark / 4 in the taxi, destination 0-3). Action: Taxi-v3's
``Discrete(6)`` (south, north, east, west, pickup, dropoff).
"""

from __future__ import annotations

from collections import deque

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.envs.toy_text.taxi import TaxiEnv

from rllib_factored.envs.base import FactoredEnv
from rllib_factored.graphs.graph import FactoredGraph, transition_graph

IN_TAXI = 4


class SimpleTaxiEnv(FactoredEnv, gym.Env):
    metadata = {"render_modes": ["ansi", "rgb_array"], "render_fps": 4}

    def __init__(self, max_distance: int = 3, render_mode: str | None = None):
        self.taxi = TaxiEnv(render_mode=render_mode if render_mode == "rgb_array" else "ansi")  # Taxi's own drawing
        self.distance = _distances(self.taxi)  # (dest, row, col) -> moves
        reachable = int(self.distance.max())
        if not 1 <= int(max_distance) <= reachable:
            raise ValueError(f"SimpleTaxi max_distance must be in 1..{reachable}, got {max_distance!r}")
        self.max_distance = int(max_distance)
        self.render_mode = render_mode
        self.observation_space = spaces.Box(np.zeros(4, np.float32), np.array([4, 4, 4, 3], np.float32))
        self.action_space = spaces.Discrete(6)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        dest = int(self.np_random.integers(len(self.taxi.locs)))
        cells = np.argwhere((self.distance[dest] >= 1) & (self.distance[dest] <= self.max_distance))
        row, col = cells[self.np_random.integers(len(cells))]
        self.taxi.s = self.taxi.encode(int(row), int(col), IN_TAXI, dest)
        self.taxi.lastaction = None
        return self._obs(), {}

    def step(self, action):
        _, reward, terminated, _, _ = self.taxi.step(int(action))
        return self._obs(), float(reward), bool(terminated), False, {"reward_components": np.array([reward], float)}

    def render(self):
        if self.render_mode in ("ansi", "rgb_array"):
            return self.taxi.render()

    def close(self):
        self.taxi.close()

    def _obs(self):
        return np.array(list(self.taxi.decode(self.taxi.s)), dtype=np.float32)

    # ---------------------------------------------------------------- factored graphs (appendix A.3)
    _OBS = {"taxi_row": [0], "taxi_col": [1], "passenger": [2], "destination": [3]}

    def _policy_graph(self) -> FactoredGraph:
        return FactoredGraph(self._OBS, {"action": [0]}, {"action": list(self._OBS)})

    def _transition_graph(self) -> FactoredGraph:
        # North/south moves meet no interior wall, so the row ignores the column; a drop-off puts the passenger
        # at the landmark under the taxi, whichever the destination is; the destination never changes.
        return transition_graph(
            self._OBS, {"action": [0]},
            next_parents={"taxi_row": ["taxi_row", "action"], "taxi_col": ["taxi_row", "taxi_col", "action"],
                          "passenger": ["taxi_row", "taxi_col", "passenger", "action"],
                          "destination": ["destination"]},
            reward_parents={"reward": [*self._OBS, "action"]},
            done_parents=[*self._OBS, "action"])


def _distances(taxi: TaxiEnv) -> np.ndarray:
    """Shortest number of moves from every cell to every landmark, through Taxi-v3's own transitions."""
    rows, cols = taxi.desc.shape[0] - 2, (taxi.desc.shape[1] - 1) // 2
    dist = np.full((len(taxi.locs), rows, cols), -1)
    for d, goal in enumerate(taxi.locs):
        dist[d][goal] = 0
        queue = deque([goal])
        while queue:  # moves are symmetric in Taxi, so searching from the goal gives distances to it
            r, c = queue.popleft()
            for move in range(4):
                (_, s, _, _), = taxi.P[taxi.encode(r, c, IN_TAXI, d)][move]
                nr, nc, _, _ = taxi.decode(s)
                if dist[d, nr, nc] < 0:
                    dist[d, nr, nc] = dist[d, r, c] + 1
                    queue.append((nr, nc))
    return dist
