"""Baxter's kinematic description: robosuite's own ``robot.xml``, loaded by pinocchio.

One kinematic source of truth: MuJoCo simulates robosuite's Baxter MJCF and pinocchio reads the
*same file*. Joint names follow Baxter's SDK (``s0 s1 e0 e1 w0 w1 w2`` per arm); the hand frames
are ``right_hand`` / ``left_hand`` (bodies in the MJCF, 0.11355 m beyond the wrist).
"""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from mimic.errors import MimicError, UnknownNameError
from mimic.robots.kinematics import IKResult, Kinematics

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


# The habitual elbow posture (rad, s0 s1 e0 e1 w0 w1 w2): Baxter SDK's "untucked" arm pose
# (``tuck_arms.py``), elbow raised and out, which keeps the upper arm clear of the torso and pedestal
# when the hand works low in front of the robot. The IK nullspace rest posture of the simulated
# trainer (:mod:`mimic.sources.vive_trainer`) and of the task-space correspondence policies.
REST_RAD = {
    "right": np.array([-0.08, -1.0, 1.19, 1.94, -0.67, 1.03, 0.50]),
    "left": np.array([0.08, -1.0, -1.19, 1.94, 0.67, 1.03, -0.50]),
}
POSTURE_REST_GAIN = 0.3  # nullspace gain per DLS step (the settled posture does not depend on it)
POSTURE_MAX_ITERS = 150
POSTURE_SETTLE_RAD = 1e-4  # a step smaller than this ends the solve: the posture has settled
R_MAX = (
    0.92  # soft saturation of Baxter's reach fraction in :func:`hand_target` (no straight-arm singularity)
)


def rest_q(arm: str, arm_q_rad: np.ndarray | None = None) -> np.ndarray:
    """Full 14-joint configuration: ``arm_q_rad`` (default :data:`REST_RAD`) on ``arm``, neutral elsewhere."""
    kin = baxter_kinematics()
    q = neutral_q()
    q[kin.joint_indices(joint_names(arm))] = REST_RAD[arm] if arm_q_rad is None else arm_q_rad
    return q


def posture_ik_options(arm: str, q_rest: np.ndarray | None = None) -> dict[str, Any]:
    """Keyword options of :meth:`Kinematics.ik` for a settled posture IK of ``arm``.

    The nullspace pulls toward ``q_rest`` (full 14-joint vector; default :func:`rest_q`) and the solve
    iterates until the posture has settled on the self-motion manifold: among the postures that reach
    the hand pose, the one nearest the rest posture (locally), a function of the target.
    """
    kin = baxter_kinematics()
    return {
        "joints": kin.joint_indices(joint_names(arm)),
        "q_rest_rad": rest_q(arm) if q_rest is None else q_rest,
        "rest_gain": POSTURE_REST_GAIN,
        "max_iters": POSTURE_MAX_ITERS,
        "tol_pos_m": 1e-3,
        "tol_rot_rad": 1e-2,
        "null_tol_rad": POSTURE_SETTLE_RAD,
    }


def posture_ik(arm: str, target: Any, q_start: np.ndarray, q_rest: np.ndarray | None = None) -> IKResult:
    """Settled posture IK from ``q_start``; when that fails, also from the rest posture (the better kept:
    reaching the target first, then nearer the rest posture). Full 14-joint vectors in and out."""
    kin = baxter_kinematics()
    kw = posture_ik_options(arm, q_rest)
    idx, rest = kw["joints"], kw["q_rest_rad"]
    res = kin.ik(target, hand_frame(arm), q_start, **kw)
    if res.success:
        return res
    other = kin.ik(target, hand_frame(arm), rest, **kw)

    def preference(r: IKResult) -> tuple[bool, float]:
        return (not r.success, float(np.linalg.norm(r.q_rad[idx] - rest[idx])))

    return min((res, other), key=preference)


@dataclass(frozen=True)
class BaxterArmGeometry:
    """Baxter's shoulder (``s1`` joint, base frame), reach and starting hand orientation, per arm."""

    shoulder_m: np.ndarray  # (3,)
    reach_m: float  # s1 → hand with the arm straight
    R_hand0: np.ndarray  # (3, 3) hand orientation at the neutral posture


@lru_cache(maxsize=2)
def baxter_arm_geometry(arm: str) -> BaxterArmGeometry:
    kin = baxter_kinematics()
    q = neutral_q()
    shoulder = kin.fk(q, f"{arm}_lower_shoulder")[0]
    q_straight = q.copy()
    q_straight[kin.joint_indices(joint_names(arm))] = 0.0
    reach = float(np.linalg.norm(kin.fk(q_straight, hand_frame(arm))[0] - shoulder))
    R0 = kin.fk_se3(q, hand_frame(arm)).rotation.copy()
    return BaxterArmGeometry(shoulder, reach, R0)


def hand_target_position(arm: str, u: np.ndarray, r_max: float = R_MAX) -> np.ndarray:
    """Baxter hand targets ``(n, 3)`` (base frame) for hand offsets ``u (n, 3)`` from a person's
    shoulder in units of their reach (body frame): the same direction from Baxter's shoulder at the
    fraction ``r_b = r_h / (1 + (r_h / r_max)^4)^(1/4)`` of Baxter's reach."""
    g = baxter_arm_geometry(arm)
    u = np.atleast_2d(u)
    r_h = np.linalg.norm(u, axis=1, keepdims=True)
    r_b = r_h / (1.0 + (r_h / r_max) ** 4) ** 0.25
    return g.shoulder_m + g.reach_m * r_b * u / np.maximum(r_h, 1e-9)
