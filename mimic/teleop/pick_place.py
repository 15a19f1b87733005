"""``mimic teleop pick-place``: closed-loop VR teleoperation of Baxter through a correspondence model (Table IV).

Thesis §2.4.6.2: a teleoperator moves Baxter's arm from neutral to the white box at A, grasps it,
and carries it to B; a trial succeeds when that happens within one minute. Here the scene is
:mod:`mimic.robots.baxter_pick_place` (MuJoCo physics, real gripper contacts), the teleoperator is
:class:`mimic.teleop.operator.Operator` (200 ms visual delay), and every Vive frame
(``VIVE_HZ`` = 100 Hz: the rate nearest the Vive's 90 Hz that is a whole number of 2 ms physics
steps) the controller poses go through the model (``predict(state) -> 7 joints``) and the right arm
tracks them with the adapter's joint-position control, at most at Baxter's joint speed limits. Success: the box rests within
``TOLERANCE_M`` (4 cm, horizontal) of B, released, before ``max_seconds`` (60 s).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from mimic.robots import baxter_pick_place as scene
from mimic.teleop.operator import Operator, Seen

VIVE_HZ = 100.0
TOLERANCE_M = 0.04
PRE_GRASP_M, CARRY_M = 0.10, 0.12
# Baxter's joint speed limits (rad/s, s0 s1 e0 e1 w0 w1 w2; Rethink hardware specification): its
# position controller never moves a joint faster, whatever the command.
JOINT_SPEED_RAD_S = np.array([2.0, 2.0, 2.0, 2.0, 4.0, 4.0, 4.0])
Policy = Callable[[np.ndarray, Operator], np.ndarray]  # (state (14,), operator) -> right-arm joints (7,)


@dataclass
class TrialResult:
    policy: str
    operator: int
    trial: int
    success: bool
    time_s: float  # completion time (or the time limit)
    phase: str  # last phase reached
    box_error_m: float  # final horizontal distance box → B


def true_ik_policy() -> Policy:
    """The oracle: the generator's own map + IK of the operator's true hand pose (no lag, noise, model)."""
    from mimic.robots.baxter_model import baxter_kinematics, joint_names, neutral_q
    from mimic.sources.vive_trainer import WorkspaceMap, true_ik

    kin = baxter_kinematics()
    idx = kin.joint_indices(joint_names("right"))
    q = {"q": neutral_q()}

    def policy(state: np.ndarray, op: Operator) -> np.ndarray:
        p, rv = op.truth()
        q["q"] = true_ik("right", WorkspaceMap(op.body, "right"), p, rv, q["q"])
        return q["q"][idx]

    return policy


def model_policy(model: Any) -> Policy:
    return lambda state, op: model.predict(state)


def _goal(op: Operator, seen: Seen, B: np.ndarray, grasp_box: np.ndarray) -> np.ndarray:
    up = np.array([0.0, 0.0, 1.0])
    return {
        "reach": seen.box_m + PRE_GRASP_M * up,
        "descend": seen.box_m,
        "grasp": grasp_box,
        "lift": grasp_box + CARRY_M * up,
        "carry": B + CARRY_M * up,
        "lower": B + 0.005 * up,
        "release": B + 0.005 * up,
        "retreat": B + CARRY_M * up,
        "done": B + CARRY_M * up,
    }[op.phase]


def _advance(op: Operator, seen: Seen, err_m: float, rot_err: float, dt: float) -> str | None:
    """The operator's phase logic on what it sees; returns a gripper command ("close"/"open") or None."""
    op.phase_t += dt
    nxt, cmd = None, None
    holding = np.linalg.norm(seen.box_m - seen.grip_m) < 0.05
    if op.phase == "reach" and err_m < 0.025 and rot_err < 0.35:
        nxt = "descend"
    elif op.phase == "descend" and (err_m < 0.012 or (op.phase_t > 5.0 and err_m < 0.02)):
        nxt, cmd = "grasp", "close"
    elif op.phase == "grasp" and op.phase_t > 0.8:
        nxt = "lift"
    elif op.phase in ("lift", "carry", "lower") and not holding:
        nxt, cmd = "reach", "open"  # dropped it: go back for it
    elif op.phase == "lift" and err_m < 0.03:
        nxt = "carry"
    elif op.phase == "carry" and err_m < 0.025:
        nxt = "lower"
    elif op.phase == "lower" and (err_m < 0.012 or (op.phase_t > 5.0 and err_m < 0.02)):
        nxt, cmd = "release", "open"
    elif op.phase == "release" and op.phase_t > 0.6:
        nxt = "retreat"
    if nxt is not None:
        op.phase, op.phase_t = nxt, 0.0
    return cmd


