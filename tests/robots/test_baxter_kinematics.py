"""Pinocchio kinematics of Baxter against MuJoCo on robosuite's composed world; IK reach."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from mimic.robots.baxter_model import ARMS, baxter_kinematics, hand_frame, joint_names, neutral_q


@pytest.fixture(scope="module")
def adapter():
    from mimic.robots.baxter import BaxterAdapter

    a = BaxterAdapter()
    a.reset(0)
    yield a
    a.close()


def _se3(pos: np.ndarray, quat_xyzw: np.ndarray) -> pin.SE3:
    return pin.XYZQUATToSE3(np.r_[pos, quat_xyzw])


def test_fk_matches_mujoco_over_1000_random_configurations(adapter):
    kin = baxter_kinematics()
    assert kin.joint_names == adapter.joint_names  # one joint order for both
    T_world_kin = _se3(*adapter.base_transform())
    assert np.linalg.norm(T_world_kin.translation) > 0.5  # the mount really moves the base
    rng = np.random.default_rng(0)
    worst_pos = worst_rot = 0.0
    for _ in range(1000):
        q = kin.random_q(rng)
        adapter.set_joint_positions(q)
        poses = kin.fk_many(q, [hand_frame(a) for a in ARMS])
        for arm in ARMS:
            T_pin = T_world_kin * _se3(*poses[hand_frame(arm)])
            T_mj = _se3(*adapter.eef_pose(arm))
            worst_pos = max(worst_pos, np.linalg.norm(T_pin.translation - T_mj.translation))
            worst_rot = max(worst_rot, np.linalg.norm(pin.log3(T_pin.rotation.T @ T_mj.rotation)))
    assert worst_pos < 1e-6 and worst_rot < 1e-6, (worst_pos, worst_rot)


@pytest.mark.parametrize("arm", ARMS)
def test_ik_reaches_99_percent_of_reachable_full_pose_targets(arm):
    """Targets = FK of random in-limit configurations; success = position < 1 mm and rotation < 1e-3 rad."""
    kin = baxter_kinematics()
    idx = kin.joint_indices(joint_names(arm))
    rng = np.random.default_rng(42 if arm == "right" else 43)
    n, ok = 200, 0
    for _ in range(n):
        q_true = kin.random_q(rng)
        target = kin.fk_se3(q_true, hand_frame(arm))
        res = kin.ik(target, hand_frame(arm), neutral_q(), joints=idx, restarts=20, tol_pos_m=1e-3)
        if res.success:
            ok += 1
            assert res.pos_err_m < 1e-3 and res.rot_err_rad < 1e-3
            assert np.all(res.q_rad >= kin.lower_rad - 1e-12) and np.all(res.q_rad <= kin.upper_rad + 1e-12)
            other = np.setdiff1d(np.arange(kin.nq), idx)
            assert np.array_equal(res.q_rad[other], neutral_q()[other])  # the other arm is untouched
    assert ok / n >= 0.99, f"{arm}: IK reached {ok}/{n}"


def test_restarts_only_improve_on_a_single_solve():
    kin = baxter_kinematics()
    idx = kin.joint_indices(joint_names("left"))
    rng = np.random.default_rng(5)
    targets = [kin.fk_se3(kin.random_q(rng), "left_hand") for _ in range(60)]
    single = sum(kin.ik(t, "left_hand", neutral_q(), joints=idx).success for t in targets)
    multi = sum(kin.ik(t, "left_hand", neutral_q(), joints=idx, restarts=20).success for t in targets)
    assert multi >= single and multi > single * 1.05  # one DLS solve stalls on a sizeable share


def test_base_transform_follows_the_arena_offset():
    """robosuite places Baxter differently per arena; FK composed with base_transform() still agrees."""
    from mimic.robots.baxter import BaxterAdapter
    from mimic.robots.baxter_scene import SceneSpec

    a = BaxterAdapter(scene=SceneSpec(arena="table", table_full_size=(1.0, 0.8, 0.05)))
    a.reset(0)
    T_world_kin = _se3(*a.base_transform())
    assert np.isclose(T_world_kin.translation[0], -0.26 - 1.0 / 2)  # robosuite's table offset
    kin = baxter_kinematics()
    rng = np.random.default_rng(1)
    for _ in range(100):
        q = kin.random_q(rng)
        a.set_joint_positions(q)
        for arm in ARMS:
            T_pin = T_world_kin * kin.fk_se3(q, hand_frame(arm))
            p, _ = a.eef_pose(arm)
            assert np.linalg.norm(T_pin.translation - p) < 1e-9
    a.close()
