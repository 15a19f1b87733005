"""The trainer's lag, estimated from a ``vive-baxter`` dataset alone, and lag-aligned pairs.

Beyond the thesis: the trainer reproduces the demonstrator's hand pose after a reaction lag and a
heavy arm's smoothing (:mod:`mimic.sources.vive_trainer`), so frame ``t`` pairs the controllers *now*
with joints that answer the hand of ``τ`` seconds ago. The estimator (:func:`~mimic.data.kinds.vive_baxter.estimate_lag`, in the kind module and re-exported here) reads only what a real session
records — the controlling controller's positions (``observation.vive.<arm>``, room frame) and the
arm's end effector (``observation.eef``, Baxter base frame) — and finds the delay ``τ̂`` that
maximises the normalised cross-correlation of their velocities summed over the three axes,

    ρ(k) = Σ_t ⟨v_h(t), v_e(t + k)⟩ / sqrt(Σ_t ‖v_h(t)‖² · Σ_t ‖v_e(t + k)‖²),    k = 0 … ``max_lag_s``·fps,

refined below one frame by a parabola through the peak and its neighbours. The workspace map keeps
directions (body and base frames share x forward, z up; the operator faces the scene within a few
degrees), so the velocities correlate axis by axis. Hand velocities are clipped to
:data:`MAX_HAND_SPEED_M_S` (above any slow demonstration motion) so that a Vive glitch — a jump of
centimetres in one frame — does not dominate the sums, and both velocity tracks get the same
zero-phase Gaussian smoothing (:data:`SMOOTH_S`), which shifts neither: demonstration motion is
below 1 Hz, while the Vive noise and the trainer's by-eye error are rough at the frame rate.

What it measures is the *total* delay of the joints behind the hand: the reaction lag plus the
follower's group delay (``2 / ω_n``). The generator's truth (``mean_lag_s`` and
``smoothing_delay_s`` of the episode metadata) is used only to report the estimate's error.

:func:`align_pairs` then pairs ``X(t)`` with the joints at ``t + τ̂`` (linear interpolation between
frames; the last ``τ̂`` seconds of each episode have no partner and are dropped), so a model trained
on aligned pairs learns the correspondence without the trainer's delay.
"""

from __future__ import annotations

from pathlib import Path
from typing import TypedDict

import numpy as np

from mimic.data.io import read_info
from mimic.data.kinds.vive_baxter import (
    MAX_HAND_SPEED_M_S,
    MAX_LAG_S,
    SMOOTH_S,
    align_pairs,
    estimate_lag,
    read_columns,
)
from mimic.data.spec import read_episode_meta

__all__ = [
    "MAX_HAND_SPEED_M_S",
    "MAX_LAG_S",
    "SMOOTH_S",
    "SessionLag",
    "align_pairs",
    "estimate_lag",
    "read_columns",
    "session_lags",
]


class SessionLag(TypedDict):
    """One row of :func:`session_lags`: an episode's estimated lag and, where recorded, the truth (s)."""

    episode: int
    arm: str
    estimate_s: float
    true_s: float | None
    error_s: float | None


def session_lags(root: str | Path) -> list[SessionLag]:
    """Per episode of a ``vive-baxter`` dataset: the estimated lag and, where recorded, the generator's truth."""

    fps = float(read_info(root)["fps"])
    c = read_columns(root, ("observation.vive.left", "observation.vive.right", "observation.eef"))
    meta = {int(m.get("episode_index", i)): m for i, m in enumerate(read_episode_meta(root))}
    rows: list[SessionLag] = []
    for e in np.unique(c["episode_index"]):
        sel = c["episode_index"] == e
        arm = str(c["task"][sel][0])
        est = estimate_lag(c[f"observation.vive.{arm}"][sel, :3], c["observation.eef"][sel, :3], fps)
        m = meta.get(int(e), {})
        truth = None
        if "mean_lag_s" in m and "smoothing_delay_s" in m:
            truth = float(m["mean_lag_s"]) + float(m["smoothing_delay_s"])
        rows.append(
            {
                "episode": int(e),
                "arm": arm,
                "estimate_s": est,
                "true_s": truth,
                "error_s": None if truth is None else est - truth,
            }
        )
    return rows
