"""The discrete envs behave as the paper specifies; every env passes gymnasium's check_env."""

import itertools

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.envs.toy_text.taxi import TaxiEnv
from gymnasium.utils.env_checker import check_env
from ray.tune.registry import ENV_CREATOR, _global_registry

import rllib_factored  # noqa: F401  (registers the ids)
from rllib_factored.envs import ENV_SPECS, JointDiscreteAction, make_env
from rllib_factored.envs.joint_action import JointActionCodec
from rllib_factored.envs.simple_taxi import IN_TAXI

DISCRETE = {"rllib_factored/BitFlip-v0": {"n_bits": 5}, "rllib_factored/MultiCartPole-v0": {"num_cartpoles": 3},
            "rllib_factored/SimpleTaxi-v0": {}}


def components(space) -> int:
    return 1 if isinstance(space, gym.spaces.Discrete) else int(np.prod(space.shape))


@pytest.mark.parametrize("env_id, kwargs", DISCRETE.items())
def test_check_env_and_graph_sizes(env_id, kwargs):
    env = gym.make(env_id, **kwargs)
    check_env(env.unwrapped, skip_render_check=True)
    obs, _ = env.reset(seed=0)
    _, _, _, _, info = env.step(env.action_space.sample())
    n_obs, n_act = env.observation_space.shape[0], components(env.action_space)
    env.unwrapped.factored_graph("policy").check_sizes(n_obs, n_act)
    env.unwrapped.factored_graph("transition").single_termination().check_sizes(
        n_obs + n_act, n_obs + len(info["reward_components"]) + 1)
    with pytest.raises(ValueError, match="has no 'reward' factored graph; its kinds are"):
        env.unwrapped.factored_graph("reward")


@pytest.mark.parametrize("env_id, kwargs, shape", [
    ("rllib_factored/BitFlip-v0", {"n_bits": 5}, (32, 80, 3)),             # the bits above the target, 16 px each
    ("rllib_factored/MultiCartPole-v0", {"num_cartpoles": 6}, (400, 1200, 3)),  # CartPole's drawings, 4 to a row
    ("rllib_factored/SimpleTaxi-v0", {}, (350, 550, 3)),                    # Taxi-v3's own map
    ("rllib_factored/HalfCheetahBullet-v0", {}, (240, 320, 3))])           # PyBullet's camera
def test_every_env_renders_rgb_array_frames_that_follow_its_state(env_id, kwargs, shape):
    env = make_env(env_id, {**kwargs, "render_mode": "rgb_array"})
    assert "rgb_array" in env.metadata["render_modes"] and env.metadata["render_fps"] > 0  # RecordVideo reads both
    env.reset(seed=0)
    env.action_space.seed(0)
    first = env.render()
    assert first.shape == shape and first.dtype == np.uint8
    frames = []
    for _ in range(10):  # (a Taxi move into a wall changes nothing: look at several steps)
        terminated = env.step(env.action_space.sample())[2]
        frames.append(env.render())
        if terminated:
            break
    assert any(not np.array_equal(frame, first) for frame in frames)  # a frame shows the state, not a still
    env.close()


def test_every_id_is_registered_with_gymnasium_and_rllib_on_import():
    # In a fresh process: Tune's registry in this one depends on which Ray sessions earlier tests ran.
    import subprocess
    import sys

    check = ("import gymnasium as gym, rllib_factored; from ray.tune.registry import ENV_CREATOR, _global_registry; "
             "from rllib_factored.envs import ENV_SPECS, JointDiscreteAction; "
             "assert all(i in gym.registry and _global_registry.contains(ENV_CREATOR, i) for i in ENV_SPECS); "
             "env = _global_registry.get(ENV_CREATOR, 'rllib_factored/BitFlip-v0')({'n_bits': 3, 'joint_action': True}); "
             "assert isinstance(env, JointDiscreteAction) and env.action_space == gym.spaces.Discrete(8)")
    out = subprocess.run([sys.executable, "-c", check], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]


