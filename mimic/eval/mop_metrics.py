"""Table VII metrics (thesis §4.3.7): optical-flow cosine similarity and mop-position distance.

Both videos are first warped to the orthographic view of their own yellow box (the thesis crops
everything outside the box), so that flow directions are compared in the same box frame
(u right, v up) even where the two cameras differ (the robot scene and the footage share one room
and third-person camera placement, ``robots/scene/mop_room.xml``; real footage has its own).

* cosine: :func:`mimic.vision.flow.cosine_similarity` of the per-frame mean Farneback flow vectors,
  averaged over frames where both move;
* distance: mean over frames of ``‖p_human(t) − p_robot(t)‖`` (m, box frame, floor plane), the
  human's mop from tracking (the thesis: "from our first method"), the robot's from the simulation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.stats import bootstrap

from mimic.vision.flow import cosine_similarity, mean_flow


@dataclass(frozen=True)
class MopScores:
    cosine: float  # average cosine similarity of mean flow vectors
    cosine_frames: int  # frames where both videos moved (the average's support)
    distance_m: float  # mean mop-position distance human (tracked) vs robot (simulated)
    distance_truth_m: float  # the same against the human's true mop position (NaN for real footage)
    per_frame_cos: np.ndarray  # (T-1,) NaN where undefined
    per_frame_dist_m: np.ndarray  # (T,)


def score(
    human_ortho: list[np.ndarray],
    robot_ortho: list[np.ndarray],
    human_uv_m: np.ndarray,
    robot_uv_m: np.ndarray,
    human_truth_uv_m: np.ndarray | None = None,
    min_motion_px: float = 0.02,
) -> MopScores:
    """Table VII numbers for one human demonstration and one robot run of the same length."""

    n = min(len(human_ortho), len(robot_ortho), len(human_uv_m), len(robot_uv_m))
    cos, per = cosine_similarity(mean_flow(human_ortho[:n]), mean_flow(robot_ortho[:n]), min_motion_px)
    d = np.linalg.norm(np.asarray(human_uv_m)[:n] - np.asarray(robot_uv_m)[:n], axis=1)
    dt = float("nan")
    if human_truth_uv_m is not None and np.isfinite(human_truth_uv_m[:n]).all():
        dt = float(np.mean(np.linalg.norm(human_truth_uv_m[:n] - np.asarray(robot_uv_m)[:n], axis=1)))
    return MopScores(cos, int(np.isfinite(per).sum()), float(d.mean()), dt, per, d)


def mean_interval(values: object, level: float = 0.95, seed: int = 0) -> tuple[float, float, float]:
    """``(mean, lo, hi)``: the mean of ``values`` with a percentile-bootstrap interval over them
    (scipy.stats.bootstrap, 2000 resamples); the interval is NaN for fewer than two finite values."""
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    if len(v) < 2:
        return (float(v.mean()) if len(v) else float("nan"), float("nan"), float("nan"))
    if np.all(v == v[0]):
        return float(v[0]), float(v[0]), float(v[0])
    r = bootstrap((v,), np.mean, confidence_level=level, n_resamples=2000, method="percentile",
                  random_state=np.random.default_rng(seed))  # fmt: skip
    return float(v.mean()), float(r.confidence_interval.low), float(r.confidence_interval.high)
