"""Resampling of ROS 2 topics to a dataset's frame grid, and the gap report (see ``ros2_bag``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mimic.data.importers.ros2_map import POSE, BagMap, TopicFeature, TopicSamples
from mimic.errors import DatasetError


def slerp(q0: np.ndarray, q1: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """Shortest-arc spherical interpolation of unit quaternions (…, 4) at fractions ``alpha`` (…,)."""
    q0 = q0 / np.linalg.norm(q0, axis=-1, keepdims=True)
    q1 = q1 / np.linalg.norm(q1, axis=-1, keepdims=True)
    dot = np.sum(q0 * q1, axis=-1)
    q1 = np.where(dot[..., None] < 0, -q1, q1)  # q and -q are one rotation: take the short way
    theta = np.arccos(np.clip(np.abs(dot), -1.0, 1.0))[..., None]
    a = alpha[..., None]
    small = theta < 1e-6
    sin_t = np.where(small, 1.0, np.sin(theta))
    w0 = np.where(small, 1.0 - a, np.sin((1.0 - a) * theta) / sin_t)
    w1 = np.where(small, a, np.sin(a * theta) / sin_t)
    q = w0 * q0 + w1 * q1
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


@dataclass(frozen=True)
class Resampled:
    """One feature on the frame grid: values (poses/joints) or sample indices (images), and gaps."""

    values: np.ndarray | None  # (N, d) float64, None for images
    index: np.ndarray  # (N,) int: nearest sample of every frame
    gap: np.ndarray  # (N,) bool: no sample within the tolerance


def frame_grid(samples: dict[str, TopicSamples], fps: int) -> tuple[int, np.ndarray]:
    """(t_ref_ns, frame times in s from t_ref): from the latest first to the earliest last sample."""
    t_ref = min(int(s.times_ns[0]) for s in samples.values())
    start = max(int(s.times_ns[0]) for s in samples.values()) - t_ref
    end = min(int(s.times_ns[-1]) for s in samples.values()) - t_ref
    if end < start:
        raise DatasetError("the mapped topics do not overlap in time (one ends before another starts)")
    n = int(np.floor((end - start) * 1e-9 * fps + 1e-9)) + 1
    return t_ref, start * 1e-9 + np.arange(n) / fps


def resample(s: TopicSamples, feat: TopicFeature, t_ref: int, t: np.ndarray, tol_s: float) -> Resampled:
    """Nearest sample / linear+slerp interpolation of one feature at the frame times ``t`` (s)."""
    ts = (s.times_ns - t_ref) * 1e-9
    hi = (
        np.clip(np.searchsorted(ts, t, side="left"), 1, len(ts) - 1) if len(ts) > 1 else np.zeros(len(t), int)
    )
    lo = np.maximum(hi - 1, 0)
    d_lo, d_hi = np.abs(t - ts[lo]), np.abs(ts[hi] - t)
    nearest = np.where(d_hi < d_lo, hi, lo)
    gap = np.minimum(d_lo, d_hi) > tol_s
    if feat.is_image:
        return Resampled(None, nearest, gap)
    v = np.asarray(s.values)
    if not feat.linear:  # interpolation = "nearest": every frame takes its nearest sample's values
        return Resampled(v[nearest].copy(), nearest, gap)
    span = ts[hi] - ts[lo]
    inside = (span > 0) & (span <= 2 * tol_s) & (ts[lo] <= t) & (t <= ts[hi])
    alpha = np.where(inside, (t - ts[lo]) / np.where(span > 0, span, 1.0), 0.0)
    out = v[nearest].copy()
    lerp = v[lo] + alpha[:, None] * (v[hi] - v[lo])
    out[inside] = lerp[inside]
    if feat.type == POSE:
        q = slerp(v[lo, 3:], v[hi, 3:], alpha)
        q_near = v[nearest, 3:] / np.linalg.norm(v[nearest, 3:], axis=1, keepdims=True)
        out[:, 3:] = np.where(inside[:, None], q, q_near)
        out[:, 3:] *= np.where(out[:, 6:7] < 0, -1.0, 1.0)  # canonical sign: w >= 0
    return Resampled(out, nearest, gap)


def gap_ranges(gap: np.ndarray, t: np.ndarray) -> list[tuple[float, float]]:
    """Contiguous runs of gap frames as (first, last) frame times in seconds."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], gap.astype(int), [0]])))
    return [(float(t[a]), float(t[b - 1])) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def gap_report(bag_map: BagMap, res: dict[str, Resampled], t: np.ndarray) -> list[str]:
    """One line per feature with gaps: topic, frame count and time ranges (s from the first sample)."""
    lines = []
    for key, r in res.items():
        if r.gap.any():
            spans = ", ".join(f"{a:.3f}-{b:.3f} s" for a, b in gap_ranges(r.gap, t))
            lines.append(
                f"{bag_map.features[key].topic} → {key}: {int(r.gap.sum())} of {len(t)} frames "
                f"without a sample within tolerance ({spans})"
            )
    return lines


def segments(gap_any: np.ndarray, min_frames: int) -> tuple[list[tuple[int, int]], list[tuple[int, int]]]:
    """([start, stop) runs of gap-free frames with >= min_frames, the shorter runs that are dropped)."""
    edges = np.flatnonzero(np.diff(np.concatenate([[1], gap_any.astype(int), [1]])))
    runs = list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))
    return [r for r in runs if r[1] - r[0] >= min_frames], [r for r in runs if r[1] - r[0] < min_frames]


# -- images -----------------------------------------------------------------------------------
