"""The trainer's lag, estimated from a ``vive-baxter`` dataset alone, and lag-aligned pairs.

Beyond the thesis: the trainer reproduces the demonstrator's hand pose after a reaction lag and a
heavy arm's smoothing (:mod:`mimic.sources.vive_trainer`), so frame ``t`` pairs the controllers *now*
with joints that answer the hand of ``τ`` seconds ago. The estimator reads only what a real session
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
from scipy.ndimage import gaussian_filter1d

from mimic.data.io import _to_numpy, load_dataset, read_info
from mimic.data.spec import read_episode_meta
from mimic.errors import DatasetError

MAX_HAND_SPEED_M_S = 1.5
MAX_LAG_S = 1.0
SMOOTH_S = 0.15  # SD of the Gaussian smoothing of both velocity tracks (zero phase)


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
