"""One closed-loop pick-and-place trial: the scene, the operator, a correspondence policy, the arm.

Thesis §2.4.6.2: a teleoperator moves Baxter's arm from neutral to the white box at A, grasps it,
and carries it to B; a trial succeeds when that happens within one minute. Here the scene is
:mod:`mimic.robots.baxter_pick_place` (MuJoCo physics, real gripper contacts), the teleoperator is
:class:`mimic.teleop.operator.Operator` (200 ms visual delay) doing the task phases of
:mod:`mimic.teleop.pick_place_phases`, and every Vive frame (``VIVE_HZ`` = 100 Hz: the rate
nearest the Vive's 90 Hz that is a whole number of 2 ms physics steps) the controller poses go
through the policy (``(state, operator) -> 7 joints``) and the right arm tracks them with the
adapter's joint-position control, at most at Baxter's joint speed limits. Success: the box rests
within ``TOLERANCE_M`` (4 cm, horizontal) of B, released, before ``max_seconds`` (60 s).

Every policy, the true-IK oracle included, gets exactly the same input: the Vive state the operator's
controllers produce (sway, tracking noise, the 200 ms visual delay of the operator's loop), and its
joint output goes through the same One Euro filter (:mod:`mimic.teleop.one_euro`, default on).
Before the clock starts the operator calibrates (arms out / arms down), takes the ready pose, and
the arm is engaged at the policy's (filtered) output for that pose and left to settle for
:data:`ENGAGE_S`, so a trial starts from where the model puts the arm, not from Baxter's neutral
posture.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from scipy.spatial.transform import Rotation

from mimic.robots import baxter_pick_place as scene
from mimic.robots.baxter import BaxterAdapter
from mimic.robots.baxter_model import baxter_kinematics, joint_names, neutral_q
from mimic.robots.render_env import setup_rendering
from mimic.sources import vive_body as vb
from mimic.sources.vive import fk_eef
from mimic.sources.vive_body import Population, sample_body
from mimic.sources.vive_calibration import normalise_state
from mimic.sources.vive_trainer import WorkspaceMap, rest_q, true_ik
from mimic.teleop.one_euro import OneEuroConfig, OneEuroFilter
from mimic.teleop.operator import HandRange, Operator, Seen, rotation_log
from mimic.teleop.pick_place_phases import GAVE_UP, TrialAccount, advance, phase_goal
from mimic.teleop.pick_place_report import TrialResult

VIVE_HZ = 100.0
TOLERANCE_M = 0.04
# Baxter's joint speed limits (rad/s, s0 s1 e0 e1 w0 w1 w2; Rethink hardware specification): its
# position controller never moves a joint faster, whatever the command.
JOINT_SPEED_RAD_S = np.array([2.0, 2.0, 2.0, 2.0, 4.0, 4.0, 4.0])
ENGAGE_S = 0.5  # the arm settles at the policy's output for the ready pose before the clock starts
Policy = Callable[[np.ndarray, Operator], np.ndarray]  # (state (14,), operator) -> right-arm joints (7,)
_RIGHT = tuple(f"right_{j}" for j in ("s0", "s1", "e0", "e1", "w0", "w1", "w2"))


class FrameSink(Protocol):
    """Takes a trial's frames (``--record``: :class:`mimic.teleop.pick_place_dataset.TrialFrames`).

    ``begin`` when the clock starts (arm engaged); per Vive frame ``k``: ``before(k)`` ahead of its
    command, ``after(k, q_right_rad (7,), gripper)`` with the right arm's joint command and the gripper
    command (-1 open, 1 closed) it left.
    """

    def begin(self, adapter: BaxterAdapter, layout: scene.PickPlaceLayout, seed: int) -> None: ...

    def before(self, k: int) -> None: ...

    def after(self, k: int, q_right_rad: np.ndarray, gripper: float) -> None: ...


def true_ik_policy() -> Policy:
    """The oracle: the generator's own map + IK of the hand pose *the Vive reports* (same input as a model).

    The controlling controller's pose in ``state`` is relative to the measured headset; the oracle
    puts it back in the operator's body frame with the headset where it sits in a still, upright
    head (it knows the body: that is what makes it the oracle), so head and torso sway, Vive noise
    and the operator's delay reach it exactly as they reach a learned model; only the learned map's
    error is missing.
    """

    kin = baxter_kinematics()
    idx = kin.joint_indices(joint_names("right"))
    q = {"q": rest_q("right")}

    def policy(state: np.ndarray, op: Operator) -> np.ndarray:
        b = op.body
        head_b = b.neck_b() + np.array([vb.HEADSET_FORWARD_M, 0.0, b.eye_above_chin_m])
        _, R0 = b.T_world_body()
        p_b = head_b + R0.inv().apply(np.asarray(state[7:10]))  # right_w − headset_w, headset still
        rv_b = (R0.inv() * Rotation.from_quat(state[10:14])).as_rotvec()
        q["q"] = true_ik("right", WorkspaceMap(b, "right"), p_b, rv_b, q["q"])
        return q["q"][idx]

    return policy


def model_policy(model: Any, calibrated: bool = False) -> Policy:
    """A correspondence model as a policy; ``calibrated`` models get the operator's calibration."""

    fast = model.predict_one_fast() if hasattr(model, "predict_one_fast") else model.predict
    if calibrated:
        return lambda state, op: fast(normalise_state(state, op.calibration))
    return lambda state, op: fast(state)


