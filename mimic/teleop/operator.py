"""A simulated VR teleoperator: sees the scene ~200 ms late and moves the Vive controllers to servo the gripper.

The operator is a demonstrator body (:mod:`mimic.sources.vive_body`) holding the right controller.
Every Vive frame it looks at what the headset shows — the gripper's grip site and the box, as they
were ``delay_s`` = 0.2 s ago (visual-feedback latency of VR teleoperation: display pipeline + human
visual reaction) — and moves the hand in its own body frame:

    v_h = clip(k_p · (L_h / L_b) · (g − p̂_grip), v_max),      ω_h = clip(k_r · log(R_g R̂_gripᵀ), ω_max)

i.e. a proportional visual servo (human manual tracking behaves like a delayed proportional
controller, McRuer's crossover model) with ``k_p`` = 2.5 /s and ``k_r`` = 2 /s (k·delay ≈ 0.5 rad,
stable), hand speed ≤ 0.4 m/s and wrist speed ≤ 1.5 rad/s; ``L_h / L_b`` is the operator's learned
sense of scale (own reach over Baxter's). The goal ``g`` comes from the task phase
(:mod:`mimic.teleop.pick_place`). The rotation goal keeps the gripper pointing down. The resting left
hand and the head sway as in the demonstration generator; the Vive adds its 1 mm / 0.5° noise.

What a person does, and so what the operator does (each parameter set once, for the reason given,
never per model):

* **stays inside the range the demonstrators covered** (:class:`HandRange`, read from the training
  dataset by :func:`hand_range_from_dataset`): a user of a learned teleoperation interface is shown
  what it was trained on and soon learns that outside it the robot stops following, so the hand
  stays in that range (each axis of the hand position relative to the shoulder, in units of the
  reach, within the extremes the demonstrators reached) and the wrist turns no further from the
  relaxed grip than the demonstrators' did — a person does not wind the wrist to 180° chasing a
  gripper that does not turn;
* **waits for a steady gripper before closing** (:data:`DWELL_S` = 0.4 s within
  :data:`GRASP_TOL_M` = 1.5 cm of the box, moving less than :data:`STEADY_M` = 1 cm): people home in
  and let the hand settle for a few hundred milliseconds before committing to a grasp
  (the deceleration phase of reach-to-grasp), and a VR user does not close on a gripper that is
  still jittering around the object; 1.5 cm is what the 4 cm box leaves between the open fingers;
* **lifts and retries**: when the box did not come up with the gripper, or the gripper could not be
  settled over the box within :data:`RETRY_S` = 8 s of descending, a person opens the hand, goes back
  up above the box and tries again instead of pressing on the table;
* **gives up at the time limit** (the trial's ``max_seconds``, 60 s in the thesis);
* **calibrates first** (:mod:`mimic.sources.vive_calibration`): arms out, arms down, measured by the
  Vive alone, for models trained ``--calibrated``.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import cast

import numpy as np
from scipy.spatial.transform import Rotation

from mimic.errors import DatasetError
from mimic.policies.correspondence.data import CALIBRATION, load_correspondence
from mimic.sources import vive_body as vb
from mimic.sources.vive import relative_state
from mimic.sources.vive_calibration import measure_calibration, normalise_state, simulate_calibration
from mimic.sources.vive_trainer import baxter_arm_geometry, human_start_b

K_P, K_R = 2.5, 2.0  # visual-servo gains (1/s)
V_MAX_M_S, W_MAX_RAD_S = 0.4, 1.5
PHASES = ("reach", "descend", "grasp", "lift", "carry", "lower", "release", "retreat", "done")
DWELL_S = 0.4  # the gripper must stay on target this long before the operator closes it
GRASP_TOL_M = 1.5e-2  # on target: the seen grip site within this of the box centre
STEADY_M = 1.0e-2  # steady: the seen grip site moved less than this over the dwell
RETRY_S = 8.0  # descending this long without a steady grasp position: lift and retry
RANGE_PERCENTILES = (0.0, 100.0)  # the demonstrators' range (per axis) the operator keeps to: their extremes


@dataclass(frozen=True)
class HandRange:
    """The range of the controlling (right) hand the demonstrators covered (body-normalised units).

    ``u`` is the hand position relative to the shoulder over the reach, in the body frame (x forward,
    y left, z up); ``wrist_max_rad`` bounds the controller's rotation away from the relaxed grip.
    """

    u_lo: np.ndarray  # (3,)
    u_hi: np.ndarray  # (3,)
    wrist_max_rad: float
    source: str = ""  # the dataset it was read from


def hand_range_from_dataset(root: str | Path) -> HandRange:
    """The right hand's range in a ``vive-baxter`` dataset, from its Vive poses and calibration columns."""

    d = load_correspondence(root)
    if d.calibration is None:
        raise DatasetError(f"{root}: the operator's range needs the column {CALIBRATION}; record it again")
    d = d.for_arm("right")
    Z = normalise_state(d.X, cast(np.ndarray, d.calibration))  # checked above; for_arm keeps the column
    lo, hi = np.percentile(Z[:, 7:10], RANGE_PERCENTILES, axis=0)
    R_rel = vb.neutral_controller_rotation("right").inv() * Rotation.from_quat(Z[:, 10:14])
    wrist = float(np.percentile(np.linalg.norm(R_rel.as_rotvec(), axis=1), RANGE_PERCENTILES[1]))
    return HandRange(lo, hi, wrist, str(root))


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a ⊗ b`` of xyzw quaternions (the rotation ``a · b``)."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ]
    )