def test_rllib_registration_survives_a_ray_restart(own_ray):
    import ray

    for _ in range(2):  # Tune's registry is per Ray session
        ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
        try:
            assert all(_global_registry.contains(ENV_CREATOR, env_id) for env_id in ENV_SPECS)
        finally:
            ray.shutdown()


# ------------------------------------------------------------------------------------------------ BitFlip
def bitflip(n=4, seed=0):
    env = gym.make("rllib_factored/BitFlip-v0", n_bits=n)
    obs, _ = env.reset(seed=seed)
    return env, obs[:n].astype(int), obs[n:].astype(int)


def test_bitflip_rewards_per_bit():
    env, bits, target = bitflip(6, seed=3)
    wrong = bits != target
    flips = np.zeros(6, int)
    flips[np.flatnonzero(wrong)[0]] = 1  # a wrong bit: -1 + 2
    flips[np.flatnonzero(~wrong)[0]] = 1  # a right bit: -1
    obs, reward, terminated, truncated, info = env.step(flips)
    expected = np.zeros(6)
    expected[np.flatnonzero(wrong)[0]], expected[np.flatnonzero(~wrong)[0]] = 1, -1
    assert np.array_equal(info["reward_components"], expected) and reward == 0.0
    assert np.array_equal(obs[:6], bits ^ flips) and np.array_equal(obs[6:], target)
    assert not terminated and not truncated


def test_bitflip_terminates_when_solved():
    env, bits, target = bitflip(5, seed=1)
    _, reward, terminated, truncated, _ = env.step(bits ^ target)
    assert terminated and not truncated and reward == float((bits != target).sum())


def test_bitflip_truncates_after_3n_steps():
    env, _, _ = bitflip(4)
    for t in range(1, 13):
        _, reward, terminated, truncated, _ = env.step(np.zeros(4, int))
        assert reward == 0 and not terminated and truncated == (t == 12)


def test_bitflip_never_starts_solved():
    env = gym.make("rllib_factored/BitFlip-v0", n_bits=1)
    for seed in range(50):
        obs, _ = env.reset(seed=seed)
        assert obs[0] != obs[1]


# ------------------------------------------------------------------------------------------- Multi-CartPole
def test_one_cartpole_is_cartpole_v1_step_for_step():
    ours = gym.make("rllib_factored/MultiCartPole-v0", num_cartpoles=1, max_episode_steps=500).unwrapped
    ref = gym.make("CartPole-v1").unwrapped
    rng = np.random.default_rng(0)
    for episode in range(5):
        a, _ = ours.reset(seed=episode)
        b, _ = ref.reset(seed=episode)
        assert np.array_equal(a, b)
        for _ in range(500):
            action = int(rng.integers(2))
            a, ra, ta, _, _ = ours.step(np.array([action]))
            b, rb, tb, _, _ = ref.step(action)
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-6)
            assert (ra, ta) == (rb, tb)
            if tb:
                break
        assert tb, "a random policy should drop the pole within 500 steps"


def test_cartpoles_are_independent_and_fallen_ones_freeze():
    env = gym.make("rllib_factored/MultiCartPole-v0", num_cartpoles=3).unwrapped
    obs, _ = env.reset(seed=7)
    singles = []
    for k in range(3):
        single = gym.make("CartPole-v1").unwrapped
        single.reset(seed=0)
        single.state = env.state[:, k].copy()
        singles.append(single)
    alive = np.ones(3, bool)
    frozen = [None] * 3
    rng = np.random.default_rng(1)
    for t in range(300):
        actions = rng.integers(0, 2, 3) if t % 2 else np.array([1, 1, 0])  # a drift makes carts fall apart
        obs, reward, terminated, _, info = env.step(actions)
        for k, single in enumerate(singles):
            if alive[k]:
                s, r, fell, _, _ = single.step(int(actions[k]))
                np.testing.assert_allclose(obs[4 * k:4 * k + 4], s, atol=1e-6)
                assert info["reward_components"][k] == pytest.approx(r / 3)
                if fell:
                    alive[k], frozen[k] = False, obs[4 * k:4 * k + 4].copy()
            else:
                assert np.array_equal(obs[4 * k:4 * k + 4], frozen[k]) and info["reward_components"][k] == 0
        assert reward == pytest.approx(info["reward_components"].sum())
        assert terminated == (not alive.any())
        if terminated:
            break
    assert terminated


