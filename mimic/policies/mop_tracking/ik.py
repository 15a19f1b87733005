"""Mop-head waypoints → UR10e joint trajectory by pinocchio IK (thesis §4.2.1).

Each waypoint is the human's tracked mop-head floor position ``(x, y)`` mapped into the robot's
box (world frame, m). The target pose of the mop's universal-joint frame is then fully defined as
in the thesis: that ``(x, y)``, a fixed height :data:`~mimic.robots.ur10e_scene.MOP_JOINT_HEIGHT_M`
and a fixed orientation (handle tilted :data:`~mimic.robots.ur10e_scene.MOP_TILT_RAD` from
vertical). IK (damped least squares on the 6-D pose error, mimic.robots.kinematics) runs with the
arm's joint limits restricted from ±2π to ±π (the thesis's fix for IK's multiple solutions),
the passive mop joints held at 0, starting from the fixed home posture, each waypoint warm-started
from the previous solution; a waypoint that fails from there is retried from home.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import pinocchio as pin

from mimic.robots.kinematics import Kinematics
from mimic.robots.ur10e_kinematics import MOP_JOINT_FRAME, arm_joint_indices, ur10e_kinematics
from mimic.robots.ur10e_scene import MOP_JOINT_HEIGHT_M, MOP_TILT_RAD, mop_rotation_world

IK_LIMIT_RAD = np.pi  # thesis: joint limits restricted from ±2π to ±π


@dataclass(frozen=True)
class WaypointIK:
    q_rad: np.ndarray  # (N, 6) arm joint trajectory
    success: np.ndarray  # (N,) bool: pose reached within tolerance
    pos_err_m: np.ndarray  # (N,) position error of the mop-joint frame at the solution


@lru_cache(maxsize=1)
def restricted_kinematics() -> Kinematics:
    """The UR10e+mop kinematics with the arm's limits restricted to ±π."""
    kin = copy.copy(ur10e_kinematics())
    kin.data = kin.model.createData()
    kin.lower_rad, kin.upper_rad = kin.lower_rad.copy(), kin.upper_rad.copy()
    idx = arm_joint_indices()
    kin.lower_rad[idx], kin.upper_rad[idx] = -IK_LIMIT_RAD, IK_LIMIT_RAD
    return kin


def waypoint_pose(
    xy_world_m: np.ndarray, height_m: float = MOP_JOINT_HEIGHT_M, tilt_rad: float = MOP_TILT_RAD
) -> pin.SE3:
    """Target pose of the mop-joint frame for one floor waypoint (fixed height and orientation)."""
    x, y = np.asarray(xy_world_m, dtype=float)
    return pin.SE3(mop_rotation_world(tilt_rad), np.array([x, y, height_m]))


def solve_waypoints(
    xy_world_m: np.ndarray,
    q_home_rad: np.ndarray,
    *,
    height_m: float = MOP_JOINT_HEIGHT_M,
    tilt_rad: float = MOP_TILT_RAD,
    max_iters: int = 100,
) -> WaypointIK:
    """IK for every waypoint ``xy_world_m`` (N, 2) from ``q_home_rad`` (6,); see the module doc."""
    kin = restricted_kinematics()
    idx = arm_joint_indices()
    q_home = np.zeros(kin.nq)
    q_home[idx] = q_home_rad
    q = q_home.copy()
    out_q, ok, err = [], [], []
    for xy in np.asarray(xy_world_m, dtype=float).reshape(-1, 2):
        target = waypoint_pose(xy, height_m, tilt_rad)
        res = kin.ik(
            target, MOP_JOINT_FRAME, q, joints=idx, max_iters=max_iters, tol_pos_m=1e-4, tol_rot_rad=1e-3
        )
        if not res.success:
            retry = kin.ik(target, MOP_JOINT_FRAME, q_home, joints=idx, max_iters=2 * max_iters)
            res = retry if retry.pos_err_m < res.pos_err_m else res
        q = res.q_rad
        out_q.append(q[idx].copy())
        ok.append(res.success)
        err.append(res.pos_err_m)
    return WaypointIK(np.array(out_q), np.array(ok), np.array(err))
