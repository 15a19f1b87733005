"""Per-operator calibration from the Vive alone, and body-normalised correspondence inputs.

Beyond the thesis: at the start of a session the operator holds two poses for a moment, as full-body
VR avatars are calibrated (the "T-pose" of SteamVR/VRChat full-body tracking):

* **arms out**: both arms stretched sideways, horizontal — the controllers sit at shoulder height,
  one reach out from each shoulder;
* **arms down**: both arms hanging — the controllers sit one reach below each shoulder.

From the median Vive poses of each hold (the median ignores a tracking glitch) the calibration
measures, with no knowledge of the body:

* the operator's facing: the body's lateral axis ``y`` is the horizontal direction from the right to
  the left controller in the arms-out pose, ``x = y × z`` (forward) and ``facing_yaw_rad`` its yaw
  in the room frame;
* ``reach_m``: the mean vertical drop of the two controllers from arms out to arms down;
* the shoulder centre relative to the headset, in that body-aligned frame: ``shoulder_x_m``
  (forward; the controllers of stretched arms lie in the shoulders' frontal plane),
  ``shoulder_z_m`` (up; the arms-out controllers are at shoulder height) and
  ``shoulder_half_width_m`` (half the arm span minus one reach).

These five numbers are the dataset columns ``observation.calibration`` (:data:`CALIBRATION_NAMES`),
constant over an episode, so a real Vive session that records the two poses carries them too.
:func:`normalise_state` turns ``observation.state`` into body-normalised inputs: each controller's
position relative to its own (estimated) shoulder in units of the operator's reach, rotated into the
body-aligned frame, and its orientation rotated likewise. Models trained ``--calibrated`` take these.

How a person holds the poses (simulated by :func:`simulate_calibration`, each set once from what
people do): a held pose is not exact — the arm elevation and the forward angle scatter by
``N(0, 4°)`` (people hold "horizontal" to a few degrees), elbows are slightly soft (the reach is
``1 − |N(0.02, 0.01)|`` of the straight arm), hanging hands sit ``N(5°, 3°)`` in front of the thighs;
the torso sways (OU, 1 cm) and the head jitters (2°) as in the session; the Vive adds its noise and
glitches. Each hold lasts :data:`HOLD_S` = 1.5 s (40 Hz).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial.transform import Rotation

from mimic.errors import MimicError
from mimic.sources import vive_body as vb

CALIBRATION_NAMES = ("shoulder_x_m", "shoulder_half_width_m", "shoulder_z_m", "reach_m", "facing_yaw_rad")
POSES = ("arms_out", "arms_down")
DEVICES = ("headset", "left", "right")
HOLD_S = 1.5
MIN_DROP_M = 0.25  # the hands must drop at least this far between the poses (a reach is >= 0.5 m)
MIN_SPAN_M = 0.8  # arms out: the controllers at least this far apart (an adult arm span is >= 1.4 m)


class CalibrationError(MimicError):
    """A calibration pose that cannot be measured (hands not moved, arms not spread, missing data)."""


def measure_calibration(holds: dict[str, dict[str, np.ndarray]], source: str = "calibration") -> np.ndarray:
    """The five :data:`CALIBRATION_NAMES` values from Vive room-frame poses ``holds[pose][device] (n, 7)``.

    Every problem (a missing pose or device, hands that did not move, arms not spread) is reported in
    one :class:`CalibrationError` that names ``source``.
    """
    problems = [
        f"pose {p!r} has no {d!r} samples"
        for p in POSES
        for d in DEVICES
        if len(holds.get(p, {}).get(d, ())) == 0
    ]
    if problems:
        raise CalibrationError(f"{source}: " + "; ".join(problems))
    med = {p: {d: np.median(np.asarray(holds[p][d])[:, :3], axis=0) for d in DEVICES} for p in POSES}
    out, down = med["arms_out"], med["arms_down"]
    lateral = out["left"] - out["right"]
    lateral[2] = 0.0
    span = float(np.linalg.norm(lateral))
    drops = [float(out[h][2] - down[h][2]) for h in ("left", "right")]
    if span < MIN_SPAN_M:
        problems.append(
            f"arms-out controllers are {span:.2f} m apart horizontally; need >= {MIN_SPAN_M} m (arms stretched sideways)"
        )
    for h, drop in zip(("left", "right"), drops, strict=True):
        if drop < MIN_DROP_M:
            problems.append(
                f"the {h} hand dropped {drop:.3f} m from arms out to arms down; need >= {MIN_DROP_M} m "
                "(the hands were not moved between the poses)"
            )
    if problems:
        raise CalibrationError(f"{source}: calibration pose cannot be measured: " + "; ".join(problems))
    y = lateral / span
    yaw = float(np.arctan2(-y[0], y[1]))  # x = y × z = (y1, -y0, 0)
    R = Rotation.from_euler("z", yaw).inv()
    rel = {h: R.apply(out[h] - out["headset"]) for h in ("left", "right")}
    reach = float(np.mean(drops))
    half_span = 0.5 * float(rel["left"][1] - rel["right"][1])
    return np.array(
        [
            0.5 * (rel["left"][0] + rel["right"][0]),
            half_span - reach,
            0.5 * (rel["left"][2] + rel["right"][2]),
            reach,
            yaw,
        ]
    )


def true_calibration(body: vb.OperatorBody) -> np.ndarray:
    """What a perfect calibration of ``body`` would measure (standing still, looking straight ahead)."""
    head_b = body.neck_b() + np.array([vb.HEADSET_FORWARD_M, 0.0, body.eye_above_chin_m])
    s = body.shoulder_b("left") - head_b
    return np.array([s[0], body.shoulder_half_width_m, s[2], body.reach_m, body.facing_yaw_rad])


def simulate_calibration(
    body: vb.OperatorBody,
    rng: np.random.Generator,
    population: vb.Population | None = None,
    fps: float = 40.0,
) -> dict[str, dict[str, np.ndarray]]:
    """The Vive poses of the two holds (module docstring): ``holds[pose][device] (n, 7)`` room frame."""
    dt = 1.0 / fps
    n = round(HOLD_S * fps)
    holds: dict[str, dict[str, np.ndarray]] = {}
    for pose in POSES:
        poses_w = {}
        for arm in ("left", "right"):
            reach = body.reach_m * (1.0 - abs(rng.normal(0.02, 0.01)))
            if pose == "arms_out":
                elev, fwd = np.deg2rad(rng.normal(0.0, 4.0, 2))
                d = np.array([np.sin(fwd), vb.side_sign(arm) * np.cos(fwd), 0.0]) * np.cos(elev)
                d[2] = np.sin(elev)
            else:
                fwd = np.deg2rad(rng.normal(5.0, 3.0))
                d = np.array([np.sin(fwd), 0.0, -np.cos(fwd)])
            p = body.shoulder_b(arm) + reach * d
            rv = vb.neutral_controller_rotation(arm).as_rotvec()
            poses_w[arm] = vb.body_to_world(body, np.tile(p, (n, 1)), np.tile(rv, (n, 1)))
        neck = body.neck_b() + vb.ou_process(rng, n, 3, 0.01, 3.0, dt) * np.array([1.0, 1.0, 0.3])
        R_head = Rotation.from_rotvec(vb.ou_process(rng, n, 3, np.deg2rad(2.0), 1.0, dt))
        head = neck + R_head.apply(np.array([vb.HEADSET_FORWARD_M, 0.0, body.eye_above_chin_m]))
        poses_w["headset"] = vb.body_to_world(body, head, R_head.as_rotvec())
        holds[pose] = {d: vb.vive_measure(poses_w[d], dt, rng, population)[0] for d in DEVICES}
    return holds


def normalise_state(state: np.ndarray, calibration: np.ndarray) -> np.ndarray:
    """Body-normalised inputs ``(n, 14)`` (or ``(14,)``) from ``observation.state`` and the calibration.

    Per controller ``h`` (layout ``[left 7, right 7]``, position then quaternion xyzw):
    ``u_h = (R_yawᵀ p_h − s_h) / reach`` with ``s_h = (shoulder_x, ±half_width, shoulder_z)`` (+ left),
    and ``q_h ← R_yawᵀ q_h`` (w ≥ 0). ``calibration`` is ``(5,)`` or one row per state.
    """
    X = np.asarray(state, dtype=np.float64)
    single = X.ndim == 1
    if single and np.ndim(calibration) == 1:
        return _normalise_row(X, np.asarray(calibration, dtype=np.float64))
    X = np.atleast_2d(X)
    C = np.broadcast_to(np.atleast_2d(np.asarray(calibration, dtype=np.float64)), (len(X), 5))
    out = np.empty_like(X)
    # R_yawᵀ in plain numpy (a z rotation by −yaw): positions by cos/sin, quaternions by the product
    # q_z ⊗ q with q_z = (0, 0, sin(−yaw/2), cos(−yaw/2)) (xyzw)
    c, s_ = np.cos(C[:, 4]), np.sin(C[:, 4])
    qz, qw = np.sin(-0.5 * C[:, 4]), np.cos(-0.5 * C[:, 4])
    for k, sign in ((0, 1.0), (7, -1.0)):
        px, py, pz = X[:, k], X[:, k + 1], X[:, k + 2]
        out[:, k] = (c * px + s_ * py - C[:, 0]) / C[:, 3]
        out[:, k + 1] = (-s_ * px + c * py - sign * C[:, 1]) / C[:, 3]
        out[:, k + 2] = (pz - C[:, 2]) / C[:, 3]
        x, y, z, w = X[:, k + 3], X[:, k + 4], X[:, k + 5], X[:, k + 6]
        q = np.stack([qw * x - qz * y, qw * y + qz * x, qw * z + qz * w, qw * w - qz * z], axis=1)
        out[:, k + 3 : k + 7] = q * np.where(q[:, 3:4] < 0, -1.0, 1.0)
    return out[0] if single else out


def _normalise_row(x: np.ndarray, cal: np.ndarray) -> np.ndarray:
    """:func:`normalise_state` of one row in plain float arithmetic (the teleop loop's per-frame call).

    The same formulas as the batch path; on one row numpy's per-call overhead is most of the cost
    (~70 µs there against a few µs here). ``tests/sources/test_vive_calibration.py`` checks both agree.
    """
    sx, hw, sz, reach, yaw = (float(v) for v in cal)
    c, s_ = math.cos(yaw), math.sin(yaw)
    qz, qw = math.sin(-0.5 * yaw), math.cos(-0.5 * yaw)
    v = x.tolist()
    out = [0.0] * len(v)
    for k, sign in ((0, 1.0), (7, -1.0)):
        px, py, pz = v[k], v[k + 1], v[k + 2]
        out[k] = (c * px + s_ * py - sx) / reach
        out[k + 1] = (-s_ * px + c * py - sign * hw) / reach
        out[k + 2] = (pz - sz) / reach
        qx, qy, qzz, qww = v[k + 3], v[k + 4], v[k + 5], v[k + 6]
        q = (qw * qx - qz * qy, qw * qy + qz * qx, qw * qzz + qz * qww, qw * qww - qz * qzz)
        f = -1.0 if q[3] < 0 else 1.0
        out[k + 3 : k + 7] = [f * e for e in q]
    return np.array(out)
