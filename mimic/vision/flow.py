"""Motion similarity of two videos by dense optical flow (thesis §4.3.7.1, Table VII column 2).

Per frame pair ``(t−1, t)`` of each (warped, box-only) video: Farneback dense optical flow
(``cv2.calcOpticalFlowFarneback``: pyramid 0.5 × 3 levels, window 15, 3 iterations, poly_n 5,
σ 1.2) on the grey images, its mean vector ``m_t = mean over pixels of (dx, dy)`` (px/frame); then
the cosine similarity of the human's and the robot's mean vectors,

    cos_t = (m_t^H · m_t^R) / (‖m_t^H‖ ‖m_t^R‖),

averaged over the frames where both videos move (``‖m_t‖ > min_motion_px``: the cosine of a
zero vector is undefined, and flow noise on a still frame points anywhere).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import cv2
import numpy as np


def mean_flow(frames: Sequence[np.ndarray]) -> np.ndarray:
    """Mean Farneback flow vector ``(N−1, 2)`` (px/frame) of consecutive frames."""
    grey = [cv2.cvtColor(f, cv2.COLOR_RGB2GRAY) for f in frames]
    out = []
    for a, b in itertools.pairwise(grey):
        dest = np.zeros((*a.shape, 2), np.float32)  # output only: flags=0 ignores its contents
        flow = cv2.calcOpticalFlowFarneback(a, b, dest, 0.5, 3, 15, 3, 5, 1.2, 0)
        out.append(flow.reshape(-1, 2).mean(axis=0))
    return np.array(out).reshape(-1, 2)


def cosine_similarity(
    m_h: np.ndarray, m_r: np.ndarray, min_motion_px: float = 0.02
) -> tuple[float, np.ndarray]:
    """Average cosine over frames where both mean vectors exceed ``min_motion_px``; and the per-frame cosines (NaN elsewhere)."""
    n = min(len(m_h), len(m_r))
    a, b = m_h[:n], m_r[:n]
    na, nb = np.linalg.norm(a, axis=1), np.linalg.norm(b, axis=1)
    moving = (na > min_motion_px) & (nb > min_motion_px)
    cos = np.full(n, np.nan)
    cos[moving] = np.sum(a[moving] * b[moving], axis=1) / (na[moving] * nb[moving])
    return (float(np.nanmean(cos)) if moving.any() else float("nan")), cos