def test_multicartpole_truncates_at_max_episode_steps():
    env = gym.make("rllib_factored/MultiCartPole-v0", num_cartpoles=2, max_episode_steps=5)
    env.reset(seed=0)
    flags = [env.step(np.array([t % 2, (t + 1) % 2]))[3] for t in range(5)]
    assert flags == [False] * 4 + [True]
    assert gym.spec("rllib_factored/MultiCartPole-v0").max_episode_steps == 200


# ------------------------------------------------------------------------------------------------- Taxi
def test_taxi_starts_with_passenger_aboard_near_the_destination():
    env = gym.make("rllib_factored/SimpleTaxi-v0", max_distance=2)
    starts = set()
    for seed in range(60):
        obs, _ = env.reset(seed=seed)
        row, col, passenger, dest = obs.astype(int)
        assert passenger == IN_TAXI
        assert 1 <= env.unwrapped.distance[dest, row, col] <= 2
        starts.add((row, col, dest))
    assert len(starts) > 10  # starts are drawn, not fixed
    with pytest.raises(ValueError, match="max_distance must be in 1..8, got 0"):
        gym.make("rllib_factored/SimpleTaxi-v0", max_distance=0)


def test_taxi_follows_taxi_v3_rules():
    env = gym.make("rllib_factored/SimpleTaxi-v0").unwrapped
    ref = TaxiEnv()
    rng = np.random.default_rng(0)
    for _ in range(300):
        state = (int(rng.integers(5)), int(rng.integers(5)), int(rng.integers(5)), int(rng.integers(4)))
        action = int(rng.integers(6))
        env.taxi.s = ref.s = ref.encode(*state)
        obs, reward, terminated, _, info = env.step(action)
        s, r, t, _, _ = ref.step(action)
        assert tuple(obs.astype(int)) == tuple(ref.decode(s)) and reward == r and terminated == t
        assert info["reward_components"].tolist() == [r]


def test_taxi_shortest_path_delivers_within_max_distance():
    env = gym.make("rllib_factored/SimpleTaxi-v0", max_distance=4).unwrapped

    def cell_after(move):
        ((_, s, _, _),) = env.taxi.P[env.taxi.s][move]
        return tuple(env.taxi.decode(s))[:2]

    for seed in range(10):
        obs, _ = env.reset(seed=seed)
        total, moves = 0.0, 0
        row, col, _, dest = obs.astype(int)
        while env.distance[dest, row, col] > 0:
            move = next(m for m in range(4) if env.distance[dest][cell_after(m)] < env.distance[dest, row, col])
            obs, reward, _, _, _ = env.step(move)
            row, col, _, dest = obs.astype(int)
            total, moves = total + reward, moves + 1
        obs, reward, terminated, _, _ = env.step(5)  # drop-off at the destination
        assert terminated and reward == 20 and 1 <= moves <= 4 and total + reward == 20 - moves


