"""Pinocchio kinematics of the UR10e + mop, built from the assembled scene MJCF.

pinocchio's MJCF parser reads the first body tree of ``<worldbody>`` but places its root at the
origin (it drops the root body's ``pos``/``quat``); :func:`ur10e_kinematics` puts the robot base
back on the pedestal by prepending ``T_world_base`` to every placement attached to the universe,
so pinocchio's world frame is MuJoCo's world frame (a test compares both FKs).

Joints (pinocchio order = MJCF order): the six arm joints ``robot0_<name>`` then the passive mop
joints ``gripper0_head_pitch``, ``gripper0_head_roll``. Frames (bodies; pinocchio misplaces MJCF sites of fixed
child bodies, so only body frames are used): ``robot0_right_hand`` (tool flange), ``gripper0_eef``
(universal-joint centre, the IK target), ``gripper0_pad_bottom`` (the pad's bottom centre).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pinocchio as pin

from mimic.robots.kinematics import Kinematics
from mimic.robots.ur10e_models import ROBOT_PREFIX, base_pose_world, scene_mjcf_path
from mimic.robots.ur10e_scene import ARM_JOINTS

FLANGE_FRAME = "robot0_right_hand"
MOP_JOINT_FRAME = "gripper0_eef"  # body at the universal-joint centre (site gripper0_mop_joint)
MOP_HEAD_FRAME = "gripper0_pad_bottom"  # body at the pad's bottom centre (site gripper0_mop_head)


def _with_base_pose(model: pin.Model, T_world_base: pin.SE3) -> pin.Model:
    for j in range(1, model.njoints):
        if model.parents[j] == 0:
            model.jointPlacements[j] = T_world_base * model.jointPlacements[j]
    for frame in model.frames:
        if frame.parentJoint == 0 and frame.name != "universe":
            frame.placement = T_world_base * frame.placement
    return model


@lru_cache(maxsize=1)
def ur10e_kinematics() -> Kinematics:
    """Kinematics of arm + mop in the world frame (nq = 8: 6 arm joints, 2 passive mop joints)."""
    pos, quat_wxyz = base_pose_world()
    w, x, y, z = quat_wxyz
    T_world_base = pin.SE3(pin.Quaternion(w, x, y, z).toRotationMatrix(), pos)
    model = _with_base_pose(pin.buildModelFromMJCF(str(scene_mjcf_path())), T_world_base)
    return Kinematics(model)


def arm_joint_indices() -> np.ndarray:
    """Indices of the six arm joints in pinocchio's ``q``."""
    return ur10e_kinematics().joint_indices([ROBOT_PREFIX + j for j in ARM_JOINTS])