def run_trial(
    policy: Policy,
    body: Any,
    seed: int,
    max_seconds: float = 60.0,
    log: Any = None,
    camera_hz: float = 2.0,
    name: str = "policy",
    operator_id: int = 0,
    trial: int = 0,
) -> TrialResult:
    """One randomised pick-and-place trial; logs joints/poses (10 Hz) and the camera to ``log`` if given."""
    from mimic.robots.baxter import BaxterAdapter
    from mimic.robots.baxter_model import neutral_q

    rng = np.random.default_rng(seed)
    layout = scene.sample_layout(rng)
    adapter = BaxterAdapter(
        scene=scene.pick_place_scene(layout),
        control_freq_hz=VIVE_HZ,
        cameras=(scene.VIEW_CAMERA,) if log is not None and camera_hz > 0 else None,
    )
    try:
        adapter.reset(seed)
        adapter.set_gripper("right", -1.0)
        right = np.array(
            [adapter.joint_names.index(f"right_{j}") for j in ("s0", "s1", "e0", "e1", "w0", "w1", "w2")]
        )
        lo, hi = adapter.joint_limits()
        q_cmd = adapter.joint_positions()
        q_cmd[[adapter.joint_names.index(n) for n in adapter.joint_names if n.startswith("left_")]] = (
            neutral_q()[7:]
        )
        dt = 1.0 / VIVE_HZ
        op = Operator(body, dt, rng)
        _, R0 = scene.grip_site(adapter)
        R_goal = Rotation.align_vectors([[0.0, 0.0, -1.0]], [R0[:, 2]])[0].as_matrix() @ R0
        grasp_box = layout.A_m.copy()
        t, success = 0.0, False
        for k in range(int(max_seconds * VIVE_HZ)):
            grip, R_grip = scene.grip_site(adapter)
            seen = op.see(Seen(grip, R_grip, scene.box_position(adapter)))
            goal = _goal(op, seen, layout.B_m, grasp_box)
            err = float(np.linalg.norm(goal - seen.grip_m))
            rot_err = float(np.linalg.norm(Rotation.from_matrix(R_goal @ seen.R_grip.T).as_rotvec()))
            phase_before = op.phase
            cmd = _advance(op, seen, err, rot_err, dt)
            if cmd is not None:
                adapter.set_gripper("right", 1.0 if cmd == "close" else -1.0)
            if op.phase == "grasp" and phase_before != "grasp":
                grasp_box = seen.box_m.copy()
            op.servo(_goal(op, seen, layout.B_m, grasp_box), R_goal, seen)
            q_want = np.clip(policy(op.vive_state(), op), lo[right], hi[right])
            q_cmd[right] += np.clip(q_want - q_cmd[right], -JOINT_SPEED_RAD_S * dt, JOINT_SPEED_RAD_S * dt)
            adapter.apply_joint_targets(q_cmd)
            t = (k + 1) * dt
            box = scene.box_position(adapter)
            if log is not None:
                _log_step(log, adapter, k, t, q_cmd, camera_hz, op.phase, err)
            if op.phase in ("release", "retreat") and _placed(box, layout.B_m, adapter):
                success = True
                break
        box = scene.box_position(adapter)
        return TrialResult(
            name, operator_id, trial, success, t, op.phase, float(np.linalg.norm((box - layout.B_m)[:2]))
        )
    finally:
        adapter.close()


def _placed(box: np.ndarray, B: np.ndarray, adapter: Any) -> bool:
    resting = box[2] < scene.TABLE_TOP_Z_M + scene.BOX_HALF_M + 0.01
    grip, _ = scene.grip_site(adapter)
    return bool(resting and np.linalg.norm((box - B)[:2]) < TOLERANCE_M and np.linalg.norm(grip - box) > 0.03)


def _log_step(
    log: Any, adapter: Any, k: int, t: float, q_cmd: np.ndarray, camera_hz: float, phase: str, err: float
) -> None:
    every = int(VIVE_HZ / 10)
    if k % every:
        return
    log.set_time(frame=k, sim_time=t)
    log.joints("robot/joints", list(adapter.joint_names), commanded=q_cmd, achieved=adapter.joint_positions())
    log.transforms("world/robot", adapter.link_poses())
    log.scalars("teleop/servo_error_m", err)
    log.text("teleop/phase", phase)
    if camera_hz > 0 and k % int(VIVE_HZ / camera_hz) == 0:
        log.image(f"camera/{scene.VIEW_CAMERA}", adapter.render(scene.VIEW_CAMERA, 160, 120))
