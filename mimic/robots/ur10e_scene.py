"""Named constants of the UR10e mopping scene (frames, box corners, home posture), robosuite-free."""

from __future__ import annotations

import numpy as np

ARM_JOINTS = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)
MOP_JOINTS = ("head_pitch", "head_roll")  # passive 2-DoF head joint
VEL_LIMITS_RAD_S = np.deg2rad([120.0, 120.0, 180.0, 180.0, 180.0, 180.0])  # UR10e datasheet
TORQUE_LIMITS_NM = np.array([330.0, 330.0, 150.0, 56.0, 56.0, 56.0])  # UR10e datasheet
# The yellow box's inner corners on the floor (world frame, m): 4 ft across (y) x 3 ft deep (x),
# in the order near-left, near-right, far-right, far-left as seen from the robot (x forward).
# Where the stand goes: with the fixed 40° handle the flange is 0.71 m behind the mop head, so a
# near edge at 0.70 m put the flange over the shoulder-pan axis where the demonstrators start
# (IK failed for 35-45 % of the turning motions' frames, pan speeds beyond the limit). At 0.90 m
# the mop head reaches 97 % of the box (a 19 x 25 grid; out of reach: the far corners and the first
# 2 cm at the near-edge middle; 92 % at 0.70 m) and 100 % of 16 demonstrations' paths (docs/mop.md).
BOX_NEAR_X_M, BOX_DEPTH_M, BOX_WIDTH_M = 0.90, 0.9144, 1.2192
BOX_CORNERS_WORLD_M = np.array(
    [
        [BOX_NEAR_X_M, BOX_WIDTH_M / 2, 0.0],
        [BOX_NEAR_X_M, -BOX_WIDTH_M / 2, 0.0],
        [BOX_NEAR_X_M + BOX_DEPTH_M, -BOX_WIDTH_M / 2, 0.0],
        [BOX_NEAR_X_M + BOX_DEPTH_M, BOX_WIDTH_M / 2, 0.0],
    ]
)
# The mop's working orientation (the tracking baseline's "fixed orientation"): the handle tilted
# MOP_TILT_RAD from vertical, leaning back towards the robot, the pad's long side across (world y).
MOP_TILT_RAD = 0.70
MOP_JOINT_HEIGHT_M = 0.035  # joint centre above the floor when mopping (pad 5 mm into the soft contact)
# Home posture: elbow up, mop joint centre at the box centre 0.10 m above the floor (pad 6 cm up),
# handle at MOP_TILT_RAD (solved once with pinocchio IK; a test checks it).
HOME_Q_RAD = np.array([-0.30855, -1.1286, 1.97752, 0.04561, 1.37389, -0.23911])
HOME_MOP_JOINT_POS_M = np.array([1.3572, 0.0, 0.10])


def mop_rotation_world(tilt_rad: float = MOP_TILT_RAD) -> np.ndarray:
    """Rotation matrix (3, 3) of the mop-joint frame: z along the handle towards the head
    (forward and down), x across (world +y), y = z × x."""
    z = np.array([np.sin(tilt_rad), 0.0, -np.cos(tilt_rad)])
    x = np.array([0.0, 1.0, 0.0])
    return np.column_stack([x, np.cross(z, x), z])
