"""The robots' observation layout, written down in envs/robots.py, checked against PyBullet itself."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import rllib_factored  # noqa: F401
from rllib_factored.envs.robots import N_GLOBAL

ROBOTS = ["rllib_factored/HalfCheetahBullet-v0", "rllib_factored/AntBullet-v0", "rllib_factored/HumanoidBullet-v0"]


@pytest.fixture(scope="module", params=ROBOTS)
def robot_env(request):
    env = gym.make(request.param)
    env.reset(seed=0)
    yield env.unwrapped
    env.close()


def actuated_chain(env, link: int) -> list[str]:
    """The actuated joints met walking from a link up to the robot's root (PyBullet joint i moves link i)."""
    p, body = env._p, env.robot.ordered_joints[0].bodies[env.robot.ordered_joints[0].bodyIndex]
    actuated, chain = set(env.layout.joints), []
    while link >= 0:
        info = p.getJointInfo(body, link)
        if info[1].decode() in actuated:
            chain.append(info[1].decode())
        link = info[16]
    return chain


def test_joints_feet_and_sizes_match_the_robot(robot_env):
    layout, robot = robot_env.layout, robot_env.robot
    assert [j.joint_name for j in robot.ordered_joints] == list(layout.joints)
    assert list(robot.foot_list) == list(layout.feet)
    assert robot_env.observation_space.shape == (layout.n_obs,)
    assert robot_env.action_space.shape == (len(layout.joints),)


def test_joint_k_is_obs_8_plus_2k(robot_env):
    robot, n = robot_env.robot, len(robot_env.layout.joints)
    for k, joint in enumerate(robot.ordered_joints):
        before = robot.calc_state()[N_GLOBAL:N_GLOBAL + 2 * n]
        pos, vel = joint.current_position()
        joint.reset_current_position(pos + 0.05, vel + 3.0)
        after = robot.calc_state()[N_GLOBAL:N_GLOBAL + 2 * n]
        joint.reset_current_position(pos, vel)
        assert np.flatnonzero(before != after).tolist() == [2 * k, 2 * k + 1], joint.joint_name


def test_limbs_are_kinematic_chains_and_feet_end_them(robot_env):
    layout, robot = robot_env.layout, robot_env.robot
    index = {j.joint_name: j.jointIndex for j in robot.ordered_joints}
    for limb, joints in layout.limbs.items():
        tip = max(joints, key=lambda j: len(actuated_chain(robot_env, index[j])))
        assert set(actuated_chain(robot_env, index[tip])[:len(joints)]) == set(joints), limb
    for foot, limb in layout.feet.items():
        assert actuated_chain(robot_env, robot.parts[foot].bodyPartIndex)[0] in layout.limbs[limb], foot


def test_graphs_fit_the_spaces(robot_env):
    n_obs, n_act = robot_env.observation_space.shape[0], robot_env.action_space.shape[0]
    paper = robot_env.factored_graph("policy").check_sizes(n_obs, n_act)
    limb = robot_env.factored_graph("policy_limb").check_sizes(n_obs, n_act)
    assert (paper.mask() <= limb.mask()).all() and limb.mask().sum() > paper.mask().sum()
    assert paper.mask()[:, :N_GLOBAL].all()  # every action sees the global features
    joint_part = paper.mask()[:, N_GLOBAL:N_GLOBAL + 2 * n_act]
    assert np.array_equal(joint_part, np.repeat(np.eye(n_act), 2, axis=1))  # and its own joint only
    with pytest.raises(ValueError, match="no 'transition' factored graph"):
        robot_env.factored_graph("transition")


@pytest.mark.parametrize("env_id", ROBOTS)
def test_check_env(env_id):
    env = gym.make(env_id)
    assert env.spec.max_episode_steps == 1000
    check_env(env.unwrapped, skip_render_check=True)
    env.close()
    # with its render check too: it makes the env in every declared render mode, and PyBullet's "human" GUI
    # waited forever without a display; only rgb_array is declared, and it draws a frame headless
    drawn = gym.make(env_id, render_mode="rgb_array")
    check_env(drawn.unwrapped)
    drawn.reset(seed=0)
    frame = drawn.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.std() > 0
    drawn.close()


def test_human_rendering_without_a_display_is_a_named_error(monkeypatch):
    from rllib_factored.envs.robots import AntEnv

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(ValueError, match="render_mode 'human' opens PyBullet's GUI and needs a display"):
        AntEnv(render_mode="human")