def operator_bodies(n: int, seed: int, population: Population | None = None) -> list[Any]:
    """``n`` teleoperators drawn from the demonstrators' population (ids 100, 101, ...; None: the default)."""

    return [sample_body(100 + i, np.random.default_rng([seed, 100 + i]), population) for i in range(n)]


@dataclass
class _Arm:
    """The right arm's command state inside a trial."""

    adapter: BaxterAdapter
    right: np.ndarray  # indices of the right-arm joints in the adapter's joint vector
    lo: np.ndarray
    hi: np.ndarray
    q_cmd: np.ndarray  # the whole commanded joint vector

    @classmethod
    def of(cls, adapter: BaxterAdapter) -> _Arm:
        names = list(adapter.joint_names)
        lo, hi = adapter.joint_limits()
        q_cmd = adapter.joint_positions()
        q_cmd[[names.index(n) for n in names if n.startswith("left_")]] = neutral_q()[7:]
        return cls(adapter, np.array([names.index(n) for n in _RIGHT]), lo, hi, q_cmd)

    def clip(self, q: np.ndarray) -> np.ndarray:
        return np.clip(q, self.lo[self.right], self.hi[self.right])

    def track(self, q_want: np.ndarray, dt: float) -> None:
        """Move the right arm's command toward ``q_want`` at most at the joint speed limits; step."""
        step = JOINT_SPEED_RAD_S * dt
        self.q_cmd[self.right] += np.clip(q_want - self.q_cmd[self.right], -step, step)
        self.adapter.apply_joint_targets(self.q_cmd)


def _engage(arm: _Arm, policy: Policy, op: Operator, filt: OneEuroFilter) -> None:
    """The arm at the policy's output for the ready pose, settled, before the clock starts."""
    arm.q_cmd[arm.right] = arm.clip(policy(op.vive_state(), op))
    filt.reset(arm.q_cmd[arm.right])
    arm.adapter.set_joint_positions(arm.q_cmd)
    for _ in range(int(ENGAGE_S * VIVE_HZ)):
        arm.adapter.apply_joint_targets(arm.q_cmd)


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
    hand_range: HandRange | None = None,
    output_filter: OneEuroConfig | None = None,
    population: Population | None = None,
    frames: FrameSink | None = None,
) -> TrialResult:
    """One randomised pick-and-place trial; logs joints/poses (10 Hz) and the camera to ``log`` if given.

    ``hand_range``: the demonstrators' range the operator keeps to (None: the reach only);
    ``output_filter``: the One Euro filter on the policy's joints (None: the default, on);
    ``population``: the Vive's noise for the operator (None: the default population's);
    ``frames``: takes the trial's frames (``--record``; see :class:`FrameSink`).
    """

    setup_rendering()  # before robosuite/mujoco are imported (the scene's objects import them)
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
        arm, dt = _Arm.of(adapter), 1.0 / VIVE_HZ
        op = Operator(body, dt, rng, hand_range=hand_range, population=population)
        filt = OneEuroFilter(output_filter or OneEuroConfig(), dt)
        _engage(arm, policy, op, filt)
        loop = _Loop(arm, op, filt, policy, layout, log, camera_hz)
        if frames is not None:
            frames.begin(adapter, layout, seed)
        t, success = 0.0, False
        for k in range(int(max_seconds * VIVE_HZ)):
            if frames is not None:
                frames.before(k)
            success = loop.step(k)
            if frames is not None:
                frames.after(k, arm.q_cmd[arm.right], loop.gripper)
            t = (k + 1) * dt
            if success or op.phase == GAVE_UP:
                break
        return loop.result(name, operator_id, trial, success, t)
    finally:
        adapter.close()


