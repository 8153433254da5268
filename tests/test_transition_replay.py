"""FastDQN's flat replay: transitions line up with the episodes, the ring wraps, priorities follow RLlib's rule."""

import numpy as np
from ray.rllib.core.columns import Columns
from ray.rllib.env.single_agent_episode import SingleAgentEpisode

from rllib_factored.algorithms.fast_dqn import TransitionReplay


def episode(start, length, terminated):
    return SingleAgentEpisode(observations=[np.array([start + t], np.float32) for t in range(length + 1)],
                              actions=list(range(length)), rewards=[float(start + t) for t in range(length)],
                              terminated=terminated, len_lookback_buffer=0)


def test_transitions_line_up_and_only_the_last_step_of_a_terminated_episode_is_terminal():
    replay = TransitionReplay(capacity=100, prioritized=False, seed=0)
    assert replay.add_episodes([episode(0, 3, terminated=True), episode(10, 2, terminated=False)]) == 5
    c = {k: v[:len(replay)] for k, v in replay.columns.items()}
    assert c[Columns.OBS][:, 0].tolist() == [0, 1, 2, 10, 11]
    assert c[Columns.NEXT_OBS][:, 0].tolist() == [1, 2, 3, 11, 12]
    assert c[Columns.ACTIONS].tolist() == [0, 1, 2, 0, 1]
    assert c[Columns.REWARDS].tolist() == [0, 1, 2, 10, 11]
    assert c[Columns.TERMINATEDS].tolist() == [False, False, True, False, False]


def test_ring_buffer_keeps_the_newest():
    replay = TransitionReplay(capacity=4, prioritized=False, seed=0)
    replay.add_episodes([episode(0, 3, False), episode(10, 3, False)])
    assert len(replay) == 4
    assert sorted(replay.columns[Columns.OBS][:, 0].tolist()) == [2, 10, 11, 12]


def test_prioritized_sampling_and_importance_weights():
    replay = TransitionReplay(capacity=8, prioritized=True, alpha=1.0, seed=0)
    replay.add_episodes([episode(0, 4, False)])
    replay.update_priorities(np.arange(4), np.array([1.0, 1.0, 1.0, 7.0]))
    index, batch = replay.sample(20000, beta=1.0)
    share = np.bincount(index, minlength=4) / len(index)
    np.testing.assert_allclose(share, [0.1, 0.1, 0.1, 0.7], atol=0.01)  # P(i) ~ p_i^alpha
    # w_i = (N P(i))^-beta / max_j (N P(j))^-beta: the rare ones weigh 1, the frequent one 1/7
    np.testing.assert_allclose(batch["weights"][index == 0], 1.0, rtol=1e-5)
    np.testing.assert_allclose(batch["weights"][index == 3], 1 / 7, rtol=1e-5)
    assert (batch["n_step"] == 1).all()
    replay.add_episodes([episode(20, 1, False)])  # new transitions enter at the largest priority seen
    assert replay.priorities[4] == replay.priorities[3]
