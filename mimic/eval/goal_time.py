"""Accuracy against time from movement onset (milliseconds), beside the fraction-of-reach tables.

A fraction of a reach needs the reach's length, which a predictor used while a person moves does
not know; a time after the hand starts moving does not. Per test trajectory:

* **movement onset** ``k₀``: the first frame at which the hand is at least ``ONSET_M`` (2 cm) from
  where it started (the hand-tracking noise at rest is a few millimetres, a reach tens of
  centimetres), 0 if it never is;
* the prediction ``t`` ms after onset is the posterior at frame ``min(k₀ + round(t·fps/1000), T−1)``
  (a reach that is over by then is scored on its last frame, the hand on its goal);
* the **first third** of the movement is frame ``k₀ + round((T − 1 − k₀)/3)``.

Pérez-D'Arpino & Shah (ICRA 2015) report ≥ 70 % accuracy within the first third of a reach, which
took them < 500 ms; each method is reported against that at 500 ms and at the first third, with
percentile-bootstrap 95 % intervals over test trajectories.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mimic.eval.report import new_figure, save_figure

ONSET_M = 0.02  # m: the hand has left its start by this much
TIMES_MS = (100, 200, 300, 400, 500, 750, 1000, 1500, 2000)
TARGET = 70.0  # % within the first third of a reach (< 500 ms), Pérez-D'Arpino & Shah 2015


def onset_index(pos_m: np.ndarray, threshold_m: float = ONSET_M) -> int:
    """The first frame at which the hand is ``threshold_m`` from its start (0 if it never is)."""
    d = np.linalg.norm(np.asarray(pos_m) - np.asarray(pos_m)[0], axis=1)
    moved = np.flatnonzero(d >= threshold_m)
    return int(moved[0]) if moved.size else 0


def time_hits(
    logposts: Sequence[np.ndarray], positions: Sequence[np.ndarray], truth: np.ndarray, fps: float,
    times_ms: Sequence[float] = TIMES_MS,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """``(hits (N, len(times_ms)), first-third hits (N,))`` of the arg-max goal."""
    hits = np.zeros((len(logposts), len(times_ms)), bool)
    third = np.zeros(len(logposts), bool)
    for i, (lp, p) in enumerate(zip(logposts, positions, strict=True)):
        k0, last = onset_index(p), len(lp) - 1
        for j, t in enumerate(times_ms):
            hits[i, j] = lp[min(k0 + round(t * fps / 1000.0), last)].argmax() == truth[i]
        third[i] = lp[min(k0 + round((last - k0) / 3), last)].argmax() == truth[i]
    return hits, third


def time_table(
    posts: dict[str, list[np.ndarray]], positions: Sequence[np.ndarray], truth: np.ndarray, fps: float,
    sets: list[np.ndarray],
) -> dict[str, Any]:  # fmt: skip
    """Per method: accuracy (%) at each time after onset and at the first third, with 95 % intervals."""
    lengths = np.array([len(p) for p in positions])
    onsets = np.array([onset_index(p) for p in positions])
    out: dict[str, Any] = {
        "times_ms": list(TIMES_MS),
        "onset_ms": _mean_ci(1000.0 * onsets / fps, sets),
        "third_ms": _mean_ci(1000.0 * np.round((lengths - 1 - onsets) / 3) / fps, sets),
        "methods": {},
    }
    for name, lps in posts.items():
        hits, third = time_hits(lps, positions, truth, fps)
        acc = [_mean_ci(100.0 * hits[:, j], sets) for j in range(hits.shape[1])]
        out["methods"][name] = {"accuracy": acc, "first_third": _mean_ci(100.0 * third, sets)}
    return out


def _mean_ci(v: np.ndarray, sets: list[np.ndarray]) -> list[float]:
    boot = np.array([v[s].mean() for s in sets])
    return [float(v.mean()), *np.percentile(boot, [2.5, 97.5]).tolist()]


def time_lines(tt: dict[str, Any]) -> list[str]:
    """The report's table: accuracy (%) at each time after onset and at the first third."""
    if not tt:
        return []
    head = " | ".join(f"{t} ms" for t in tt["times_ms"])
    o, th = tt["onset_ms"], tt["third_ms"]
    lines = [f"Accuracy (%) against time from movement onset (the hand {100 * ONSET_M:.0f} cm from its start; "
             f"onset {o[0]:.0f} ms [{o[1]:.0f}, {o[2]:.0f}] after the first frame, the first third of the movement "
             f"{th[0]:.0f} ms [{th[1]:.0f}, {th[2]:.0f}] after onset), 95 % bootstrap intervals. Pérez-D'Arpino & "
             f"Shah: ≥ {TARGET:.0f} % within the first third of a reach (< 500 ms):", "",
             f"| Method | {head} | first third | vs ≥ {TARGET:.0f} % at 500 ms / first third |",
             "|" + "---|" * (3 + len(tt["times_ms"]))]  # fmt: skip
    i500 = list(tt["times_ms"]).index(500)
    for name, m in tt["methods"].items():
        cells = " | ".join(f"{a:.1f} [{lo:.0f}, {hi:.0f}]" for a, lo, hi in m["accuracy"])
        ft = m["first_third"]
        lines.append(f"| {name} | {cells} | {ft[0]:.1f} [{ft[1]:.0f}, {ft[2]:.0f}] | "
                     f"{_verdict(m['accuracy'][i500])} / {_verdict(ft)} |")  # fmt: skip
    return lines


def _verdict(v: Sequence[float]) -> str:
    """Against the 70 % target: met (interval above), short (interval below), or within noise."""
    if v[1] >= TARGET:
        return "met"
    if v[2] < TARGET:
        return "short"
    return "within the interval"


def time_figure(tt: dict[str, Any], out: Path, colors: dict[str, str]) -> Path | None:
    if not tt:
        return None
    fig, axes = new_figure(1, 1, size_in=(5.2, 3.4))
    ax = axes[0, 0]
    t = np.asarray(tt["times_ms"])
    for name, m in tt["methods"].items():
        a = np.asarray(m["accuracy"])
        ax.plot(t, a[:, 0], label=name, color=colors.get(name), marker="o", ms=3)
        ax.fill_between(t, a[:, 1], a[:, 2], color=colors.get(name), alpha=0.12)
    ax.axhline(TARGET, color="tab:red", lw=0.8, ls="--", label=f"Pérez-D'Arpino & Shah: {TARGET:.0f} %")
    ax.axvline(500, color="tab:red", lw=0.8, ls=":")
    ax.set(xlabel="time from movement onset (ms)", ylabel="accuracy (%)", ylim=(0, 100))
    ax.legend(fontsize=7)
    return save_figure(fig, out / "accuracy_vs_time.png")
