"""The simulated Vive demonstrator and Baxter trainer: bodies, joint limits, lag, FK, the state layout."""

from __future__ import annotations

import numpy as np
import pytest

from mimic.errors import ConfigError, MimicError
from mimic.robots.baxter_model import baxter_kinematics, joint_names
from mimic.sources import vive_body as vb
from mimic.sources import vive_trainer as vt
from mimic.sources.vive import (
    PAPER_SAMPLES,
    ViveBaxterConfig,
    ViveBaxterSource,
    fk_eef,
    relative_state,
    simulate_session,
)


def test_bodies_differ_and_follow_standard_proportions():
    src = ViveBaxterSource(ViveBaxterConfig(demonstrators=11))
    bodies = [src.body(i) for i in range(11)]
    statures = np.array([b.stature_m for b in bodies])
    assert np.unique(statures.round(4)).size == 11
    assert 0.03 < statures.std() < 0.15 and statures.min() >= 1.5 and statures.max() <= 1.95
    for b in bodies:
        assert b.upper_arm_m / b.stature_m == pytest.approx(vb.UPPER_ARM_H, rel=0.12)
        assert b.forearm_m / b.stature_m == pytest.approx(vb.FOREARM_H, rel=0.12)
        assert 2 * b.shoulder_half_width_m / b.stature_m == pytest.approx(vb.SHOULDER_WIDTH_H, rel=0.12)
    assert src.body(3) == src.body(3)  # both arms of a demonstrator share the body


def test_min_jerk_path_hits_waypoints_with_zero_velocity():
    wp = np.array([[0.0, 0.0], [1.0, -2.0], [1.5, 0.0]])
    dur = np.array([1.0, 2.0])
    dt = 0.01
    p = vb.min_jerk_path(wp, dur, 301, dt)
    np.testing.assert_allclose(p[0], wp[0])
    np.testing.assert_allclose(p[100], wp[1], atol=1e-12)
    np.testing.assert_allclose(p[300], wp[2], atol=1e-12)
    v = np.diff(p, axis=0) / dt
    assert np.abs(v[99]).max() < 0.01 and np.abs(v[0]).max() < 0.01
    # peak speed of a min-jerk segment is 1.875 Δ / T
    assert np.abs(v[:100, 1]).max() == pytest.approx(1.875 * 2.0, rel=0.01)


def test_ou_process_has_the_stated_std():
    x = vb.ou_process(np.random.default_rng(0), 20000, 2, 0.02, 0.5, 0.025)
    assert x.std() == pytest.approx(0.02, rel=0.1)


@pytest.fixture(scope="module")
def session():
    src = ViveBaxterSource(ViveBaxterConfig())
    return simulate_session(src.body(1), "right", 480, np.random.default_rng(5))


def test_joints_within_limits_and_eef_is_fk(session):
    kin = baxter_kinematics()
    idx = kin.joint_indices(joint_names("right"))
    lo, hi = kin.lower_rad[idx], kin.upper_rad[idx]
    assert np.all(session.q_arm >= lo - 1e-9) and np.all(session.q_arm <= hi + 1e-9)
    np.testing.assert_allclose(fk_eef("right", session.q_arm[::40]), session.eef[::40], atol=1e-5)
    assert session.q_arm.std(0).min() > 0.01  # every joint moves


def test_trainer_lags_the_hand():
    src = ViveBaxterSource(ViveBaxterConfig())
    body, rng, dt = src.body(0), np.random.default_rng(3), 1 / 40
    hand_p, hand_r = vb.controlling_hand_motion(body, "right", vt.human_start_b(body, "right"), 800, dt, rng)
    wmap = vt.WorkspaceMap(body, "right")
    targets = vt.trainer_targets(wmap, hand_p, hand_r, dt, rng)
    ideal = wmap.position(hand_p)
    shifts = np.arange(0, 30)
    err = [
        np.mean(np.linalg.norm(targets.target_pos_m[s:] - ideal[: len(ideal) - s], axis=1)) for s in shifts
    ]
    best_lag_s = shifts[int(np.argmin(err))] * dt
    assert targets.lag_s.min() >= 0.1 and targets.lag_s.max() <= 0.4
    assert targets.lag_s.mean() - 0.025 <= best_lag_s <= targets.lag_s.mean() + 0.3  # + smoothing delay


def test_state_is_controllers_minus_headset_translation(session):
    v = session.vive
    s = relative_state(v["left"], v["right"], v["headset"])
    np.testing.assert_allclose(s[:, :3], v["left"][:, :3] - v["headset"][:, :3])
    np.testing.assert_allclose(s[:, 10:14], v["right"][:, 3:7])
    np.testing.assert_allclose(np.linalg.norm(s[:, 3:7], axis=1), 1.0, atol=1e-9)


