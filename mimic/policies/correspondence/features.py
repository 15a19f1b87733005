"""Inputs and targets of the correspondence models: input layouts and the task-space target.

Input layouts (``inputs`` of :class:`~.config.CorrespondenceConfig`):

* ``both`` — the thesis's layout (§2.4.3): ``observation.state`` as recorded, both controllers'
  poses relative to the headset (14 numbers, quaternions as stored);
* ``per-arm`` — the arm's *own* controller only: its position relative to the headset (3) and its
  orientation as a rotation vector relative to a reference orientation (3), ``log(R_ref⁻¹ R)``. The
  reference is the mean controller orientation of the training data, so the rotation vectors stay
  far from the ±π wrap and the features are continuous where the stored quaternion flips sign.

The task-space target is the Baxter hand pose (``observation.eef``) in the same continuous, sign-free
form: position (3) and ``log(R_ref⁻¹ R)`` (3) with ``R_ref`` the mean hand orientation of the
training data.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from mimic.data.kinds.vive_baxter import STATE_SLICES
from mimic.errors import CheckpointError

N_ARM_IN = 6  # per-arm features: position (3) + rotation vector (3)
N_POSE = 6  # task-space target: position (3) + rotation vector (3)


def mean_rotation(quat_xyzw: np.ndarray) -> np.ndarray:
    """The chordal L2 mean (``scipy``'s ``Rotation.mean``) of unit quaternions ``(n, 4)``, as xyzw."""
    q = np.asarray(quat_xyzw, dtype=np.float64)
    if len(q) == 0:
        raise CheckpointError("a reference orientation needs at least one sample")
    return Rotation.from_quat(q).mean().as_quat()


def arm_pose(state: np.ndarray, arm: str) -> np.ndarray:
    """The arm's own controller pose ``(n, 7)`` from ``observation.state`` rows ``(n, 14)``."""
    return np.atleast_2d(state)[:, STATE_SLICES[arm]]


def pose_to_features(pose: np.ndarray, ref_quat: np.ndarray) -> np.ndarray:
    """``(n, 6)``: position and ``log(R_ref⁻¹ R)`` of poses ``(n, 7)`` (xyz, quaternion xyzw)."""
    pose = np.atleast_2d(pose)
    rv = (Rotation.from_quat(ref_quat).inv() * Rotation.from_quat(pose[:, 3:7])).as_rotvec()
    return np.concatenate([pose[:, :3], rv], axis=1)


def features_to_pose(f: np.ndarray, ref_quat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of :func:`pose_to_features`: positions ``(n, 3)`` and rotation matrices ``(n, 3, 3)``."""
    f = np.atleast_2d(f)
    R = Rotation.from_quat(ref_quat) * Rotation.from_rotvec(f[:, 3:6])
    return f[:, :3], R.as_matrix()


def input_features(state: np.ndarray, inputs: str, arm: str, ref_quat: np.ndarray | None) -> np.ndarray:
    """The model inputs ``(n, n_in)`` of ``observation.state`` rows for an input layout."""
    X = np.atleast_2d(np.asarray(state, dtype=np.float64))
    if X.shape[1] != 14:
        raise CheckpointError(
            f"correspondence models take (n, 14) or (14,) states, got shape {list(X.shape)}"
        )
    if inputs == "both":
        return X
    if ref_quat is None:
        raise CheckpointError("a per-arm model needs its reference orientation (tensor 'in_ref')")
    return pose_to_features(arm_pose(X, arm), ref_quat)