def _qexp(rotvec: np.ndarray) -> np.ndarray:
    """xyzw quaternion of a rotation vector (rad)."""
    a = float(np.sqrt(rotvec @ rotvec))
    s = 0.5 - a * a / 48.0 if a < 1e-6 else np.sin(0.5 * a) / a
    return np.array([s * rotvec[0], s * rotvec[1], s * rotvec[2], np.cos(0.5 * a)])


def _qrot(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``v`` rotated by the unit xyzw quaternion ``q``: ``v + 2w (u × v) + 2 u × (u × v)``."""
    x, y, z, w = q
    v0, v1, v2 = v
    t0, t1, t2 = 2.0 * (y * v2 - z * v1), 2.0 * (z * v0 - x * v2), 2.0 * (x * v1 - y * v0)
    return np.array(
        [v0 + w * t0 + y * t2 - z * t1, v1 + w * t1 + z * t0 - x * t2, v2 + w * t2 + x * t1 - y * t0]
    )


@dataclass
class Seen:
    """What the operator perceives (world frame): grip site position/rotation, box position."""

    grip_m: np.ndarray
    R_grip: np.ndarray
    box_m: np.ndarray


@dataclass
class Operator:
    """The teleoperator's body, hand state and task phase."""

    body: vb.OperatorBody
    dt_s: float
    rng: np.random.Generator
    delay_s: float = 0.2
    hand_range: HandRange | None = None  # None: only the reach limits (no dataset given)
    hand_b: np.ndarray = field(init=False)  # controlling (right) hand position, body frame
    R_hand: Rotation = field(init=False)  # controlling hand orientation, body frame
    phase: str = "reach"
    phase_t: float = 0.0
    gripper_closed: bool = False
    retries: int = 0
    calibration: np.ndarray = field(init=False)  # (5,) measured from the arms-out / arms-down holds

    def __post_init__(self) -> None:
        self.calibration = measure_calibration(
            simulate_calibration(self.body, self.rng), source=f"operator {self.body.demonstrator_id}"
        )
        # ready posture: the demonstration start (elbow at 90°) with the hand raised 15 cm, so that
        # the robot, engaged at this pose, starts above the table
        self.hand_b = self._clip_reach(human_start_b(self.body, "right") + np.array([0.0, 0.0, 0.15]))
        self.R_hand = self._clip_wrist(vb.neutral_controller_rotation("right"))
        n = int(self.delay_s / self.dt_s)
        self._seen: deque[Seen] = deque(maxlen=max(n, 1))
        self._hand_hist: deque[np.ndarray] = deque(
            [self.hand_b.copy()] * int(0.3 / self.dt_s), maxlen=int(0.3 / self.dt_s)
        )
        self._scale = self.body.reach_m / baxter_arm_geometry("right").reach_m
        self._grip_seen: deque[np.ndarray] = deque(maxlen=max(round(DWELL_S / self.dt_s), 1))
        self._sway = {k: np.zeros(3) for k in ("torso", "rest_p", "rest_r", "head")}
        self._q_neutral_left = vb.neutral_controller_rotation("left").as_quat()
        p0, R0 = self.body.T_world_body()
        self._p0, self._q0 = p0, R0.as_quat()

    def see(self, seen: Seen) -> Seen:
        """Push the current scene; return what reaches the operator's awareness now (``delay_s`` old)."""
        self._seen.append(seen)
        return self._seen[0]

    def note_seen(self, grip_m: np.ndarray) -> None:
        """Remember where the gripper was seen (the last :data:`DWELL_S` of frames)."""
        self._grip_seen.append(np.asarray(grip_m, dtype=float).copy())

    def steady_on(self, target_m: np.ndarray, tol_m: float, steady_m: float, dwell_s: float) -> bool:
        """Whether the seen gripper stayed within ``tol_m`` of ``target_m`` and within ``steady_m`` of
        its own mean for the last ``dwell_s`` (at most :data:`DWELL_S`) seconds."""
        n = round(dwell_s / self.dt_s)
        if len(self._grip_seen) < n:
            return False
        P = np.asarray(list(self._grip_seen)[-n:])
        on = np.linalg.norm(P - np.asarray(target_m), axis=1).max() <= tol_m
        return bool(on and np.linalg.norm(P - P.mean(0), axis=1).max() <= steady_m)

    def _ou(self, key: str, sigma: float, tau_s: float) -> np.ndarray:
        a = np.exp(-self.dt_s / tau_s)
        self._sway[key] = a * self._sway[key] + sigma * np.sqrt(1 - a * a) * self.rng.standard_normal(3)
        return self._sway[key]

    def servo(self, goal_m: np.ndarray, R_goal: np.ndarray, seen: Seen) -> None:
        """One Vive frame of the visual servo (module docstring)."""
        v = K_P * self._scale * (goal_m - seen.grip_m)
        speed = np.linalg.norm(v)
        if speed > V_MAX_M_S:
            v *= V_MAX_M_S / speed
        # the operator moves the hand in its own body frame as it wants the gripper to move in the
        # robot's frame (the body and base frames are aligned by the workspace map: x forward, z up)
        self.hand_b = self._clip_reach(self.hand_b + v * self.dt_s)
        w = K_R * Rotation.from_matrix(R_goal @ seen.R_grip.T).as_rotvec()
        wn = np.linalg.norm(w)
        if wn > W_MAX_RAD_S:
            w *= W_MAX_RAD_S / wn
        self.R_hand = self._clip_wrist(Rotation.from_rotvec(w * self.dt_s) * self.R_hand)
        self._hand_hist.append(self.hand_b.copy())

    def _clip_reach(self, p_b: np.ndarray) -> np.ndarray:
        """The hand kept within the arm's reach and, given a :class:`HandRange`, inside it."""
        s = self.body.shoulder_b("right")
        L = self.body.reach_m
        d = p_b - s
        if self.hand_range is not None:
            d = L * np.clip(d / L, self.hand_range.u_lo, self.hand_range.u_hi)
        r = np.linalg.norm(d)
        return s + d * np.clip(r, 0.3 * L, 0.98 * L) / max(r, 1e-9)

    def _clip_wrist(self, R_hand: Rotation) -> Rotation:
        """The wrist turned at most ``hand_range.wrist_max_rad`` from the relaxed grip."""
        if self.hand_range is None:
            return R_hand
        neutral = vb.neutral_controller_rotation("right")
        rv = (neutral.inv() * R_hand).as_rotvec()
        a = float(np.linalg.norm(rv))
        if a <= self.hand_range.wrist_max_rad:
            return R_hand
        return neutral * Rotation.from_rotvec(rv * self.hand_range.wrist_max_rad / a)

    def vive_state(self) -> np.ndarray:
        """``observation.state`` (14,) the Vive reports now (noise included).

        The same model as the demonstration generator (:mod:`mimic.sources.vive_body`), one frame at
        a time in plain quaternion algebra (xyzw; scipy's ``Rotation`` costs ~20 µs per call here).
        """
        b = self.body
        rest = (
            b.shoulder_b("left")
            + np.array([0.30 * b.reach_m, -0.05, -0.75 * b.reach_m])
            + self._ou("rest_p", 0.015, 2.0)
        )
        q_rest = _qmul(self._q_neutral_left, _qexp(self._ou("rest_r", np.deg2rad(3.0), 2.0)))
        neck = b.neck_b() + self._ou("torso", 0.01, 3.0) * np.array([1.0, 1.0, 0.3])
        look = self._hand_hist[0] - neck
        yaw = 0.3 * np.arctan2(look[1], look[0])
        pitch = -0.3 * np.arctan2(look[2], np.hypot(look[0], look[1]))
        # scipy's extrinsic "zy": R = R_y(pitch) · R_z(yaw)
        q_yp = _qmul(_qexp(np.array([0.0, pitch, 0.0])), _qexp(np.array([0.0, 0.0, yaw])))
        q_head = _qmul(q_yp, _qexp(self._ou("head", np.deg2rad(2.0), 1.0)))
        head = neck + _qrot(q_head, np.array([vb.HEADSET_FORWARD_M, 0.0, b.eye_above_chin_m]))
        out = {}
        for k, p, q in (
            ("right", self.hand_b, self.R_hand.as_quat()),
            ("left", rest, q_rest),
            ("headset", head, q_head),
        ):
            pos = self._p0 + _qrot(self._q0, p) + vb.VIVE_POS_NOISE_M * self.rng.standard_normal(3)
            noise = _qexp(vb.VIVE_ROT_NOISE_RAD * self.rng.standard_normal(3) / np.sqrt(3.0))
            quat = _qmul(noise, _qmul(self._q0, q))
            out[k] = np.concatenate([pos, quat if quat[3] >= 0 else -quat])
        return relative_state(out["left"], out["right"], out["headset"])

    def truth(self) -> tuple[np.ndarray, np.ndarray]:
        """The true controlling-hand pose (body frame): ``(pos (3,), rotvec (3,))`` — for the true-IK oracle."""
        return self.hand_b.copy(), self.R_hand.as_rotvec()
