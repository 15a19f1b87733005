"""Controllability of each Table IV row, and how it predicts closed-loop success (table and plot).

A visual servo through a correspondence map converges only where the map's local hand→gripper
Jacobian is well conditioned and keeps the direction of motion: its smallest singular value
(``sigma_min``: some hand motion that barely moves the gripper) and the share of points where it
has an eigenvalue with non-positive real part (the gripper moves against the hand) say so; the
hand-still jitter and the offset from calibrated IK say how still and how near the gripper sits.
:func:`measure_controllability` takes them with :func:`mimic.eval.correspondence_control.controllability`
(the same function ``mimic eval correspondence`` reports) at hand positions drawn uniformly in the
operator's range, through the whole row as the trial runs it (the policy's input handling, its IK,
Baxter's forward kinematics); the hand-still jitter is the trial's own measurement (the operator
holding the ready pose, sway and Vive noise, through the One Euro filter). This module lays them next
to Table IV and plots how they predict its success.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from mimic.eval.correspondence_control import controllability, policy_grip
from mimic.eval.report import markdown_table, new_figure, save_figure
from mimic.sources.vive_body import Population
from mimic.teleop.operator import HandRange, Operator

Policy = Callable[[np.ndarray, Operator], np.ndarray]  # as mimic.teleop.pick_place_trial.Policy

# metric key -> (column / axis label, scale for printing, unit)
METRICS: dict[str, tuple[str, float, str]] = {
    "sigma_min_median": ("Jacobian σ_min, median", 1.0, ""),
    "nonpositive_share": ("points with a non-positive real eigenvalue", 100.0, "%"),
    "other_gain_median": ("gain from the other controller, median", 1.0, ""),
    "jitter_m": ("hand-still jitter", 100.0, "cm"),
    "offset_from_calibrated_ik_m": ("offset from calibrated IK", 100.0, "cm"),
}


def _known(metrics: dict[str, dict[str, float]]) -> list[str]:
    """The metric keys present for at least one policy, in :data:`METRICS` order."""
    return [k for k in METRICS if any(m.get(k) is not None for m in metrics.values())]


def controllability_table(metrics: dict[str, dict[str, float]], rows: list[dict[str, Any]]) -> str:
    """Per policy: each controllability figure next to its Table IV success rate."""
    keys = _known(metrics)
    rate = {r["policy"]: r for r in rows}
    body = []
    for name, m in metrics.items():
        cells: list[Any] = [name]
        for k in keys:
            v = m.get(k)
            cells.append("—" if v is None or not np.isfinite(v) else f"{METRICS[k][1] * v:.2f}")
        r = rate.get(name)
        cells.append("—" if r is None else f"{100 * r['rate']:.0f} ({r['successes']}/{r['trials']})")
        body.append(cells)
    head = ["Policy", *(f"{METRICS[k][0]}" + (f" ({METRICS[k][2]})" if METRICS[k][2] else "") for k in keys)]
    return markdown_table([*head, "Table IV success (%)"], body)


def rank_correlation(x: list[float], y: list[float]) -> float:
    """Spearman's rank correlation of paired values (average ranks for ties); NaN with < 3 pairs."""
    if len(x) < 3:
        return float("nan")

    def ranks(v: list[float]) -> np.ndarray:
        a = np.asarray(v, dtype=float)
        order = np.argsort(a, kind="stable")
        r = np.empty(len(a))
        r[order] = np.arange(len(a), dtype=float)
        for val in np.unique(a):
            tie = a == val
            r[tie] = r[tie].mean()
        return r

    rx, ry = ranks(x), ranks(y)
    if rx.std() == 0 or ry.std() == 0:
        return float("nan")
    return float(np.corrcoef(rx, ry)[0, 1])


