"""Offline metrics of the correspondence models (thesis §2.2.4, Tables I–III).

* Table I — joint RMSE (rad): ``sqrt(mean_{i,j} (θ̂_ij − θ_ij)²)`` over samples ``i`` and the 7 joints ``j``;
* Table II — mean Euclidean distance (m) between the FK hand positions of the predicted and the true
  joints;
* Table III — cosine similarity (eq. 2.5) per quaternion component ``c ∈ {x, y, z, w}`` between the
  predicted and true component *time series* over the test trajectory,
  ``cos = Σ_i A_ic B_ic / (‖A_c‖ ‖B_c‖)``. A quaternion and its negative are the same rotation, so
  each predicted quaternion is first put in the hemisphere of the true one (``⟨q̂, q⟩ ≥ 0``).
"""

from __future__ import annotations

import numpy as np

QUAT_COMPONENTS = ("x", "y", "z", "w")


def rmse(Y_pred: np.ndarray, Y_true: np.ndarray) -> float:
    return float(np.sqrt(np.mean((np.asarray(Y_pred) - np.asarray(Y_true)) ** 2)))


def eef_distance(eef_pred: np.ndarray, eef_true: np.ndarray) -> float:
    """Mean ``‖p̂ − p‖`` (m) over FK poses ``(n, 7)``."""
    return float(np.mean(np.linalg.norm(eef_pred[:, :3] - eef_true[:, :3], axis=1)))


def align_hemisphere(q_pred: np.ndarray, q_true: np.ndarray) -> np.ndarray:
    """``q̂`` negated where ``⟨q̂, q⟩ < 0`` (rows ``(n, 4)``, xyzw)."""
    sign = np.where(np.sum(q_pred * q_true, axis=1, keepdims=True) < 0, -1.0, 1.0)
    return q_pred * sign


def quat_cosine(eef_pred: np.ndarray, eef_true: np.ndarray) -> dict[str, float]:
    """Cosine similarity (eq. 2.5) of each quaternion component's time series."""
    qp = align_hemisphere(eef_pred[:, 3:7], eef_true[:, 3:7])
    qt = eef_true[:, 3:7]
    out = {}
    for k, c in enumerate(QUAT_COMPONENTS):
        a, b = qp[:, k], qt[:, k]
        out[c] = float(a @ b / max(np.linalg.norm(a) * np.linalg.norm(b), 1e-12))
    return out
