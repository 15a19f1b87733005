"""The ``cad120`` kind: Cornell CAD-120 sub-activity segments as goal trajectories (thesis ch. 3).

One episode per labelled sub-activity segment, at the skeleton files' 30 Hz. ``observation.eef_pos``
is the tracked hand (``hand_x .. hand_z``, metres), ``observation.skeleton`` the 15-joint Kinect
skeleton (:data:`mimic.data.kinds.pointing.SKELETON_NAMES`), ``goal_positions`` the video's candidate
goals (the objects, ``goal<g>_x .. goal<g>_z``, zero-padded to ``MAX_GOALS``), ``goal_classes``
their object classes (``-1`` for padding), ``n_goals`` how many are real, ``goal_index`` the one
reached, ``sub_activity`` the index into :data:`SUB_ACTIVITIES`, ``layout`` 0 (train) or 1 (test).
Written by :mod:`mimic.data.importers.cad120`; read by the goal-ioc policies and evaluation.
"""

from __future__ import annotations

from typing import Any

from mimic.data.kinds.pointing import SKELETON_NAMES
from mimic.data.spec import scalar, vector

KIND = "cad120"
FPS = 30  # frames per second of CAD-120's skeleton files
SUB_ACTIVITIES = (
    "reaching",
    "moving",
    "pouring",
    "eating",
    "drinking",
    "opening",
    "placing",
    "closing",
    "cleaning",
    "null",
)
MAX_GOALS = 40  # candidate goals per video (zero-padded; ``n_goals`` says how many are real)
HAND_NAMES = ["hand_x", "hand_y", "hand_z"]
GOAL_NAMES = [f"goal{g}_{a}" for g in range(MAX_GOALS) for a in "xyz"]
GOAL_CLASS_NAMES = [f"goal{g}_class" for g in range(MAX_GOALS)]


def features() -> dict[str, dict[str, Any]]:
    """The LeRobot features of the kind (every dimension named)."""
    return {
        "observation.eef_pos": vector(HAND_NAMES),
        "observation.skeleton": vector(SKELETON_NAMES),
        "goal_index": scalar("goal_index"),
        "goal_positions": vector(GOAL_NAMES),
        "goal_classes": vector(GOAL_CLASS_NAMES, dtype="int64"),
        "n_goals": scalar("n_goals"),
        "sub_activity": scalar("sub_activity"),
        "layout": scalar("layout"),
    }
