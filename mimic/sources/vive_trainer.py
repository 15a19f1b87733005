"""The simulated Baxter trainer and the human → Baxter workspace map.

In the thesis (§2.4.2) a trainer moves the Baxter arm by hand so that it follows the demonstrator's
controlling hand. The stand-in does what a person does, in this order:

1. **reaction lag**: the trainer reproduces the hand pose of ``τ(t)`` seconds ago, ``τ = τ₀ + OU``,
   ``τ₀ ~ U(0.10, 0.40)`` s per session (visuomotor reaction + the time to move a 2 kg-link arm),
   OU jitter σ = 30 ms, τ_c = 2 s, clipped to [0.1, 0.4] s;
2. **workspace map** (:class:`WorkspaceMap`, body dependent): the hand position relative to the
   demonstrator's shoulder, as a fraction ``u`` of *their* reach, is reproduced as the same
   direction from Baxter's shoulder (the ``s1`` joint) at the fraction
   ``r_b = r_h / (1 + (r_h / r_max)^4)^(1/4)`` of Baxter's reach (≈ identity for a bent arm, softly
   saturating at ``r_max = 0.92`` because nobody drags Baxter's arm into its straight-arm
   singularity). The wrist rotation relative to the demonstrator's neutral grip is applied, in the
   shared body/base frame, to Baxter's starting hand orientation;
3. **smoothing**: the arm is heavy and moved by hand: a critically damped second-order follower
   with ω_n = 2π · 2.5 rad/s (≈ 0.13 s of extra delay, attenuating anything faster than ~2 Hz);
4. **imperfect tracking**: the trainer matches the pose by eye: a slowly varying error, OU with
   σ = 2 cm per axis and 3° (τ_c = 1.5 s);
5. **redundancy**: Baxter's 7 joints are solved with pinocchio damped-least-squares IK
   (:meth:`mimic.robots.kinematics.Kinematics.ik`) with a nullspace pull toward one elbow-up posture
   (:data:`REST_RAD`), iterated until the posture has settled on the self-motion manifold: like a
   person, the trainer puts the arm in the same comfortable posture (the one nearest the habit among
   those that reach the hand pose) whenever the hand is in the same place, instead of leaving the
   elbow and wrist wherever the path happened to leave them. Each frame is solved from the habit
   (:func:`solve_arm`; a warm start from the previous frame is the fallback when that fails), so the
   posture is a function of the hand target;
6. **the arm's speed**: Baxter's joints cannot move faster than their speed limits
   (:data:`JOINT_SPEED_RAD_S`, 2 rad/s shoulder/elbow, 4 rad/s wrist), so where the comfortable
   posture switches branch (the wrist unwinding near a limit) the arm swings over in a few frames
   rather than jumping. Solutions are clamped to the joint limits, so the recorded joints are always
   within them. Targets the arm cannot reach exactly (rare) give the nearest pose the IK finds, as a
   trainer would.

The joint angles therefore come from Baxter's own kinematics and the map controller pose → joints is
as non-linear as the real arm's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.spatial.transform import Rotation

from mimic.config import require
from mimic.robots.baxter_model import (
    R_MAX,
    REST_RAD,
    BaxterArmGeometry,
    baxter_arm_geometry,
    baxter_kinematics,
    hand_frame,
    hand_target_position,
    joint_names,
    posture_ik_options,
    rest_q,
)
from mimic.robots.kinematics import IKResult
from mimic.sources.vive_body import OperatorBody, neutral_controller_rotation, ou_process, side_sign

__all__ = ["REST_RAD", "R_MAX", "BaxterArmGeometry", "baxter_arm_geometry", "rest_q"]  # re-exported
# Baxter's joint speed limits (rad/s, s0 s1 e0 e1 w0 w1 w2; Rethink hardware specification).
JOINT_SPEED_RAD_S = np.array([2.0, 2.0, 2.0, 2.0, 4.0, 4.0, 4.0])


@dataclass(frozen=True)
class TrainerParams:
    """The trainer's imperfections (``[vive-baxter.trainer]`` of a recipe); defaults and reasons above."""

    lag_min_s: float = 0.10  # per-session reaction lag tau_0 ~ U(lag_min_s, lag_max_s); 0..1 s
    lag_max_s: float = 0.40
    lag_jitter_s: float = 0.03  # OU jitter of the lag within a session (tau_c = 2 s); 0..0.2 s
    smoothing_hz: float = (
        2.5  # natural frequency of the heavy-arm follower (group delay 1/(pi f)); 0.5..20 Hz
    )
    by_eye_pos_m: float = 0.02  # by-eye matching error per axis (OU, tau_c = 1.5 s); 0..0.2 m
    by_eye_rot_deg: float = 3.0  # by-eye matching error, rotation; 0..30 degrees

    def __post_init__(self) -> None:
        problems = [
            f"{k} must be in [{lo}, {hi}], got {getattr(self, k)}"
            for k, lo, hi in (
                ("lag_min_s", 0.0, 1.0),
                ("lag_max_s", 0.0, 1.0),
                ("lag_jitter_s", 0.0, 0.2),
                ("smoothing_hz", 0.5, 20.0),
                ("by_eye_pos_m", 0.0, 0.2),
                ("by_eye_rot_deg", 0.0, 30.0),
            )
            if not lo <= getattr(self, k) <= hi
        ]
        if self.lag_min_s > self.lag_max_s:
            problems.append(f"lag_min_s {self.lag_min_s} must be <= lag_max_s {self.lag_max_s}")
        require(not problems, "trainer: " + "; ".join(problems))

    @property
    def smoothing_delay_s(self) -> float:
        """Group delay at low frequency of the critically damped follower: ``2 / omega_n``."""
        return 2.0 / (2.0 * np.pi * self.smoothing_hz)


