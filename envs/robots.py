"""PyBullet HalfCheetah, Ant and Humanoid (paper §8.3, appendix A.4) with per-joint factored policy graphs.

The physics is pybullet-envs-gymnasium's (the maintained gymnasium port of ``pybullet_envs``). Every robot's
observation is laid out the same way (``WalkerBase.calc_state``):

    obs[0:8]            global: height, sin/cos of the angle to the target, 3 body velocities, roll, pitch
    obs[8+2k], [9+2k]   joint k: position scaled to [-1, 1], 0.1 x angular velocity
    obs[8+2J+f]         foot f's ground contact (``robot.foot_list`` order)

and action k drives joint k (``robot.ordered_joints`` order). :class:`RobotLayout` writes this down per robot,
with each joint's limb and each foot's limb. Graph kinds:

``policy``       action k <- global, joint k, the foot contacts of its limb (the paper's graph)
``policy_limb``  action k <- global, every joint of its limb, the foot contacts of its limb

Both declare their weight sharing (the ``shared`` mode): the same joint of mirrored limbs (``symmetric``:
Ant's four legs, Humanoid's legs and arms) shares one sub-network, or, in ``policy_limb``, mirrored limbs
share one; every other joint (HalfCheetah's, Humanoid's abdomen) has its own.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

from pybullet_envs_gymnasium.gym_locomotion_envs import AntBulletEnv, HalfCheetahBulletEnv, HumanoidBulletEnv

from rllib_factored.envs.base import FactoredEnv
from rllib_factored.graphs.graph import FactoredGraph

N_GLOBAL = 8


@dataclass(frozen=True)
class RobotLayout:
    """Joint names in action order, grouped by limb, and foot names in contact order with their limbs."""

    limbs: dict[str, tuple[str, ...]]
    feet: dict[str, str]  # foot (contact) name -> limb, in robot.foot_list order
    symmetric: tuple[tuple[str, ...], ...] = ()  # limbs that mirror each other, joint for joint

    @property
    def joints(self) -> tuple[str, ...]:
        return tuple(j for joints in self.limbs.values() for j in joints)

    @property
    def n_obs(self) -> int:
        return N_GLOBAL + 2 * len(self.joints) + len(self.feet)

    def limb_of(self, joint: str) -> str:
        return next(limb for limb, joints in self.limbs.items() if joint in joints)

    def policy_graph(self, whole_limb: bool = False) -> FactoredGraph:
        inputs = {"global": list(range(N_GLOBAL))}
        inputs.update({f"joint_{j}": [N_GLOBAL + 2 * k, N_GLOBAL + 2 * k + 1] for k, j in enumerate(self.joints)})
        first_contact = N_GLOBAL + 2 * len(self.joints)
        inputs.update({f"contact_{f}": [first_contact + i] for i, f in enumerate(self.feet)})
        parents = {}
        for j in self.joints:
            limb = self.limb_of(j)
            joints = self.limbs[limb] if whole_limb else (j,)
            contacts = [f"contact_{f}" for f, foot_limb in self.feet.items() if foot_limb == limb]
            parents[f"action_{j}"] = ["global", *(f"joint_{o}" for o in joints), *contacts]
        return FactoredGraph(inputs, {f"action_{j}": [k] for k, j in enumerate(self.joints)}, parents,
                             sharing=self.sharing(whole_limb))

    def sharing(self, whole_limb: bool = False) -> dict[str, list[str]]:
        """Per joint: the k-th joints of mirrored limbs share; per limb: the mirrored limbs share."""
        classes = {}
        for limbs in self.symmetric:
            if whole_limb:
                classes["_".join(limbs)] = [f"action_{j}" for limb in limbs for j in self.limbs[limb]]
            else:
                for joints in zip(*(self.limbs[limb] for limb in limbs)):
                    classes["_".join(joints)] = [f"action_{j}" for j in joints]
        return classes


HALF_CHEETAH = RobotLayout(
    limbs={"back_leg": ("bthigh", "bshin", "bfoot"), "front_leg": ("fthigh", "fshin", "ffoot")},
    feet={"ffoot": "front_leg", "fshin": "front_leg", "fthigh": "front_leg",  # every link touches the ground
          "bfoot": "back_leg", "bshin": "back_leg", "bthigh": "back_leg"})
ANT = RobotLayout(
    limbs={"front_left_leg": ("hip_1", "ankle_1"), "front_right_leg": ("hip_2", "ankle_2"),
           "left_back_leg": ("hip_3", "ankle_3"), "right_back_leg": ("hip_4", "ankle_4")},
    feet={"front_left_foot": "front_left_leg", "front_right_foot": "front_right_leg",
          "left_back_foot": "left_back_leg", "right_back_foot": "right_back_leg"},
    symmetric=(("front_left_leg", "front_right_leg", "left_back_leg", "right_back_leg"),))
HUMANOID = RobotLayout(
    limbs={"abdomen": ("abdomen_z", "abdomen_y", "abdomen_x"),
           "right_leg": ("right_hip_x", "right_hip_z", "right_hip_y", "right_knee"),
           "left_leg": ("left_hip_x", "left_hip_z", "left_hip_y", "left_knee"),
           "right_arm": ("right_shoulder1", "right_shoulder2", "right_elbow"),
           "left_arm": ("left_shoulder1", "left_shoulder2", "left_elbow")},
    feet={"right_foot": "right_leg", "left_foot": "left_leg"},
    symmetric=(("right_leg", "left_leg"), ("right_arm", "left_arm")))


class _FactoredRobot(FactoredEnv):
    layout: RobotLayout
    graph_kinds = ("policy", "policy_limb")
    # "human" opens PyBullet's GUI, which waits forever without a display: only what works headless is declared
    metadata = {"render_modes": ["rgb_array"], "render_fps": 60}

    def __init__(self, render_mode: str | None = None, **kwargs):
        if render_mode == "human" and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            raise ValueError(f"{type(self).__name__}: render_mode 'human' opens PyBullet's GUI and needs a display "
                             f"(no DISPLAY here); use render_mode 'rgb_array' (rllib evaluate --video)")
        super().__init__(render_mode=render_mode, **kwargs)

    def _policy_graph(self) -> FactoredGraph:
        return self.layout.policy_graph()

    def _policy_limb_graph(self) -> FactoredGraph:
        return self.layout.policy_graph(whole_limb=True)


class HalfCheetahEnv(_FactoredRobot, HalfCheetahBulletEnv):
    layout = HALF_CHEETAH


class AntEnv(_FactoredRobot, AntBulletEnv):
    layout = ANT


class HumanoidEnv(_FactoredRobot, HumanoidBulletEnv):
    layout = HUMANOID