# ------------------------------------------------------------------------------------ joint discrete action
def test_joint_action_round_trip_and_same_steps():
    env = make_env("rllib_factored/BitFlip-v0", {"n_bits": 3, "joint_action": True})
    plain = gym.make("rllib_factored/BitFlip-v0", n_bits=3)
    assert env.action_space.n == 8 and env.nvec == (2, 2, 2)
    assert [env.reverse_action(env.action(a)) for a in range(8)] == list(range(8))
    assert env.action(6).tolist() == [1, 1, 0]  # C order: the first component is the most significant
    env.reset(seed=4), plain.reset(seed=4)
    for joint in [5, 0, 3, 7]:
        a, b = env.step(joint), plain.step(env.action(joint))
        assert np.array_equal(a[0], b[0]) and a[1:4] == b[1:4]
    assert env.factored_graph("policy") == plain.unwrapped.factored_graph("policy")
    with pytest.raises(ValueError, match="needs a 1-D MultiDiscrete action space"):
        JointDiscreteAction(gym.make("CartPole-v1"))
    with pytest.raises(ValueError, match="'joint_action' must be true or false"):
        make_env("rllib_factored/BitFlip-v0", {"joint_action": "yes"})


@pytest.mark.parametrize("env_id, kwargs", [(i, k) for i, k in DISCRETE.items() if "Taxi" not in i])
def test_gym_make_takes_joint_action_and_the_joint_env_passes_check_env(env_id, kwargs):
    env = gym.make(env_id, **kwargs, joint_action=True)
    components = gym.make(env_id, **kwargs).action_space
    n = int(np.prod(components.nvec))
    assert env.action_space == gym.spaces.Discrete(n) and env.spec.kwargs["joint_action"] is True
    joint = env.get_wrapper_attr("codec")
    env.reset(seed=0)
    for a in range(min(n, 5)):  # every step the wrapper decodes is one the components' env takes
        assert components.contains(joint.decode(a))
        env.step(a)
    inner = env
    while not isinstance(inner, JointDiscreteAction):  # inside gym.make's own wrappers
        inner = inner.env
    check_env(inner, skip_render_check=True)
    check_env(make_env(env_id, {**kwargs, "joint_action": True}), skip_render_check=True)
    with pytest.raises(ValueError, match="joint_action must be true or false, got 'yes'"):
        gym.make(env_id, **kwargs, joint_action="yes")


def test_the_joint_action_codec_is_c_order_in_every_direction():
    codec = JointActionCodec([2, 3, 4])
    table = codec.table()
    assert codec.size == 24 and table.shape == (24, 3) and table[7].tolist() == [0, 1, 3]
    assert [codec.encode(row) for row in table] == list(range(24))
    assert np.array_equal(codec.encode(table), np.arange(24)) and np.array_equal(codec.decode(np.arange(24)), table)
    assert table.tolist() == [list(t) for t in itertools.product(range(2), range(3), range(4))]
    assert JointActionCodec([2] * 64).size == 2 ** 64  # exact: no int64 overflow in the count
    with pytest.raises(ValueError, match="at least one value each"):
        JointActionCodec([2, 0])


def test_multicartpole_simulate_is_step_in_a_batch():
    env = gym.make("rllib_factored/MultiCartPole-v0", num_cartpoles=3).unwrapped
    rng = np.random.default_rng(0)
    obs_rows, action_rows, expected = [], [], []
    for seed in range(6):
        obs, _ = env.reset(seed=seed)
        for _ in range(int(rng.integers(0, 40))):  # some states with fallen cartpoles
            obs, *_ = env.step(rng.integers(0, 2, 3))
        env.state = obs.reshape(3, 4).T.astype(np.float64)  # what simulate sees: the observation
        env.upright = env._within(env.state)
        action = rng.integers(0, 2, 3)
        nxt, reward, terminated, _, _ = env.step(action)
        obs_rows.append(obs), action_rows.append(action), expected.append((nxt, reward, terminated))
    nxt, reward, terminated = env.simulate(np.array(obs_rows), np.array(action_rows))
    for k, (n, r, t) in enumerate(expected):
        np.testing.assert_allclose(nxt[k], n, atol=1e-6)
        assert reward[k] == pytest.approx(r) and terminated[k] == t