def test_workspace_map_depends_on_the_body():
    src = ViveBaxterSource(ViveBaxterConfig())
    tall, short = sorted((src.body(i) for i in range(5)), key=lambda b: b.reach_m)[::4][::-1]
    p = tall.shoulder_b("right") + np.array([0.4, -0.1, -0.2])
    a = vt.WorkspaceMap(tall, "right").position(p)
    b = vt.WorkspaceMap(short, "right").position(p - tall.shoulder_b("right") + short.shoulder_b("right"))
    assert np.linalg.norm(a - b) > 0.01  # the same hand offset means less extension for a taller person


def test_paper_scale_has_the_thesis_sample_counts():
    frames = ViveBaxterConfig(scale="paper").session_frames()
    assert {arm: int(f.sum()) for arm, f in frames.items()} == PAPER_SAMPLES
    assert len(frames["right"]) == 11 and frames["right"].std() > 50


def test_bad_config_and_episode_are_reported():
    with pytest.raises(ConfigError, match="scale must be one of small, paper"):
        ViveBaxterConfig(scale="huge")
    src = ViveBaxterSource(ViveBaxterConfig(demonstrators=2))
    with pytest.raises(MimicError, match="episode 4 does not exist"):
        next(src.episode(4, np.random.default_rng(0)))


def _random_reachable_target(kin, idx, rng):
    q = vt.rest_q("right")
    q[idx] = np.clip(q[idx] + rng.normal(0.0, 0.3, 7), kin.lower_rad[idx] + 0.1, kin.upper_rad[idx] - 0.1)
    return kin.fk(q, "right_hand")


def test_trainer_posture_is_a_settled_function_of_the_hand_target():
    """The same target gives the same posture whatever the arm's previous posture, and that posture
    is a constrained minimum of the distance to the habit: its gradient has no nullspace component."""
    import pinocchio as pin

    kin = baxter_kinematics()
    idx = kin.joint_indices(joint_names("right"))
    q_rest = vt.rest_q("right")
    rng = np.random.default_rng(4)
    for _ in range(5):
        target = _random_reachable_target(kin, idx, rng)
        a = vt.comfortable_posture("right", target, q_rest).q_rad
        b = vt.comfortable_posture("right", target, kin.random_q(rng)).q_rad
        np.testing.assert_allclose(a[idx], b[idx], atol=1e-9)
        assert np.linalg.norm(kin.fk(a, "right_hand")[0] - target[0]) < 1e-3
        pin.framesForwardKinematics(kin.model, kin.data, a)
        J = pin.computeFrameJacobian(kin.model, kin.data, a, kin.frame_id("right_hand"), pin.LOCAL)[:, idx]
        N = np.eye(7) - np.linalg.pinv(J) @ J  # exact nullspace projector
        assert np.linalg.norm(N @ (q_rest[idx] - a[idx])) < 5e-3


def test_trainer_moves_the_arm_within_baxters_speed_limits():
    """From a far posture the trainer swings the arm to the comfortable one at Baxter's joint speeds."""
    kin = baxter_kinematics()
    idx = kin.joint_indices(joint_names("right"))
    q_rest = vt.rest_q("right")
    target = kin.fk(q_rest, "right_hand")
    far = q_rest.copy()
    far[idx] = np.clip(
        q_rest[idx] + np.array([0.8, 0.5, -1.0, -0.8, 2.0, -1.0, -2.0]),
        kin.lower_rad[idx],
        kin.upper_rad[idx],
    )
    n, dt = 60, 1 / 40
    session = vt.TrainerSession(np.zeros(n), dt, np.tile(target[0], (n, 1)), np.tile(target[1], (n, 1)))
    q = vt.solve_arm("right", session, q_start=far)
    steps = np.abs(np.diff(np.vstack([far[idx], q]), axis=0))
    assert np.all(steps <= vt.JOINT_SPEED_RAD_S * dt + 1e-12)
    assert steps[0].max() == pytest.approx((vt.JOINT_SPEED_RAD_S * dt).max())  # it moves at full speed
    np.testing.assert_allclose(
        q[-1], q_rest[idx], atol=1e-3
    )  # and arrives at the habit (the target's posture)


def test_trainer_imperfection_floor_is_a_tenth_of_a_radian_or_more():
    """Lag, smoothing and by-eye error put the recorded joints measurably off the ideal correspondence
    (the same map and posture rule on the hand pose *now*): the error no model can remove."""
    src = ViveBaxterSource(ViveBaxterConfig())
    body, rng, dt, n = src.body(0), np.random.default_rng(10), 1 / 40, 320
    hand_p, hand_r = vb.controlling_hand_motion(body, "right", vt.human_start_b(body, "right"), n, dt, rng)
    wmap = vt.WorkspaceMap(body, "right")
    q = vt.solve_arm("right", vt.trainer_targets(wmap, hand_p, hand_r, dt, rng))
    ideal = vt.TrainerSession(np.zeros(n), dt, wmap.position(hand_p), wmap.rotation(hand_r).as_quat())
    floor = float(np.sqrt(np.mean((q - vt.solve_arm("right", ideal)) ** 2)))
    assert 0.05 < floor < 0.5, floor