def human_start_b(body: OperatorBody, arm: str) -> np.ndarray:
    """The common starting hand position (body frame): elbow at 90°, forearm forward and slightly out."""
    L1, L2 = body.upper_arm_m, body.forearm_m + 0.5 * body.hand_m
    return body.shoulder_b(arm) + np.array([L2 * 0.95, side_sign(arm) * 0.3 * L2, -L1])


@dataclass(frozen=True)
class WorkspaceMap:
    """Body-dependent map from a hand pose (body frame) to a Baxter hand target (base frame)."""

    body: OperatorBody
    arm: str

    def position(self, hand_pos_b: np.ndarray) -> np.ndarray:
        """``(n, 3)`` hand positions → ``(n, 3)`` Baxter hand targets (m)."""
        u = (np.atleast_2d(hand_pos_b) - self.body.shoulder_b(self.arm)) / self.body.reach_m
        return hand_target_position(self.arm, u, R_MAX)

    def rotation(self, hand_rotvec_b: np.ndarray) -> Rotation:
        """Hand orientations (rotation vectors, body frame) → Baxter hand orientations."""
        g = baxter_arm_geometry(self.arm)
        R_delta = (
            Rotation.from_rotvec(np.atleast_2d(hand_rotvec_b)) * neutral_controller_rotation(self.arm).inv()
        )
        return R_delta * Rotation.from_matrix(g.R_hand0)


def critically_damped(x: np.ndarray, omega: float, dt_s: float) -> np.ndarray:
    """Second-order critically damped follower ``ÿ = ω² (x − y) − 2ω ẏ`` of the signal ``x (n, d)``.

    Discretised exactly for an input held over each frame (zero-order hold): with the error
    ``e = y − x`` and ``h = ω·dt``, one frame maps ``(e, ẏ)`` to
    ``e' = (e (1 + h) + ẏ dt) e^{−h}``, ``ẏ' = (ẏ (1 − h) − ω² dt e) e^{−h}`` — the closed-form
    solution of the critically damped system, whose eigenvalue ``e^{−h}`` lies inside the unit circle
    for every ``ω > 0`` and frame period. (A semi-implicit Euler step is stable only for
    ``h < 2√2 − 2 ≈ 0.83``, i.e. ``smoothing_hz`` below ≈ 5.3 Hz at 40 Hz, and diverged above.)
    """
    y, v = x[0].astype(float).copy(), np.zeros(x.shape[1])
    h = omega * dt_s
    decay = np.exp(-h)
    out = np.empty_like(x, dtype=float)
    for i in range(len(x)):
        e = y - x[i]
        e, v = (e * (1.0 + h) + v * dt_s) * decay, (v * (1.0 - h) - omega * omega * dt_s * e) * decay
        y = x[i] + e
        out[i] = y
    return out


def delayed(x: np.ndarray, lag_s: np.ndarray, dt_s: float) -> np.ndarray:
    """``x(t − lag(t))`` by linear interpolation (holding the first sample before t = 0)."""
    t = np.arange(len(x)) * dt_s
    tq = np.clip(t - lag_s, 0.0, None)
    return np.stack([np.interp(tq, t, x[:, j]) for j in range(x.shape[1])], axis=1)