def plot_control_vs_success(
    metrics: dict[str, dict[str, float]], rows: list[dict[str, Any]], path: str | Path
) -> Path | None:
    """One panel per metric: Table IV success (Wilson 95 % bars) against the metric, one point per policy.

    Each panel's title gives Spearman's rank correlation over the policies. None when no policy has
    both a metric and a Table IV row.
    """
    keys = _known(metrics)
    rate = {r["policy"]: r for r in rows}
    names = [n for n in metrics if n in rate]
    if not keys or not names:
        return None
    fig, axes = new_figure(1, len(keys), size_in=(4.0 * len(keys), 3.8))
    for ax, k in zip(axes[0], keys, strict=True):
        label, scale, unit = METRICS[k]
        pts = [(scale * float(metrics[n][k]), rate[n], n) for n in names if metrics[n].get(k) is not None]
        pts = [p for p in pts if np.isfinite(p[0])]
        for x, r, n in pts:
            lo, hi = r["wilson95"]
            err = [[max(0.0, 100 * (r["rate"] - lo))], [max(0.0, 100 * (hi - r["rate"]))]]  # rounding
            ax.errorbar([x], [100 * r["rate"]], yerr=err, fmt="o", capsize=3)
            ax.annotate(n, (x, 100 * r["rate"]), textcoords="offset points", xytext=(4, 4), fontsize=7)
        rho = rank_correlation([p[0] for p in pts], [p[1]["rate"] for p in pts])
        ax.set_xlabel(label + (f" ({unit})" if unit else ""))
        ax.set_ylabel("Table IV success (%)")
        ax.set_ylim(-5, 105)
        ax.set_title(f"Spearman ρ = {rho:+.2f}" if np.isfinite(rho) else "ρ: n/a", fontsize=9)
    return save_figure(fig, path)


N_POINTS = 12  # hand positions per operator at which the Jacobian is taken
N_OPERATORS = 2  # operators measured (the first ones): the map's shape, not the person, is measured


def hand_range_states(op: Operator, hand_range: HandRange, n: int, rng: np.random.Generator) -> np.ndarray:
    """Vive states ``(n, 14)`` with the operator's hand at points drawn uniformly in its range, wrist relaxed."""
    out = []
    for _ in range(n):
        op.place_hand(rng.uniform(hand_range.u_lo, hand_range.u_hi))
        out.append(op.vive_state())
    return np.asarray(out)


def _bound(policy: Policy, op: Operator) -> Callable[[np.ndarray], np.ndarray]:
    """``state -> joints`` of a policy for one operator."""
    return lambda state: policy(state, op)


def measure_controllability(
    make: Callable[[], Policy],
    bodies: list[Any],
    hand_range: HandRange,
    population: Population | None,
    reference: Callable[[], Policy] | None = None,
    seed: int = 0,
) -> dict[str, float]:
    """:func:`mimic.eval.correspondence_control.controllability` of a row over its operators' hand range.

    The first :data:`N_OPERATORS` operators, :data:`N_POINTS` hand positions each; ``reference``
    (calibrated IK) gives the offset. Per-operator figures are averaged.
    """
    per: list[dict[str, float]] = []
    for o, body in enumerate(bodies[:N_OPERATORS]):
        rng = np.random.default_rng([seed, 20_000 + o])
        op = Operator(body, 0.01, rng, hand_range=hand_range, population=population)
        states = hand_range_states(op, hand_range, N_POINTS, rng)
        grip = policy_grip(_bound(make(), op))
        ref = None if reference is None else policy_grip(_bound(reference(), op))
        per.append(controllability(grip, states, "right", reference=ref).as_dict())
    keys = {
        "sigma_min_median": "sigma_min_median",
        "nonpositive_share": "nonpositive_eig_share",
        "other_gain_median": "other_gain_median",
        "offset_from_calibrated_ik_m": "offset_m",
    }
    out = {k: float(np.mean([p[v] for p in per])) for k, v in keys.items()}
    return {k: v for k, v in out.items() if np.isfinite(v)}
