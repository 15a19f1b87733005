"""UR10e + mop: MJCF against the DH parameters, pinocchio against MuJoCo, the adapter contract."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from mimic.errors import SimulationError, UnknownNameError
from mimic.robots.ur10e_kinematics import FLANGE_FRAME, MOP_HEAD_FRAME, MOP_JOINT_FRAME, ur10e_kinematics
from mimic.robots.ur10e_scene import (
    HOME_MOP_JOINT_POS_M,
    HOME_Q_RAD,
    MOP_TILT_RAD,
    mop_rotation_world,
)

DH_D = [0.1807, 0, 0, 0.17415, 0.11985, 0.11655]
DH_A = [0, -0.6127, -0.57155, 0, 0, 0]
DH_ALPHA = [np.pi / 2, 0, 0, np.pi / 2, -np.pi / 2, 0]


def dh_fk(q: np.ndarray) -> np.ndarray:
    """Flange pose in the robot base frame from the standard DH product (4, 4)."""
    T = np.eye(4)
    for th, d, a, al in zip(q, DH_D, DH_A, DH_ALPHA, strict=True):
        ct, st, ca, sa = np.cos(th), np.sin(th), np.cos(al), np.sin(al)
        T = T @ np.array(
            [[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0, sa, ca, d], [0, 0, 0, 1]]
        )
    return T


@pytest.fixture(scope="module")
def adapter():
    from mimic.robots.ur10e_mop import UR10eMopAdapter

    a = UR10eMopAdapter()
    yield a
    a.close()


def test_mjcf_matches_dh_parameters(adapter) -> None:
    import mujoco

    m, d = adapter.model, adapter.data
    base = d.body("robot0_base")
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = rng.uniform(-np.pi, np.pi, 6)
        adapter.set_joint_positions(q)
        T_wb = np.eye(4)
        T_wb[:3, :3], T_wb[:3, 3] = base.xmat.reshape(3, 3), base.xpos
        T = T_wb @ dh_fk(q)
        flange = d.body("robot0_right_hand")
        np.testing.assert_allclose(flange.xpos, T[:3, 3], atol=1e-9)
        np.testing.assert_allclose(flange.xmat.reshape(3, 3), T[:3, :3], atol=1e-9)
    assert m.nu == 6 and mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_FULLPHYSICS) == 1 + 8 + 8


def test_masses_and_limits_are_the_ur10e_datasheet(adapter) -> None:
    m = adapter.model
    arm = sum(
        m.body(f"robot0_{b}").mass[0]
        for b in (
            "base",
            "shoulder_link",
            "upper_arm_link",
            "forearm_link",
            "wrist_1_link",
            "wrist_2_link",
            "wrist_3_link",
        )
    )
    assert arm == pytest.approx(33.5, abs=0.1)
    lo, hi = adapter.joint_limits()
    np.testing.assert_allclose(lo, -2 * np.pi, atol=1e-5)
    np.testing.assert_allclose(hi, 2 * np.pi, atol=1e-5)


def test_pinocchio_fk_matches_mujoco(adapter) -> None:
    kin = ur10e_kinematics()
    d = adapter.data
    rng = np.random.default_rng(1)
    pairs = {
        FLANGE_FRAME: "robot0_right_hand",
        MOP_JOINT_FRAME: "gripper0_eef",
        MOP_HEAD_FRAME: "gripper0_pad_bottom",
    }
    for _ in range(5):
        q8 = np.concatenate([rng.uniform(-np.pi, np.pi, 6), rng.uniform(-1, 1, 2)])
        adapter.set_joint_positions(q8[:6])
        d.qpos[6:8] = q8[6:]
        adapter._mj.mj_forward(adapter.model, d)
        for frame, body in pairs.items():
            T = kin.fk_se3(q8, frame)
            np.testing.assert_allclose(T.translation, d.body(body).xpos, atol=1e-9)
            np.testing.assert_allclose(T.rotation, d.body(body).xmat.reshape(3, 3), atol=1e-9)
    np.testing.assert_allclose(
        adapter.observe()["mop_head_pos"], d.body("gripper0_pad_bottom").xpos, atol=1e-12
    )


def test_home_posture_holds_the_mop_at_its_working_orientation() -> None:
    kin = ur10e_kinematics()
    T = kin.fk_se3(np.concatenate([HOME_Q_RAD, [0, 0]]), MOP_JOINT_FRAME)
    np.testing.assert_allclose(T.translation, HOME_MOP_JOINT_POS_M, atol=1e-4)
    assert np.linalg.norm(pin.log3(T.rotation.T @ mop_rotation_world(MOP_TILT_RAD))) < 1e-3


def test_mop_head_rests_flat_on_the_floor_under_position_control(adapter) -> None:
    adapter.reset()
    kin = ur10e_kinematics()
    from mimic.policies.mop_tracking.ik import solve_waypoints

    q = solve_waypoints(np.array([[1.30, 0.10]]), HOME_Q_RAD).q_rad[0]  # box (u, v) = (0.40, 0.10)
    for _ in range(45):  # 1.5 s
        obs = adapter.apply_joint_targets(q)
    assert abs(obs["mop_head_pos"][2]) < 0.01  # pad on the floor (soft contact: millimetres)
    assert obs["mop_contact_force_n"][0] > 0.5
    head_z_axis = adapter.data.body("gripper0_pad_bottom").xmat.reshape(3, 3)[:, 2]
    assert head_z_axis[2] < -0.99  # the pad's normal points down: lying flat despite the 40° handle
    np.testing.assert_allclose(obs["q_rad"], q, atol=0.02)
    assert kin.nq == 8


def _pad_tilt_deg(adapter) -> float:
    """Angle of the pad's normal from vertical (0 = lying flat)."""
    n = adapter.data.body("gripper0_pad_bottom").xmat.reshape(3, 3)[:, 2]
    return float(np.degrees(np.arccos(min(1.0, abs(n[2])))))


