"""BaxterAdapter: exact state round trip, tracking of the joint controller, rendering, metadata, errors."""

from __future__ import annotations

import numpy as np
import pytest

from mimic.errors import SimulationError, UnknownNameError
from mimic.robots.baxter_model import neutral_q


@pytest.fixture(scope="module")
def adapter():
    from mimic.robots.baxter import BaxterAdapter

    a = BaxterAdapter()
    yield a
    a.close()


def _targets(q0: np.ndarray, n: int) -> np.ndarray:
    t = np.arange(1, n + 1)[:, None] / 20.0
    right = np.array(
        [-1.0, -1.0, 1.0, -1.0, 1.0, 1.0, 1.0]
    )  # s0 outward, s1 up, e1 opening: clear of the torso
    sign = np.r_[right, right * [-1, 1, -1, 1, -1, 1, -1]]  # left arm mirrored (s0 e0 w0 w2 flip sign)
    return q0 + 0.25 * sign * (1 - np.cos(2 * np.pi * 0.3 * t))  # starts at rest at q0, ≤ 0.47 rad/s


def test_reset_to_get_state_reproduces_trajectories_exactly(adapter):
    adapter.reset(0)
    q0 = adapter.joint_positions()
    for q in _targets(q0, 10):
        adapter.apply_joint_targets(q)  # leave the rest state: velocities, warm start, ctrl non-zero
    s = adapter.get_state()
    targets = _targets(adapter.joint_positions(), 30)
    run1 = np.array([np.r_[adapter.apply_joint_targets(q)["q_rad"], adapter.data.qvel] for q in targets])
    adapter.reset_to(s)
    run2 = np.array([np.r_[adapter.apply_joint_targets(q)["q_rad"], adapter.data.qvel] for q in targets])
    assert np.array_equal(run1, run2)
    assert np.ptp(run1[:, 0]) > 0.05  # it really moved


def test_joint_controller_tracks_a_smooth_reference_and_holds_still(adapter):
    adapter.reset(0)
    q0 = adapter.joint_positions()
    errs, contacts = [], 0
    for q in _targets(q0, 80):
        errs.append(np.abs(adapter.apply_joint_targets(q)["q_rad"] - q).max())
        contacts += adapter.data.ncon
    assert contacts == 0  # free motion: the error is the controller's, not a collision's
    assert max(errs) < 5e-3  # rad, at a 50 ms control period
    hold = adapter.joint_positions()
    for _ in range(20):
        obs = adapter.apply_joint_targets(hold)
    assert (
        np.abs(obs["q_rad"] - hold).max() < 1e-3 and np.abs(obs["qd_rad_s"]).max() < 1e-2
    )  # gravity compensated


def test_reset_is_the_neutral_posture_and_observe_is_consistent(adapter):
    obs = adapter.reset(3)
    assert np.allclose(obs["q_rad"], neutral_q()) and np.all(obs["qd_rad_s"] == 0)
    for arm in ("right", "left"):
        pos, quat = adapter.eef_pose(arm)
        assert np.allclose(obs[f"eef.{arm}"], np.r_[pos, quat]) and np.isclose(np.linalg.norm(quat), 1)
    adapter.apply_joint_targets(neutral_q() + 0.1)
    pos, _ = adapter.eef_pose("right")
    adapter.set_joint_positions(adapter.joint_positions())  # recompute poses from the observed q
    assert np.allclose(adapter.eef_pose("right")[0], pos, atol=1e-12)  # observation = state after the step


def test_serialize_holds_what_replay_checks(adapter):
    meta = adapter.serialize()
    lo, hi = adapter.joint_limits()
    assert meta["robot"] == "baxter" and len(meta["model_xml_sha256"]) == 64
    assert meta["joint_limits"]["names"] == list(adapter.joint_names)
    assert np.allclose(meta["joint_limits"]["lower"], lo) and np.allclose(meta["joint_limits"]["upper"], hi)
    assert meta["n_substeps"] * meta["physics_timestep_s"] == pytest.approx(1 / meta["control_freq_hz"])
    assert meta["state_size"] == adapter.get_state().size


def test_model_hash_does_not_depend_on_the_install_folder(adapter):
    import hashlib

    from mimic.robots.baxter_scene import portable_xml

    xml = adapter.compiled.xml
    assert ".venv" in xml or "site-packages" in xml  # robosuite writes absolute asset paths ...
    moved = portable_xml(xml).replace("<robosuite>", "/elsewhere/robosuite")
    assert portable_xml(xml) != moved and "site-packages" not in portable_xml(xml)
    assert adapter.serialize()["model_xml_sha256"] == hashlib.sha256(portable_xml(xml).encode()).hexdigest()


