"""IK reaches the mop-head waypoints with the thesis's ±π limits, from the fixed home posture."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from mimic.policies.mop_tracking.ik import IK_LIMIT_RAD, restricted_kinematics, solve_waypoints, waypoint_pose
from mimic.policies.mop_tracking.pipeline import waypoints_world, world_to_uv
from mimic.robots.ur10e_kinematics import MOP_JOINT_FRAME, ur10e_kinematics
from mimic.robots.ur10e_scene import HOME_Q_RAD, MOP_JOINT_HEIGHT_M, mop_rotation_world


def test_ik_reaches_waypoints_across_the_box() -> None:
    t = np.linspace(0, 2 * np.pi, 120)
    uv = np.stack([0.5 + 0.2 * np.sin(t), 0.35 * np.sin(2 * t)], axis=1)  # a figure eight in the box
    xy = waypoints_world(uv)
    res = solve_waypoints(xy, HOME_Q_RAD)
    assert res.success.all()
    assert np.all(np.abs(res.q_rad) <= IK_LIMIT_RAD + 1e-9)
    kin = ur10e_kinematics()
    for q, p in zip(res.q_rad, xy, strict=True):
        T = kin.fk_se3(np.concatenate([q, [0.0, 0.0]]), MOP_JOINT_FRAME)
        np.testing.assert_allclose(T.translation, [p[0], p[1], MOP_JOINT_HEIGHT_M], atol=2e-4)
        assert np.linalg.norm(pin.log3(T.rotation.T @ mop_rotation_world())) < 2e-3
    assert np.abs(np.diff(res.q_rad, axis=0)).max() < 0.3  # one continuous branch, no flips


def test_restricted_limits_leave_the_shared_model_alone() -> None:
    kin = restricted_kinematics()
    assert kin.upper_rad[:6].max() == np.pi
    assert ur10e_kinematics().upper_rad[:6].max() > 6.0  # the ±2π datasheet limits are untouched


def test_waypoint_pose_and_frame_conversion() -> None:
    T = waypoint_pose(np.array([1.0, -0.2]))
    np.testing.assert_allclose(T.translation, [1.0, -0.2, MOP_JOINT_HEIGHT_M])
    uv = np.array([[0.1, 0.2], [0.8, -0.5]])
    np.testing.assert_allclose(world_to_uv(waypoints_world(uv)), uv)


def test_unreachable_waypoint_is_reported_not_hidden() -> None:
    res = solve_waypoints(np.array([[3.0, 0.0]]), HOME_Q_RAD)  # 3 m away: beyond the UR10e + mop
    assert not res.success[0] and res.pos_err_m[0] > 0.3


def test_the_stand_is_placed_so_that_the_mop_reaches_the_box() -> None:
    """With the fixed 40° handle the flange trails the mop head by 0.71 m; the box must not put the
    flange over the shoulder-pan axis where the demonstrators start (the near-edge middle)."""
    us, vs = np.linspace(0.02, 0.89, 10), np.linspace(-0.59, 0.59, 13)
    ok = np.array(
        [solve_waypoints(waypoints_world(np.stack([np.full(13, u), vs], 1)), HOME_Q_RAD).success for u in us]
    )
    assert ok.mean() >= 0.94  # out of reach: the far corners, the tape's last cm at the near middle
    assert ok[(us > 0.1) & (us < 0.85)].all()  # where the demonstrators start and mop, entirely