def test_reset_hangs_the_head_level(adapter) -> None:
    adapter.reset()
    assert _pad_tilt_deg(adapter) < 0.1  # at rest the head hangs level under the 40° handle
    np.testing.assert_allclose(adapter.observe()["mop_q_rad"], [0.0, MOP_TILT_RAD], atol=2e-3)


def test_a_reset_robot_drags_the_pad_back_without_jamming(adapter) -> None:
    """The jam: from home, down to the box (u, v) = (0.60, 0) as method 1's lead-in does (2 s),
    then dragged 0.26 m back toward the robot in 1.5 s. The pad used to land tilted ~28°, wedge
    under the arm (pin-to-edge line inside the friction cone) and stay tilted 37-70°, 3-6 cm up."""
    from mimic.policies.mop_tracking.ik import solve_waypoints
    from mimic.robots.ur10e_scene import BOX_NEAR_X_M

    s = np.linspace(0.0, 1.0, 45)
    x = BOX_NEAR_X_M + 0.60 - 0.26 * (10 * s**3 - 15 * s**4 + 6 * s**5)  # min-jerk, 1.5 s at 30 Hz
    q = solve_waypoints(np.stack([x, np.zeros_like(x)], 1), HOME_Q_RAD).q_rad
    adapter.reset()
    tilts, heights = [], []
    for q_t in [q[0]] * 60 + list(q) + [q[-1]] * 15:
        obs = adapter.apply_joint_targets(q_t)
        tilts.append(_pad_tilt_deg(adapter))
        heights.append(obs["mop_height_m"][0])
    after_touchdown = slice(20, None)
    assert max(tilts[after_touchdown]) < 5.0, f"pad tilted up to {max(tilts[after_touchdown]):.1f}°"
    assert max(heights[after_touchdown]) < 0.01, f"pad up to {max(heights[after_touchdown]):.3f} m"
    assert obs["mop_contact_force_n"][0] > 0.5
    np.testing.assert_allclose(obs["mop_head_pos"][0], x[-1], atol=0.03)  # it followed the drag


def test_state_round_trip_and_errors(adapter) -> None:
    adapter.reset()
    for _ in range(3):
        adapter.apply_joint_targets(HOME_Q_RAD + 0.05)
    s = adapter.get_state()
    a = [adapter.apply_joint_targets(HOME_Q_RAD - 0.05)["q_rad"] for _ in range(3)]
    adapter.reset_to(s)
    b = [adapter.apply_joint_targets(HOME_Q_RAD - 0.05)["q_rad"] for _ in range(3)]
    np.testing.assert_array_equal(np.array(a), np.array(b))
    with pytest.raises(SimulationError, match="shape"):
        adapter.reset_to(s[:-1])
    with pytest.raises(UnknownNameError, match="third_person"):
        adapter.render("nope")
    img = adapter.render("first_person", 64, 48)
    assert img.shape == (48, 64, 3) and img.dtype == np.uint8 and img.std() > 5


def test_robosuite_registration() -> None:
    from robosuite.models.grippers import gripper_factory
    from robosuite.models.robots import create_robot

    from mimic.robots.ur10e_models import register_with_robosuite

    register_with_robosuite()
    robot = create_robot("UR10e")
    robot.add_gripper(gripper_factory("MopGripper", idn=0))
    model = robot.get_model()
    assert model.njnt == 8 and model.nu == 6


def test_a_state_mujoco_had_to_reset_is_a_simulation_error():
    """MuJoCo resets a blown-up state to qpos0 (finite again); the adapter must not hide that."""
    from mimic.errors import SimulationError
    from mimic.robots.ur10e_mop import UR10eMopAdapter

    robot = UR10eMopAdapter()
    obs = robot.reset()
    robot.data.qvel[:] = 1e12
    with pytest.raises(SimulationError, match="MuJoCo reset it"):
        robot.apply_joint_targets(obs["q_rad"])


def test_first_person_camera_rides_the_tool_and_looks_at_the_mop_head(adapter) -> None:
    """Like the demonstrator's head camera, the robot's first-person view keeps the mop head in the
    middle of the image wherever the mop goes; the fixed mast camera sees it move across."""
    from mimic.policies.mop_tracking.ik import solve_waypoints
    from mimic.robots.ur10e_mop import CAMERAS
    from mimic.vision.warp import project_points

    px = {"first_person": [], "mast": []}
    for xy in ([1.05, 0.45], [1.70, -0.45]):  # near-left and far-right of the box
        adapter.reset()
        adapter.set_joint_positions(solve_waypoints(np.array([xy]), HOME_Q_RAD).q_rad[0])
        head = adapter.observe()["mop_head_pos"][None]
        for cam in px:
            px[cam].append(project_points(adapter.model, adapter.data, CAMERAS[cam], head, 128, 128)[0])
    fp, mast = np.array(px["first_person"]), np.array(px["mast"])
    assert np.all(np.abs(fp - 64) < 32)  # the head stays in the middle half of the first-person image
    assert np.linalg.norm(fp[0] - fp[1]) < 10  # and barely moves there
    assert np.linalg.norm(mast[0] - mast[1]) > 30  # the static mast camera sees it cross the image
