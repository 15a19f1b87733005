"""The ``pointing`` kind (and the CAD-120 import, which shares its skeleton): names of every vector.

``observation.skeleton`` is the 15-joint Kinect skeleton (OpenNI order, metres in the camera frame)
flattened joint by joint as ``<joint>_x, <joint>_y, <joint>_z``; ``goal_positions`` the candidate
goals ``goal<g>_x .. goal<g>_z``; ``observation.eef_pos`` the robot's end effector.
"""

from __future__ import annotations

from typing import Any

import numpy as np

KINECT_JOINTS = (
    "head", "neck", "torso", "left_shoulder", "left_elbow", "right_shoulder", "right_elbow",
    "left_hip", "left_knee", "right_hip", "right_knee", "left_hand", "right_hand", "left_foot", "right_foot",
)  # fmt: skip
N_GOALS = 10  # candidate goals (balls) per layout, thesis §3.4
SKELETON_NAMES = [f"{j}_{a}" for j in KINECT_JOINTS for a in "xyz"]
GOAL_NAMES = [f"goal{g}_{a}" for g in range(N_GOALS) for a in "xyz"]
EEF_NAMES = ["eef_x", "eef_y", "eef_z"]

# -- episode schema of a goal dataset (pointing; CAD-120 writes the same columns) ---------------
LAYOUTS = ("train", "test")  # ``layout`` column: 0 = training ball layout / split, 1 = re-hung / test
MODES = ("none", "step", "sigmoid")  # ``assist_mode`` column: the recorder's assistance of each reach
EEF = "observation.eef_pos"  # (3,) hand / end-effector position, m
GOAL_INDEX = "goal_index"  # (1,) index of the true goal into the candidate goals
GOAL_POSITIONS = "goal_positions"  # (3G,) candidate goals flattened goal by goal (``GOAL_NAMES``)
LAYOUT = "layout"  # (1,) index into ``LAYOUTS``
SKELETON = "observation.skeleton"  # (45,) Kinect joints (``SKELETON_NAMES``), pointing and CAD-120
REQUIRED = (EEF, GOAL_INDEX, GOAL_POSITIONS, LAYOUT)  # columns every goal dataset has
# optional columns: pointing's operator and assistance, CAD-120's goal classes, padded goal count
OPTIONAL = ("operator_id", "assist_mode", "goal_classes", "sub_activity", "n_goals")


def goal_layout(row: Any, n_goals: int | None = None) -> np.ndarray:
    """The candidate goals (G, 3) of one ``goal_positions`` row: the first ``n_goals`` (zero-padded
    CAD-120 lists), without NaN rows."""
    goals: np.ndarray = np.asarray(row, dtype=float).reshape(-1, 3)
    if n_goals is not None:
        goals = goals[:n_goals]
    return goals[~np.isnan(goals).any(axis=1)]
