"""Table IV of ``mimic teleop pick-place``: trial results, Wilson intervals, the report tables.

The trials themselves run in :mod:`mimic.teleop.pick_place_trial`; this module only counts and prints:
success with its Wilson interval and mean time, each failure's cause (the box fell off the table, the
box was pushed before the grasp, or the time limit in a phase), and per phase what it cost — time
spent, closest approach of the gripper to the phase's goal, time with the hand at the demonstrators'
range boundary and with the wrist at its range limit.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mimic.eval.report import markdown_table

REPORT_PHASES = ("reach", "descend", "lift", "carry", "lower")  # the phases the per-phase table shows
THESIS = {"linear": (60, 56), "svr-rbf": (70, 50), "mlp": (80, 41)}  # Table IV: success (%), time (s)


def thesis_row(policy: str) -> tuple[int, int] | None:
    """The thesis's Table IV figures of the policy's model family (``mlp-joint`` → ``mlp``), if any."""
    for family, th in THESIS.items():
        if policy == family or policy.startswith(family + "-"):
            return th
    return None


@dataclass
class TrialResult:
    policy: str
    operator: int
    trial: int
    success: bool
    time_s: float  # completion time (or the time limit, or when the operator gave up)
    phase: str  # last phase reached (for a failure: the phase it failed in)
    box_error_m: float  # final horizontal distance box → B
    retries: int = 0  # lift-and-retry attempts
    cause: str = ""  # failure cause: "box off table", "box pushed", "time limit" ("" for a success)
    pushed_m: float = 0.0  # largest horizontal displacement of the box from A before the first grasp
    retargets: int = 0  # descents abandoned because the box was pushed
    phases: dict[str, dict[str, float | None]] = field(default_factory=dict)  # PhaseStats.to_json per phase
    u_grasp: list[float] | None = None  # operator's hand (shoulder-relative, / reach) at the first close
    u_release: list[float] | None = None  # ... at the release


def wilson_interval(k: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion ``k / n`` (95 % for the default ``z``)."""
    if n <= 0:
        raise ValueError(f"wilson_interval needs n >= 1 trials, got {n}")
    p = k / n
    den = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return max(0.0, centre - half), min(1.0, centre + half)


def _failures(rs: list[TrialResult]) -> tuple[dict[str, int], dict[str, int]]:
    """Failed trials counted by last phase and by cause (a time-limit failure names its phase)."""
    phase: dict[str, int] = {}
    cause: dict[str, int] = {}
    for r in rs:
        if r.success:
            continue
        phase[r.phase] = phase.get(r.phase, 0) + 1
        c = r.cause or "time limit"
        c = f"{c} ({r.phase})" if c == "time limit" else c
        cause[c] = cause.get(c, 0) + 1
    return phase, cause


def table4_rows(results: list[TrialResult]) -> list[dict[str, Any]]:
    """Per policy: successes, trials, rate, Wilson 95 % interval, times, failure phases and causes."""
    rows = []
    for name in dict.fromkeys(r.policy for r in results):
        rs = [r for r in results if r.policy == name]
        ok = [r.time_s for r in rs if r.success]
        lo, hi = wilson_interval(len(ok), len(rs))
        failed, causes = _failures(rs)
        pushed = [r.pushed_m for r in rs]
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
                "causes": causes,
                "retries": int(sum(r.retries for r in rs)),
                "retargets": int(sum(r.retargets for r in rs)),
                "pushed_median_m": float(np.median(pushed)),
                "pushed_max_m": float(np.max(pushed)),
                "phases": phase_rows(rs),
            }
        )
    return rows


def phase_rows(rs: list[TrialResult]) -> dict[str, dict[str, float | None]]:
    """Per phase over trials: mean seconds, median closest approach, share of time at the range / wrist limit."""
    out: dict[str, dict[str, float | None]] = {}
    for p in dict.fromkeys(k for r in rs for k in r.phases):
        stats = [r.phases[p] for r in rs if p in r.phases]
        secs = float(sum(float(s["seconds"] or 0.0) for s in stats))
        closest = [float(c) for s in stats if (c := s.get("closest_m")) is not None]
        out[p] = {
            "trials": float(len(stats)),
            "mean_s": secs / len(stats),
            "closest_median_m": float(np.median(closest)) if closest else None,
            "boundary_share": float(sum(float(s["boundary_s"] or 0.0) for s in stats)) / secs
            if secs
            else None,
            "wrist_share": float(sum(float(s["wrist_limit_s"] or 0.0) for s in stats)) / secs
            if secs
            else None,
        }
    return out


def _time(r: dict[str, Any]) -> str:
    if r["mean_time_s"] is None:
        return "n/a"
    return f"{r['mean_time_s']:.1f}" + (f" ± {r['sd_time_s']:.1f}" if r["sd_time_s"] is not None else "")


def table4(results: list[TrialResult]) -> str:
    """Success rate (Wilson 95 % interval), mean completion time (successful trials), failure causes."""

    rows = []
    for r in table4_rows(results):
        th = thesis_row(r["policy"])
        lo, hi = r["wilson95"]
        rows.append(
            [
                r["policy"],
                f"{100.0 * r['rate']:.0f} ({r['successes']}/{r['trials']})",
                f"{100 * lo:.0f}–{100 * hi:.0f}",
                _time(r),
                ", ".join(f"{k} {v}" for k, v in r["causes"].items()) or "—",
                f"{100 * r['pushed_median_m']:.1f} / {100 * r['pushed_max_m']:.1f}",
                r["retries"],
                r["retargets"],
                f"{th[0]}" if th else "",
                f"{th[1]}" if th else "",
            ]
        )
    head = [
        "Policy",
        "Success rate (%)",
        "Wilson 95 % (%)",
        "Mean time (s)",
        "failure causes",
        "box pushed before grasp, median / max (cm)",
        "retries",
        "re-targets",
        "thesis, same family (%)",
        "thesis (s)",
    ]
    return markdown_table(head, rows)


def phase_table(results: list[TrialResult]) -> str:
    """Per policy and phase: mean time in the phase, median closest approach, time at the range / wrist limit."""

    def pct(v: float | None) -> str:
        return "—" if v is None else f"{100 * v:.0f}"

    rows = []
    for r in table4_rows(results):
        for p in REPORT_PHASES:
            s = r["phases"].get(p)
            if s is None:
                continue
            closest = s["closest_median_m"]
            rows.append(
                [
                    r["policy"],
                    p,
                    f"{s['mean_s']:.1f}",
                    "—" if closest is None else f"{100 * closest:.1f}",
                    pct(s["boundary_share"]),
                    pct(s["wrist_share"]),
                    int(s["trials"]),
                ]
            )
    head = [
        "Policy",
        "phase",
        "mean time in phase (s)",
        "closest approach to the phase's goal, median (cm)",
        "time at the hand-range boundary (%)",
        "time at the wrist limit (%)",
        "trials reaching it",
    ]
    return "Per phase (all visits of a phase in a trial together):\n\n" + markdown_table(head, rows)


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
