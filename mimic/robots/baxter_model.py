"""Baxter's kinematic description: robosuite's own ``robot.xml``, loaded by pinocchio.

One kinematic source of truth: MuJoCo simulates robosuite's Baxter MJCF and pinocchio reads the
*same file*. Joint names follow Baxter's SDK (``s0 s1 e0 e1 w0 w1 w2`` per arm); the hand frames
are ``right_hand`` / ``left_hand`` (bodies in the MJCF, 0.11355 m beyond the wrist).
"""

from __future__ import annotations

import importlib.util
from functools import lru_cache
from pathlib import Path

import numpy as np

from mimic.errors import MimicError, UnknownNameError
from mimic.robots.kinematics import Kinematics

ARM_JOINTS = ("s0", "s1", "e0", "e1", "w0", "w1", "w2")  # per-arm joint order (Baxter SDK)
ARMS = ("right", "left")
# A neutral, elbow-bent posture (rad) used as home and as the IK rest posture (per arm, ARM_JOINTS).
NEUTRAL_RIGHT_RAD = np.array([0.0, -0.55, 0.0, 1.28, 0.0, 0.26, 0.0])
NEUTRAL_LEFT_RAD = np.array([0.0, -0.55, 0.0, 1.28, 0.0, 0.26, 0.0])


def baxter_mjcf_path() -> Path:
    """Path of robosuite's Baxter ``robot.xml`` (the file robosuite itself simulates)."""
    spec = importlib.util.find_spec("robosuite")  # locate without importing robosuite (slow, noisy)
    if spec is None or spec.origin is None:
        raise MimicError("robosuite is not installed; run `make setup`")
    return Path(spec.origin).parent / "models" / "assets" / "robots" / "baxter" / "robot.xml"


def joint_names(arm: str) -> tuple[str, ...]:
    """Full MJCF joint names of one arm, e.g. ``right_s0``."""
    check_arm(arm)
    return tuple(f"{arm}_{j}" for j in ARM_JOINTS)


def check_arm(arm: str) -> None:
    if arm not in ARMS:
        raise UnknownNameError("arm", arm, ARMS)


def hand_frame(arm: str) -> str:
    check_arm(arm)
    return f"{arm}_hand"


@lru_cache(maxsize=1)
def baxter_kinematics() -> Kinematics:
    """Pinocchio kinematics of both Baxter arms (14 joints, MJCF order)."""
    return Kinematics.from_mjcf(baxter_mjcf_path())


def neutral_q() -> np.ndarray:
    """Full 14-joint neutral configuration in the kinematics' joint order."""
    kin = baxter_kinematics()
    q = np.zeros(kin.nq)
    q[kin.joint_indices(joint_names("right"))] = NEUTRAL_RIGHT_RAD
    q[kin.joint_indices(joint_names("left"))] = NEUTRAL_LEFT_RAD
    return q
