"""Table IV of ``mimic teleop pick-place``: trial results, Wilson intervals, the report tables.

The trials themselves run in :mod:`mimic.teleop.pick_place`; this module only counts and prints.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from mimic.eval.report import markdown_table


@dataclass
class TrialResult:
    policy: str
    operator: int
    trial: int
    success: bool
    time_s: float  # completion time (or the time limit)
    phase: str  # last phase reached (for a failure: the phase it failed in)
    box_error_m: float  # final horizontal distance box → B
    retries: int = 0  # lift-and-retry attempts


def wilson_interval(k: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion ``k / n`` (95 % for the default ``z``)."""
    if n <= 0:
        raise ValueError(f"wilson_interval needs n >= 1 trials, got {n}")
    p = k / n
    den = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return max(0.0, centre - half), min(1.0, centre + half)


def table4_rows(results: list[TrialResult]) -> list[dict[str, Any]]:
    """Per policy: successes, trials, rate, Wilson 95 % interval, times, failing phases, retries."""
    rows = []
    for name in dict.fromkeys(r.policy for r in results):
        rs = [r for r in results if r.policy == name]
        ok = [r.time_s for r in rs if r.success]
        lo, hi = wilson_interval(len(ok), len(rs))
        failed: dict[str, int] = {}
        for r in rs:
            if not r.success:
                failed[r.phase] = failed.get(r.phase, 0) + 1
        rows.append(
            {
                "policy": name,
                "successes": len(ok),
                "trials": len(rs),
                "rate": len(ok) / len(rs),
                "wilson95": [lo, hi],
                "mean_time_s": float(np.mean(ok)) if ok else None,
                "sd_time_s": float(np.std(ok)) if len(ok) > 1 else None,
                "failed_in": failed,
                "retries": int(sum(r.retries for r in rs)),
            }
        )
    return rows


def table4(results: list[TrialResult]) -> str:
    """Success rate (Wilson 95 % interval), mean completion time (successful trials), failing phases."""

    thesis = {"linear": (60, 56), "svr-rbf": (70, 50), "mlp": (80, 41)}
    rows = []
    for r in table4_rows(results):
        th = thesis.get(r["policy"])
        lo, hi = r["wilson95"]
        time = "n/a"
        if r["mean_time_s"] is not None:
            time = f"{r['mean_time_s']:.1f}" + (
                f" ± {r['sd_time_s']:.1f}" if r["sd_time_s"] is not None else ""
            )
        rows.append(
            [
                r["policy"],
                f"{100.0 * r['rate']:.0f} ({r['successes']}/{r['trials']})",
                f"{100 * lo:.0f}–{100 * hi:.0f}",
                time,
                ", ".join(f"{k} {v}" for k, v in r["failed_in"].items()) or "—",
                r["retries"],
                f"{th[0]}" if th else "",
                f"{th[1]}" if th else "",
            ]
        )
    head = [
        "Policy",
        "Success rate (%)",
        "Wilson 95 % (%)",
        "Mean time (s)",
        "failed in phase",
        "retries",
        "thesis (%)",
        "thesis (s)",
    ]
    return markdown_table(head, rows)


def jitter_table(jitter: dict[str, list[dict[str, float]]]) -> str:
    """Hand held still: RMS gripper jitter (cm) raw and through the One Euro filter, mean over operators."""

    rows = [
        [
            name,
            f"{100 * np.mean([j['raw_m'] for j in js]):.2f}",
            f"{100 * np.mean([j['filtered_m'] for j in js]):.2f}",
            len(js),
        ]
        for name, js in jitter.items()
    ]
    return "Hand held still (RMS distance of the FK hand from its mean):\n\n" + markdown_table(
        ["Policy", "raw (cm)", "One Euro (cm)", "operators"], rows
    )