@dataclass
class TrainerSession:
    """What the trainer did in one session: the targets it aimed for and its lag."""

    lag_s: np.ndarray  # (n,) reaction lag per frame
    dt_s: float  # frame period
    target_pos_m: np.ndarray  # (n, 3) Baxter hand targets, base frame
    target_quat_xyzw: np.ndarray  # (n, 4)


def trainer_targets(
    wmap: WorkspaceMap,
    hand_pos_b: np.ndarray,
    hand_rotvec_b: np.ndarray,
    dt_s: float,
    rng: np.random.Generator,
    params: TrainerParams | None = None,
) -> TrainerSession:
    """Steps 1–4 of the module docstring: lag, map, smoothing, tracking error."""
    tp = params or TrainerParams()
    n = len(hand_pos_b)
    lo, hi = tp.lag_min_s, tp.lag_max_s
    lag = np.clip(rng.uniform(lo, hi) + ou_process(rng, n, 1, tp.lag_jitter_s, 2.0, dt_s)[:, 0], lo, hi)
    p = delayed(hand_pos_b, lag, dt_s)
    w = delayed(hand_rotvec_b, lag, dt_s)
    omega = 2 * np.pi * tp.smoothing_hz
    p_b = critically_damped(wmap.position(p), omega, dt_s) + ou_process(rng, n, 3, tp.by_eye_pos_m, 1.5, dt_s)
    rv_b = critically_damped(wmap.rotation(w).as_rotvec(), omega, dt_s)
    err = Rotation.from_rotvec(ou_process(rng, n, 3, np.deg2rad(tp.by_eye_rot_deg), 1.5, dt_s))
    quat = (err * Rotation.from_rotvec(rv_b)).as_quat()
    return TrainerSession(lag, dt_s, p_b, quat)


def comfortable_posture(arm: str, target: pin.SE3 | tuple, q_warm: np.ndarray) -> IKResult:
    """The trainer's posture for one hand target: settled IK from the habit, else from ``q_warm``.

    Solving from :data:`REST_RAD` every time makes the posture a function of the target; when that
    solve does not reach the target (a far or awkward pose), the warm start from the previous
    posture is tried and the better of the two kept (reaching the target first, then nearer the habit).
    """
    kin = baxter_kinematics()
    kw = posture_ik_options(arm)
    idx, q_rest = kw["joints"], kw["q_rest_rad"]
    res = kin.ik(target, hand_frame(arm), q_rest, **kw)
    if res.success:
        return res
    warm = kin.ik(target, hand_frame(arm), q_warm, **kw)

    def preference(r: IKResult) -> tuple[bool, float]:
        return (not r.success, float(np.linalg.norm(r.q_rad[idx] - q_rest[idx])))

    return min((res, warm), key=preference)


def solve_arm(arm: str, targets: TrainerSession, q_start: np.ndarray | None = None) -> np.ndarray:
    """Steps 5–6: ``(n, 7)`` arm joint angles (rad, ``ARM_JOINTS`` order) along the targets.

    Each frame's :func:`comfortable_posture` is approached at most at :data:`JOINT_SPEED_RAD_S`
    (the frame period is ``targets.dt_s``) from the previous frame's joints.
    """
    kin = baxter_kinematics()
    idx = kin.joint_indices(joint_names(arm))
    q = rest_q(arm) if q_start is None else q_start.copy()
    step = JOINT_SPEED_RAD_S * targets.dt_s
    out = np.empty((len(targets.target_pos_m), 7))
    for i, (p, quat) in enumerate(zip(targets.target_pos_m, targets.target_quat_xyzw, strict=True)):
        want = comfortable_posture(arm, (p, quat), q).q_rad[idx]
        q[idx] = want if i == 0 and q_start is None else q[idx] + np.clip(want - q[idx], -step, step)
        out[i] = q[idx]
    return out


def true_ik(
    arm: str, wmap: WorkspaceMap, hand_pos_b: np.ndarray, hand_rotvec_b: np.ndarray, q0: np.ndarray
) -> np.ndarray:
    """The ideal correspondence (no lag, noise or smoothing): map + the trainer's posture; full q (14,)."""
    target = pin.SE3(wmap.rotation(hand_rotvec_b).as_matrix()[0], wmap.position(hand_pos_b)[0])
    return comfortable_posture(arm, target, q0).q_rad
