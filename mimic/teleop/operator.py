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
* **re-targets a pushed box where it lies, and gives up when the box fell off the table**
  (:mod:`mimic.teleop.pick_place_phases`);
* **gives up at the time limit** (the trial's ``max_seconds``, 60 s in the thesis);
* **calibrates first** (:mod:`mimic.sources.vive_calibration`): arms out, arms down, measured by the
  Vive alone, for models trained ``--calibrated``.

The body and the Vive's noise come from the population of the demonstrators' recipe (``population``;
None: the default population). After each servo step ``at_boundary`` / ``at_wrist_limit`` say whether
the range stopped the hand / the wrist (for Table IV's per-phase figures).
"""

from __future__ import annotations

import math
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
_DEG2, _DEG3 = float(np.deg2rad(2.0)), float(np.deg2rad(3.0))  # head and resting-wrist sway (rad)
_TORSO_AXES = np.array([1.0, 1.0, 0.3])  # torso sway: mostly horizontal
_STOPPED_M = 1e-6  # a servo step cut by more than this was stopped by the range (the Vive's noise is 1 mm)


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


def demonstrator_hands(root: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """The right hand in every frame of a ``vive-baxter`` dataset, read through its calibration columns.

    Returns ``(u (n, 3), wrist_rad (n,))``: the controller relative to the measured shoulder in units
    of the measured reach (body frame), and its rotation away from the relaxed grip (rad).
    """
    d = load_correspondence(root)
    if d.calibration is None:
        raise DatasetError(f"{root}: the operator's range needs the column {CALIBRATION}; record it again")
    d = d.for_arm("right")
    Z = normalise_state(d.X, cast(np.ndarray, d.calibration))  # checked above; for_arm keeps the column
    R_rel = vb.neutral_controller_rotation("right").inv() * Rotation.from_quat(Z[:, 10:14])
    return Z[:, 7:10], np.linalg.norm(R_rel.as_rotvec(), axis=1)


def hand_range_from_dataset(root: str | Path) -> HandRange:
    """The right hand's range in a ``vive-baxter`` dataset, from its Vive poses and calibration columns."""

    u, wrist_rad = demonstrator_hands(root)
    lo, hi = np.percentile(u, RANGE_PERCENTILES, axis=0)
    wrist = float(np.percentile(wrist_rad, RANGE_PERCENTILES[1]))
    return HandRange(lo, hi, wrist, str(root))


# Rotation algebra of one frame in plain numpy/float arithmetic (xyzw quaternions): scipy's
# ``Rotation`` costs 10–60 µs per construction or product here, and the teleop loop does a dozen a
# frame. Each function follows scipy's own algorithm (scipy.spatial.transform, 1.18), so results
# agree with it to rounding (tests/teleop/test_operator_rotations.py).


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a ⊗ b`` of xyzw quaternions (the rotation ``a · b``), not normalised."""
    ax, ay, az, aw = a.tolist()
    bx, by, bz, bw = b.tolist()
    return np.array(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ]
    )


def _qcompose(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``Rotation(a) * Rotation(b)`` as scipy composes it: the product, normalised."""
    q = _qmul(a, b)
    return q / math.sqrt(float(q @ q))


def _qconj(q: np.ndarray) -> np.ndarray:
    """The inverse rotation of a unit quaternion (scipy's ``inv``)."""
    return q * _CONJ


_CONJ = np.array([-1.0, -1.0, -1.0, 1.0])


def _qexp(rotvec: np.ndarray) -> np.ndarray:
    """xyzw quaternion of a rotation vector (rad): scipy's ``from_rotvec`` (Taylor series below 1e-3 rad)."""
    x, y, z = rotvec.tolist()
    a2 = x * x + y * y + z * z
    a = math.sqrt(a2)
    s = 0.5 - a2 / 48.0 + a2 * a2 / 3840.0 if a <= 1e-3 else math.sin(0.5 * a) / a
    return np.array([s * x, s * y, s * z, math.cos(0.5 * a)])


def _qlog(q: np.ndarray) -> np.ndarray:
    """Rotation vector of a unit xyzw quaternion: scipy's ``as_rotvec`` (canonical w ≥ 0 first)."""
    x, y, z, w = q.tolist()
    if w < 0 or (w == 0 and (x < 0 or (x == 0 and (y < 0 or (y == 0 and z < 0))))):
        x, y, z, w = -x, -y, -z, -w
    angle = 2.0 * math.atan2(math.sqrt(x * x + y * y + z * z), w)
    if angle <= 1e-3:
        a2 = angle * angle
        scale = 2.0 + a2 / 12.0 + 7.0 * a2 * a2 / 2880.0
    else:
        scale = angle / math.sin(0.5 * angle)
    return np.array([scale * x, scale * y, scale * z])


def _quat_from_matrix(M: np.ndarray) -> np.ndarray:
    """Unit xyzw quaternion of a rotation matrix: scipy's ``from_matrix``.

    As in scipy, a non-positive determinant is an error and a matrix that is not orthogonal to
    scipy's tolerance (``isclose(M Mᵀ, I, atol=1e-12)``) is first replaced by its nearest rotation.
    """
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = M.tolist()
    if m00 * (m11 * m22 - m12 * m21) - m01 * (m10 * m22 - m12 * m20) + m02 * (m10 * m21 - m11 * m20) <= 0:
        raise ValueError(f"rotation matrix with a non-positive determinant: {M.tolist()}")
    if (np.abs(M @ M.T - _EYE3) > _ORTHO_TOL).any():
        U, _, Vt = np.linalg.svd(M)
        (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = (U @ Vt).tolist()
    tr = m00 + m11 + m22
    d = (m00, m11, m22, tr)
    k = d.index(max(d))  # the first maximum, as numpy's argmax
    if k == 0:
        q = [1 - tr + 2 * m00, m10 + m01, m20 + m02, m21 - m12]
    elif k == 1:
        q = [m10 + m01, 1 - tr + 2 * m11, m21 + m12, m02 - m20]
    elif k == 2:
        q = [m20 + m02, m21 + m12, 1 - tr + 2 * m22, m10 - m01]
    else:
        q = [m21 - m12, m02 - m20, m10 - m01, 1 + tr]
    v = np.array(q)
    return v / math.sqrt(float(v @ v))


_EYE3 = np.eye(3)
_ORTHO_TOL = 1e-12 + 1e-5 * _EYE3  # scipy's isclose(M Mᵀ, I, atol=1e-12) (rtol 1e-5)


def rotation_log(M: np.ndarray) -> np.ndarray:
    """Rotation vector of a rotation matrix, ``Rotation.from_matrix(M).as_rotvec()`` without scipy."""
    return _qlog(_quat_from_matrix(M))


def _qrot(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``v`` rotated by the unit xyzw quaternion ``q``: ``v + 2w (u × v) + 2 u × (u × v)``."""
    x, y, z, w = q.tolist()
    v0, v1, v2 = v.tolist()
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
    q_hand: np.ndarray = field(init=False)  # controlling hand orientation, body frame (xyzw quaternion)
    phase: str = "reach"
    phase_t: float = 0.0
    gripper_closed: bool = False
    retries: int = 0
    retargets: int = 0  # descents abandoned because the box was pushed (re-approached where it lies)
    descent_box: np.ndarray | None = None  # the box as seen when the current descent began
    calibration: np.ndarray = field(init=False)  # (5,) measured from the arms-out / arms-down holds
    population: vb.Population | None = None  # the Vive's noise (and the calibration's); None: the default
    at_boundary: bool = False  # the last servo step was stopped by the hand range (or the reach)
    at_wrist_limit: bool = False  # the last servo step was stopped by the wrist range

    def __post_init__(self) -> None:
        self.calibration = measure_calibration(
            simulate_calibration(self.body, self.rng, self.population),
            source=f"operator {self.body.demonstrator_id}",
        )
        pop = self.population or vb.Population()
        self._pos_noise, self._rot_noise = pop.vive_pos_noise_m, pop.vive_rot_noise_rad
        b = self.body  # frozen: what depends on the body alone is computed once
        self._shoulder_r, self._reach = b.shoulder_b("right"), b.reach_m
        self._q_neutral = vb.neutral_controller_rotation("right").as_quat()
        self._q_neutral_inv = _qconj(self._q_neutral)
        self._rest_b = b.shoulder_b("left") + np.array([0.30 * b.reach_m, -0.05, -0.75 * b.reach_m])
        self._neck_b = b.neck_b()
        self._eye_b = np.array([vb.HEADSET_FORWARD_M, 0.0, b.eye_above_chin_m])
        # ready posture: the demonstration start (elbow at 90°) with the hand raised 15 cm, so that
        # the robot, engaged at this pose, starts above the table
        self.hand_b = self._clip_reach(human_start_b(self.body, "right") + np.array([0.0, 0.0, 0.15]))
        self.q_hand = self._clip_wrist(self._q_neutral.copy())
        n = int(self.delay_s / self.dt_s)
        self._seen: deque[Seen] = deque(maxlen=max(n, 1))
        self._hand_hist: deque[np.ndarray] = deque(
            [self.hand_b.copy()] * int(0.3 / self.dt_s), maxlen=int(0.3 / self.dt_s)
        )
        self._scale = self.body.reach_m / baxter_arm_geometry("right").reach_m
        self._grip_seen: deque[np.ndarray] = deque(maxlen=max(round(DWELL_S / self.dt_s), 1))
        self._sway: dict[str, np.ndarray] = {k: np.zeros(3) for k in ("torso", "rest_p", "rest_r", "head")}
        self._ou_coef: dict[tuple[float, float], tuple[float, float]] = {}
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

    @property
    def R_hand(self) -> Rotation:
        """The controlling hand orientation (body frame) as a scipy rotation."""
        return Rotation.from_quat(self.q_hand)

    def _ou(self, key: str, sigma: float, tau_s: float, z: np.ndarray) -> np.ndarray:
        """One step of the Ornstein–Uhlenbeck sway ``key`` driven by the standard normals ``z`` (3,)."""
        coef = self._ou_coef.get((sigma, tau_s))
        if coef is None:
            a = np.exp(-self.dt_s / tau_s)
            coef = self._ou_coef[(sigma, tau_s)] = (float(a), float(sigma * np.sqrt(1 - a * a)))
        self._sway[key] = coef[0] * self._sway[key] + coef[1] * z
        return self._sway[key]

    def servo(self, goal_m: np.ndarray, R_goal: np.ndarray, seen: Seen) -> None:
        """One Vive frame of the visual servo (module docstring)."""
        v = K_P * self._scale * (goal_m - seen.grip_m)
        speed = np.linalg.norm(v)
        if speed > V_MAX_M_S:
            v *= V_MAX_M_S / speed
        # the operator moves the hand in its own body frame as it wants the gripper to move in the
        # robot's frame (the body and base frames are aligned by the workspace map: x forward, z up)
        want = self.hand_b + v * self.dt_s
        self.hand_b = self._clip_reach(want)
        d = want - self.hand_b
        self.at_boundary = float(d @ d) > _STOPPED_M**2
        w = K_R * rotation_log(R_goal @ seen.R_grip.T)
        wn = math.sqrt(float(w @ w))
        if wn > W_MAX_RAD_S:
            w *= W_MAX_RAD_S / wn
        q_want = _qcompose(_qexp(w * self.dt_s), self.q_hand)
        self.q_hand = self._clip_wrist(q_want)
        self.at_wrist_limit = self.q_hand is not q_want
        self._hand_hist.append(self.hand_b.copy())

    def place_hand(self, u: np.ndarray) -> None:
        """Put the controlling hand at ``u`` (shoulder-relative, / reach), kept inside the range; wrist relaxed."""
        self.hand_b = self._clip_reach(self._shoulder_r + self._reach * np.asarray(u, dtype=float))
        self.q_hand = self._clip_wrist(self._q_neutral.copy())
        self._hand_hist.extend([self.hand_b.copy()] * len(self._hand_hist))

    def _clip_reach(self, p_b: np.ndarray) -> np.ndarray:
        """The hand kept within the arm's reach and, given a :class:`HandRange`, inside it."""
        s, L = self._shoulder_r, self._reach
        d = p_b - s
        if self.hand_range is not None:
            d = L * np.clip(d / L, self.hand_range.u_lo, self.hand_range.u_hi)
        r = math.sqrt(float(d @ d))
        return s + d * min(max(r, 0.3 * L), 0.98 * L) / max(r, 1e-9)

    def _clip_wrist(self, q_hand: np.ndarray) -> np.ndarray:
        """The wrist (xyzw quaternion) turned at most ``hand_range.wrist_max_rad`` from the relaxed grip."""
        if self.hand_range is None:
            return q_hand
        rv = _qlog(_qcompose(self._q_neutral_inv, q_hand))
        a = math.sqrt(float(rv @ rv))
        if a <= self.hand_range.wrist_max_rad:
            return q_hand
        return _qcompose(self._q_neutral, _qexp(rv * self.hand_range.wrist_max_rad / a))

    def vive_state(self) -> np.ndarray:
        """``observation.state`` (14,) the Vive reports now (noise included).

        The same model as the demonstration generator (:mod:`mimic.sources.vive_body`), one frame at
        a time in plain quaternion algebra (xyzw; scipy's ``Rotation`` costs ~20 µs per call here).
        """
        # the frame's 30 standard normals in one draw, in the order of one draw per use: the four
        # sways, then position and rotation noise per device
        z = self.rng.standard_normal(30)
        rest = self._rest_b + self._ou("rest_p", 0.015, 2.0, z[0:3])
        q_rest = _qmul(self._q_neutral_left, _qexp(self._ou("rest_r", _DEG3, 2.0, z[3:6])))
        neck = self._neck_b + self._ou("torso", 0.01, 3.0, z[6:9]) * _TORSO_AXES
        lx, ly, lz = (self._hand_hist[0] - neck).tolist()
        yaw = 0.3 * math.atan2(ly, lx)
        pitch = -0.3 * math.atan2(lz, math.hypot(lx, ly))
        # scipy's extrinsic "zy": R = R_y(pitch) · R_z(yaw)
        q_yp = _qmul(_qexp(np.array([0.0, pitch, 0.0])), _qexp(np.array([0.0, 0.0, yaw])))
        q_head = _qmul(q_yp, _qexp(self._ou("head", _DEG2, 1.0, z[9:12])))
        head = neck + _qrot(q_head, self._eye_b)
        out = {}
        for i, (k, p, q) in enumerate(
            (("right", self.hand_b, self.q_hand), ("left", rest, q_rest), ("headset", head, q_head))
        ):
            pos = self._p0 + _qrot(self._q0, p) + self._pos_noise * z[12 + 6 * i : 15 + 6 * i]
            noise = _qexp(self._rot_noise * z[15 + 6 * i : 18 + 6 * i] / np.sqrt(3.0))
            quat = _qmul(noise, _qmul(self._q0, q))
            out[k] = np.concatenate([pos, quat if quat[3] >= 0 else -quat])
        return relative_state(out["left"], out["right"], out["headset"])

    def truth(self) -> tuple[np.ndarray, np.ndarray]:
        """The true controlling-hand pose (body frame): ``(pos (3,), rotvec (3,))`` — for the true-IK oracle."""
        return self.hand_b.copy(), _qlog(self.q_hand)
