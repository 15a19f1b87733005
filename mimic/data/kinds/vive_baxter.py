"""The ``vive-baxter`` kind: its feature schema, column names and the readers' helpers.

Written once here and shared by the source that records the kind (:mod:`mimic.sources.vive`), the
policies that read it (:mod:`mimic.policies.correspondence`), the evaluation and the teleoperation:

* the features (every dimension named, poses ``x y z qx qy qz qw``): ``observation.vive.headset|left|right``
  (room frame), ``observation.state`` (14, :data:`STATE_NAMES`: ``[left, right]`` controllers with the
  headset translation subtracted), ``action`` (7 arm joints), ``observation.eef`` (7, FK hand pose),
  ``observation.calibration`` (5, :data:`CALIBRATION_NAMES`) and ``demonstrator``;
* the calibration normalisation (:func:`normalise_state`: each controller relative to its own
  estimated shoulder in units of the operator's reach, rotated into the body-aligned frame; the
  calibration itself is measured by :mod:`mimic.sources.vive_calibration`);
* the trainer-lag estimate from the data alone (:func:`estimate_lag`, :func:`align_pairs`; the
  method is described in :mod:`mimic.sources.vive_lag`) and the column reader :func:`read_columns`;
* the controller's neutral grip (:func:`neutral_controller_rotation`): how a relaxed hand holds a
  Vive controller, a convention of the device shared by the simulated people and the no-oracle
  IK baselines.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from scipy.ndimage import gaussian_filter1d
from scipy.spatial.transform import Rotation

from mimic.data.io import _to_numpy, load_dataset
from mimic.data.spec import pose_names, scalar, vector
from mimic.errors import DatasetError

KIND = "vive-baxter"
FPS = 40
ARM_JOINTS = ("s0", "s1", "e0", "e1", "w0", "w1", "w2")  # per-arm joint order (Baxter SDK)
STATE_NAMES = tuple(pose_names("left.") + pose_names("right."))  # layout of observation.state
STATE_SLICES = {"left": slice(0, 7), "right": slice(7, 14)}  # each controller's pose in observation.state
CALIBRATION_NAMES = ("shoulder_x_m", "shoulder_half_width_m", "shoulder_z_m", "reach_m", "facing_yaw_rad")
STATE = "observation.state"
ACTION = "action"
EEF = "observation.eef"
CALIBRATION = "observation.calibration"
DEMONSTRATOR = "demonstrator"
HANDS = ("observation.vive.left", "observation.vive.right")
REQUIRED = (STATE, ACTION, EEF, DEMONSTRATOR)
MAX_HAND_SPEED_M_S = 1.5
MAX_LAG_S = 1.0
SMOOTH_S = 0.15  # SD of the Gaussian smoothing of both velocity tracks (zero phase)


def features() -> dict[str, dict[str, Any]]:
    """The LeRobot features of a ``vive-baxter`` dataset."""
    return {
        "observation.vive.headset": vector(pose_names("headset.")),
        "observation.vive.left": vector(pose_names("left.")),
        "observation.vive.right": vector(pose_names("right.")),
        STATE: vector(list(STATE_NAMES)),
        ACTION: vector(list(ARM_JOINTS)),
        EEF: vector(pose_names("hand.")),
        CALIBRATION: vector(list(CALIBRATION_NAMES)),
        DEMONSTRATOR: scalar("demonstrator_id"),
    }


def side_sign(arm: str) -> float:
    """+1 for the left side (the body frame's y points left), −1 for the right."""
    return 1.0 if arm == "left" else -1.0


def neutral_controller_rotation(arm: str) -> Rotation:
    """Body-frame orientation of a controller held in a relaxed grip: pointing forward, tilted 30° down."""
    return Rotation.from_euler("y", np.deg2rad(30.0)) * Rotation.from_euler(
        "x", side_sign(arm) * np.deg2rad(-10.0)
    )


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


def estimate_lag(
    hand_pos: np.ndarray, eef_pos: np.ndarray, fps: float, max_lag_s: float = MAX_LAG_S
) -> float:
    """Delay ``τ̂`` (s) of ``eef_pos (n, 3)`` behind ``hand_pos (n, 3)`` (module docstring)."""
    n = len(hand_pos)
    K = round(max_lag_s * fps)
    if n < 4 * K or len(eef_pos) != n:
        raise DatasetError(
            f"lag estimation needs two tracks of equal length of at least {4 * K} frames "
            f"({4 * max_lag_s:g} s); got {n} and {len(eef_pos)}"
        )
    v_h = np.clip(
        np.gradient(np.asarray(hand_pos, float), axis=0) * fps, -MAX_HAND_SPEED_M_S, MAX_HAND_SPEED_M_S
    )
    v_e = np.gradient(np.asarray(eef_pos, float), axis=0) * fps
    # the same zero-phase smoothing of both (no shift): keeps the < 1 Hz motion, drops the frame-rate
    # noise of the Vive and of the trainer's by-eye error
    v_h = gaussian_filter1d(v_h, SMOOTH_S * fps, axis=0, mode="nearest")
    v_e = gaussian_filter1d(v_e, SMOOTH_S * fps, axis=0, mode="nearest")
    v_h -= v_h.mean(0)
    v_e -= v_e.mean(0)
    m = n - K
    a = v_h[:m]
    rho = np.array(
        [
            np.sum(a * v_e[k : k + m]) / np.sqrt(np.sum(a * a) * np.sum(v_e[k : k + m] ** 2) + 1e-300)
            for k in range(K + 1)
        ]
    )
    k = int(np.argmax(rho))
    frac = 0.0
    if 0 < k < K:
        y0, y1, y2 = rho[k - 1], rho[k], rho[k + 1]
        den = y0 - 2 * y1 + y2
        frac = 0.5 * (y0 - y2) / den if den < 0 else 0.0
    return float((k + frac) / fps)


def align_pairs(Y: np.ndarray, lag_s: float, fps: float) -> tuple[np.ndarray, int]:
    """``Y(t + lag)`` for the first ``m`` frames of one episode (linear interpolation) and ``m``."""
    n = len(Y)
    t = np.arange(n) / fps
    m = int(np.sum(t + lag_s <= t[-1] + 1e-9))
    tq = t[:m] + lag_s
    return np.stack([np.interp(tq, t, Y[:, j]) for j in range(Y.shape[1])], axis=1), m


def read_columns(root: str | Path, keys: tuple[str, ...]) -> dict[str, np.ndarray]:
    """Columns of a LeRobot dataset as numpy (from its Arrow table, through ``lerobot``), plus the task names.

    Always returns ``episode_index`` and ``task`` (the episode's task string per frame); a missing
    key is a :class:`DatasetError` naming the dataset and every missing column.
    """

    root = Path(root)
    ds = load_dataset(root)
    cols = set(ds.hf_dataset.column_names)
    missing = [k for k in keys if k not in cols]
    if missing:
        raise DatasetError(f"{root}: columns missing: {', '.join(missing)}")
    table = ds.hf_dataset.data.table if hasattr(ds.hf_dataset.data, "table") else ds.hf_dataset.data
    feats = ds.meta.features

    def col(key: str) -> np.ndarray:
        ft = feats.get(key, {"dtype": "int64", "shape": [1]})
        return _to_numpy(table.column(key).combine_chunks(), ft)

    tasks = {int(i): str(t) for t, i in zip(ds.meta.tasks.index, ds.meta.tasks["task_index"], strict=True)}
    out = {k: col(k) for k in keys}
    out["episode_index"] = col("episode_index").reshape(-1).astype(int)
    out["task"] = np.array([tasks[int(i)] for i in col("task_index").reshape(-1)])
    return out


def check_quaternions(quat_xyzw: np.ndarray, what: str) -> np.ndarray:
    """Unit quaternions ``(n, 4)``: each row normalised; a zero-norm or non-finite row is a
    :class:`DatasetError` naming ``what``, the first bad frame and its value (nothing is written)."""
    q = np.asarray(quat_xyzw, dtype=np.float64)
    norm = np.linalg.norm(q, axis=-1)
    bad = ~np.isfinite(norm) | (norm < 1e-9)
    if np.any(bad):
        i = int(np.flatnonzero(bad.reshape(-1))[0])
        raise DatasetError(
            f"{what}: {int(bad.sum())} frame(s) have a zero-norm or non-finite quaternion (first: frame {i}, "
            f"{np.atleast_2d(q)[i].tolist()}); expected unit quaternions x y z w"
        )
    return q / norm[..., None]
