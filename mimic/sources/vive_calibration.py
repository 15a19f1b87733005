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
:func:`~mimic.data.kinds.vive_baxter.normalise_state` (in the kind module, re-exported here) turns ``observation.state`` into body-normalised inputs: each controller's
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

import numpy as np
from scipy.spatial.transform import Rotation

from mimic.data.kinds.vive_baxter import CALIBRATION_NAMES, normalise_state
from mimic.errors import MimicError
from mimic.sources import vive_body as vb

POSES = ("arms_out", "arms_down")
__all__ = [
    "CALIBRATION_NAMES",
    "CalibrationError",
    "measure_calibration",
    "normalise_state",
    "simulate_calibration",
    "true_calibration",
]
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
