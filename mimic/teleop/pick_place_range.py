"""Where the pick-and-place task sits in the demonstrators' range, and whose population operates it.

A learned correspondence is only known where the demonstrators' hands went. The task's gripper
goals (above and at A, above and at B, gripper pointing down) are mapped back through the
generator's own body-normalised workspace map (:class:`mimic.sources.vive_trainer.WorkspaceMap`,
inverted: it depends on the body only through the reach, so the result is a hand position in units
of the reach for *every* body) and placed among the demonstrators' hand positions
(:func:`mimic.teleop.operator.demonstrator_hands`): the fraction of the reach and, per axis, the
percentile of the demonstrators' frames. :func:`range_report` is what the Table IV report prints.

The teleoperators are drawn from the population of the demonstrators' recipe
(:func:`recipe_population`: the ``population`` table stored with a ``vive-baxter`` dataset).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mimic.config import from_dict, to_dict
from mimic.data.spec import read_spec
from mimic.errors import ConfigError
from mimic.eval.report import markdown_table
from mimic.robots import baxter_pick_place as scene
from mimic.sources.vive_body import Population
from mimic.sources.vive_trainer import R_MAX, baxter_arm_geometry
from mimic.teleop.pick_place_phases import CARRY_M, PRE_GRASP_M

_UP = np.array([0.0, 0.0, 1.0])


def task_points(layout: scene.PickPlaceLayout) -> dict[str, np.ndarray]:
    """The grip-site goals of the task (world frame): above A, at A, above B, at B."""
    return {
        "above A": layout.A_m + PRE_GRASP_M * _UP,
        "A": layout.A_m.copy(),
        "above B": layout.B_m + CARRY_M * _UP,
        "B": layout.B_m.copy(),
    }


def hand_u(grip_w: np.ndarray) -> np.ndarray:
    """The hand position (shoulder-relative, / reach, body frame) that puts the grip site at ``grip_w``.

    Through the true map with the gripper pointing down: Baxter's hand frame lies
    :data:`~mimic.robots.baxter_pick_place.GRIP_BELOW_HAND_M` above the grip site; the map's radial
    saturation ``r_b = r_h / (1 + (r_h / R_MAX)⁴)^¼`` is inverted exactly.
    """
    g = baxter_arm_geometry("right")
    hand_base = np.asarray(grip_w, float) + scene.GRIP_BELOW_HAND_M * _UP - np.asarray(scene.BASE_IN_WORLD_M)
    u_b = (hand_base - g.shoulder_m) / g.reach_m
    r_b = float(np.linalg.norm(u_b))
    if r_b >= R_MAX:
        raise ValueError(
            f"grip site {np.round(grip_w, 3).tolist()} is beyond the map's reach ({r_b:.2f} >= {R_MAX})"
        )
    r_h = r_b / (1.0 - (r_b / R_MAX) ** 4) ** 0.25
    return u_b * r_h / max(r_b, 1e-12)


def percentile_of(u: np.ndarray, demo_u: np.ndarray) -> np.ndarray:
    """Per axis, the percentage of the demonstrators' frames at or below ``u`` (3,)."""
    return 100.0 * np.mean(np.asarray(demo_u) <= np.asarray(u)[None, :], axis=0)


def range_rows(layouts: Sequence[scene.PickPlaceLayout], demo_u: np.ndarray) -> list[dict[str, Any]]:
    """Per task point over the layouts: hand position, fraction of reach, per-axis percentiles (min/max)."""
    rows = []
    for name in ("above A", "A", "above B", "B"):
        U = np.array([hand_u(task_points(lay)[name]) for lay in layouts])
        P = np.array([percentile_of(u, demo_u) for u in U])
        rows.append(
            {
                "point": name,
                "u_mean": U.mean(0).tolist(),
                "reach_fraction": [
                    float(np.linalg.norm(U, axis=1).min()),
                    float(np.linalg.norm(U, axis=1).max()),
                ],
                "percentile_min": P.min(0).tolist(),
                "percentile_max": P.max(0).tolist(),
            }
        )
    return rows


def range_report(rows: list[dict[str, Any]], demo_u: np.ndarray, source: str) -> str:
    """Markdown: where the task points sit among the demonstrators' hand positions."""
    lo, hi = np.percentile(demo_u, [0, 100], axis=0)
    r = np.linalg.norm(demo_u, axis=1)
    table = markdown_table(
        ["task point", "hand u (x fwd, y left, z up; / reach)", "fraction of reach", "percentile x / y / z"],
        [
            [
                row["point"],
                " / ".join(f"{v:+.2f}" for v in row["u_mean"]),
                "–".join(f"{v:.2f}" for v in row["reach_fraction"]),
                " / ".join(
                    f"{a:.0f}–{b:.0f}"
                    for a, b in zip(row["percentile_min"], row["percentile_max"], strict=True)
                ),
            ]
            for row in rows
        ],
    )
    return (
        f"Where the task sits in the demonstrators' range ({source}: {len(demo_u)} right-hand frames, "
        f"u from {' / '.join(f'{v:+.2f}' for v in lo)} to {' / '.join(f'{v:+.2f}' for v in hi)}, "
        f"fraction of reach median {np.median(r):.2f}, 5–95 % {np.percentile(r, 5):.2f}–"
        f"{np.percentile(r, 95):.2f}); over the trials' layouts, through the true map:\n\n{table}"
    )


def recipe_population(roots: Sequence[Path]) -> tuple[Population, str]:
    """The demonstrators' population recorded with the datasets (all must agree) and where it came from.

    A dataset mimic did not write (no recipe stored) counts as the default population.
    """
    found: dict[str, list[str]] = {}
    pops: dict[str, Population] = {}
    for root in dict.fromkeys(roots):
        spec = read_spec(root)
        table = ((spec.meta.get("config") or {}).get("population") if spec is not None else None) or {}
        pop = from_dict(Population, table, source=f"{root} [population]")
        key = repr(to_dict(pop))
        pops[key] = pop
        found.setdefault(key, []).append(str(root))
    if len(pops) > 1:
        groups = "; ".join(", ".join(v) for v in found.values())
        raise ConfigError(
            f"the datasets record different demonstrator populations ({groups}); the operators are one "
            "population for every policy: run them separately or give one --dataset"
        )
    if not pops:
        return Population(), "default population"
    key = next(iter(pops))
    return pops[key], "population of " + ", ".join(found[key])