def test_fast_render_is_upright_and_draws_collision_geometry(adapter):
    import mujoco

    adapter.reset(0)
    img = adapter.render("frontview", 128, 96)
    assert img.shape == (96, 128, 3) and img.dtype == np.uint8 and img.std() > 5
    seg = mujoco.Renderer(adapter.model, 96, 128)
    seg.enable_segmentation_rendering()
    seg.update_scene(adapter.data, camera="frontview", scene_option=adapter._renderer.option)
    ids = seg.render()[..., 0]  # geom id per pixel, -1 background; same orientation as render()
    m = adapter.model
    head = [
        g for g in range(m.ngeom) if m.body(int(m.geom_bodyid[g])).name.startswith("robot0_collision_head")
    ]
    pedestal = [g for g in range(m.ngeom) if m.body(int(m.geom_bodyid[g])).name == "fixed_mount0_pedestal"]
    rows_head = np.nonzero(np.isin(ids, head))[0]
    rows_ped = np.nonzero(np.isin(ids, pedestal))[0]
    assert rows_head.size and rows_ped.size
    assert rows_head.mean() < rows_ped.mean()  # the head is above the pedestal: row 0 is the top
    visual = [g for g in range(m.ngeom) if m.geom_group[g] == 1]
    assert not np.isin(ids, visual).any()  # fast mode draws no visual meshes
    seg.close()


def test_errors_name_what_is_wrong(adapter):
    from mimic.robots.baxter import BaxterAdapter

    with pytest.raises(SimulationError, match="expects"):
        adapter.reset_to(np.zeros(5))
    with pytest.raises(UnknownNameError, match="frontview"):
        adapter.render("no-such-camera")
    with pytest.raises(SimulationError, match="gripper"):
        adapter.set_gripper("right", 1.0)
    fresh = BaxterAdapter.__new__(BaxterAdapter)
    fresh._ready = False
    with pytest.raises(SimulationError, match="reset"):
        fresh.observe()


def test_scene_spec_hook_adds_a_table_object_and_grippers():
    from robosuite.models.objects import BoxObject

    from mimic.robots.baxter import BaxterAdapter
    from mimic.robots.baxter_scene import SceneSpec

    spec = SceneSpec(
        arena="table",
        grippers=True,
        objects=(lambda: BoxObject("box", size=(0.02, 0.02, 0.02)),),
        object_poses={"box_joint0": ((0.0, 0.0, 0.9), (1.0, 0.0, 0.0, 0.0))},
    )
    a = BaxterAdapter(scene=spec)
    a.reset(0)
    box = a.model.body("box_main").id
    z0 = a.data.xpos[box, 2]
    q_hold = a.joint_positions()
    for _ in range(20):
        a.apply_joint_targets(q_hold)
    assert 0.8 < a.data.xpos[box, 2] < z0  # fell onto the table top (0.8 m) and rests there
    assert np.abs(a.joint_positions() - q_hold).max() < 1e-3  # the arms (now carrying grippers) hold
    a.set_gripper("right", 1.0)
    assert a.serialize()["grippers"] is True and a.serialize()["scene"] == "table"
    a.close()


def test_collision_geometry_is_logged_once_under_the_links(adapter, tmp_path):
    import subprocess
    from pathlib import Path

    import rerun as rr

    from mimic.robots.rerun_geometry import log_collision_geometry

    m = adapter.model
    expected = [
        g
        for g in range(m.ngeom)
        if m.geom_group[g] == 0 and m.body(int(m.geom_bodyid[g])).name.startswith("robot0_")
    ]
    rec = rr.RecordingStream("geometry-test")
    rec.save(tmp_path / "geom.rrd")
    assert log_collision_geometry(rec, m, "world/robot", "robot0_") == len(expected) > 10
    rec.flush()
    rec.disconnect()
    rerun = Path(__file__).resolve().parents[2] / ".venv" / "bin" / "rerun"
    out = subprocess.run(
        [str(rerun), "rrd", "stats", str(tmp_path / "geom.rrd")], capture_output=True, text=True
    )
    assert out.returncode == 0
    logged = {line.split(":")[0].strip() for line in out.stdout.splitlines() if "/geom_" in line}
    assert len(logged) == len(expected) and "/world/robot/right_upper_shoulder/geom_28" in logged


def test_a_state_mujoco_had_to_reset_is_a_simulation_error():
    """MuJoCo resets a blown-up state to qpos0 (finite again); the adapter must not hide that."""
    from mimic.errors import SimulationError
    from mimic.robots.baxter import BaxterAdapter

    robot = BaxterAdapter()
    obs = robot.reset()
    robot.data.qvel[:] = 1e12
    with pytest.raises(SimulationError, match="MuJoCo reset it"):
        robot.apply_joint_targets(obs["q_rad"])