class _Loop:
    """The per-frame work of a trial: see, decide, servo, predict, track, account."""

    def __init__(
        self,
        arm: _Arm,
        op: Operator,
        filt: OneEuroFilter,
        policy: Policy,
        layout: scene.PickPlaceLayout,
        log: Any,
        camera_hz: float,
    ) -> None:
        self.arm, self.op, self.filt, self.policy, self.layout = arm, op, filt, policy, layout
        self.log, self.camera_hz, self.dt = log, camera_hz, 1.0 / VIVE_HZ
        _, R0 = scene.grip_site(arm.adapter)
        self.R_goal = Rotation.align_vectors([[0.0, 0.0, -1.0]], [R0[:, 2]])[0].as_matrix() @ R0
        self.grasp_box = scene.box_position(arm.adapter)
        self.account = TrialAccount(layout.A_m.copy())
        self.gripper = -1.0  # the gripper command: -1 open (as the trial starts), 1 closed

    def result(self, name: str, operator_id: int, trial: int, success: bool, t: float) -> TrialResult:
        """The trial's :class:`TrialResult` (where the box ended, the account's figures)."""
        box, op, acc = scene.box_position(self.arm.adapter), self.op, self.account
        return TrialResult(
            name,
            operator_id,
            trial,
            success,
            t,
            op.phase,
            float(np.linalg.norm((box - self.layout.B_m)[:2])),
            op.retries,
            cause=acc.cause(success, op.phase),
            pushed_m=acc.pushed_m,
            retargets=op.retargets,
            phases={p: s.to_json() for p, s in acc.phases.items()},
            u_grasp=acc.u_grasp,
            u_release=acc.u_release,
        )

    def step(self, k: int) -> bool:
        """Frame ``k``; whether the box now lies placed at B (success)."""
        adapter, op, B = self.arm.adapter, self.op, self.layout.B_m
        grip, R_grip = scene.grip_site(adapter)
        seen = op.see(Seen(grip, R_grip, scene.box_position(adapter)))
        err = float(np.linalg.norm(phase_goal(op, seen, B, self.grasp_box) - seen.grip_m))
        rot_err = float(np.linalg.norm(rotation_log(self.R_goal @ seen.R_grip.T)))
        phase_before = op.phase
        cmd = advance(op, seen, err, rot_err, self.dt)
        if cmd is not None:
            self.gripper = 1.0 if cmd == "close" else -1.0
            adapter.set_gripper("right", self.gripper)
            self.account.gripper(op, cmd)
        if op.phase == "grasp" and phase_before != "grasp":
            self.grasp_box = seen.box_m.copy()
        op.servo(phase_goal(op, seen, B, self.grasp_box), self.R_goal, seen)
        self.account.frame(op, phase_before, err, self.dt)
        self.arm.track(self.arm.clip(self.filt(self.policy(op.vive_state(), op))), self.dt)
        box = scene.box_position(adapter)
        self.account.box(box)
        if self.log is not None:
            _log_step(self.log, adapter, k, (k + 1) * self.dt, self.arm.q_cmd, self.camera_hz, op.phase, err)
        return op.phase in ("release", "retreat") and _placed(box, B, adapter)


def hold_still_jitter(
    policy: Policy,
    body: Any,
    seed: int,
    output_filter: OneEuroConfig,
    seconds: float = 5.0,
    population: Population | None = None,
) -> dict[str, float]:
    """Gripper jitter with the hand held still: RMS distance (m) of the FK hand from its mean.

    The operator holds the ready pose (head, torso and resting hand sway; the Vive adds noise) for
    ``seconds`` at 100 Hz; the same states go through the policy, and its joints are measured raw and
    through the filter (after a 1 s warm-up of the filter). Kinematic: no physics, no speed limits.
    """

    dt = 1.0 / VIVE_HZ
    op = Operator(body, dt, np.random.default_rng(seed), population=population)
    filt = OneEuroFilter(dataclasses.replace(output_filter, enabled=True), dt)
    raw, smooth = [], []
    for _ in range(int((seconds + 1.0) * VIVE_HZ)):
        q = np.asarray(policy(op.vive_state(), op), dtype=float)
        raw.append(q)
        smooth.append(filt(q))
    warm = int(VIVE_HZ)

    def rms(Q: list[np.ndarray]) -> float:
        p = fk_eef("right", np.asarray(Q[warm:]))[:, :3]
        return float(np.sqrt(np.mean(np.sum((p - p.mean(0)) ** 2, axis=1))))

    return {"raw_m": rms(raw), "filtered_m": rms(smooth)}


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
    log.poses("world/robot", *adapter.link_pose_arrays())
    log.scalars("teleop/servo_error_m", err)
    log.text("teleop/phase", phase)
    if camera_hz > 0 and k % int(VIVE_HZ / camera_hz) == 0:
        log.image(f"camera/{scene.VIEW_CAMERA}", adapter.render(scene.VIEW_CAMERA, 160, 120))
