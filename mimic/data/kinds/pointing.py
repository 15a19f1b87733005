"""The ``pointing`` kind (and the CAD-120 import, which shares its skeleton): names of every vector.

``observation.skeleton`` is the 15-joint Kinect skeleton (OpenNI order, metres in the camera frame)
flattened joint by joint as ``<joint>_x, <joint>_y, <joint>_z``; ``goal_positions`` the candidate
goals ``goal<g>_x .. goal<g>_z``; ``observation.eef_pos`` the robot's end effector.
"""

from __future__ import annotations

KINECT_JOINTS = (
    "head", "neck", "torso", "left_shoulder", "left_elbow", "right_shoulder", "right_elbow",
    "left_hip", "left_knee", "right_hip", "right_knee", "left_hand", "right_hand", "left_foot", "right_foot",
)  # fmt: skip
N_GOALS = 10  # candidate goals (balls) per layout, thesis §3.4
SKELETON_NAMES = [f"{j}_{a}" for j in KINECT_JOINTS for a in "xyz"]
GOAL_NAMES = [f"goal{g}_{a}" for g in range(N_GOALS) for a in "xyz"]
EEF_NAMES = ["eef_x", "eef_y", "eef_z"]
