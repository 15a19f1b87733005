"""One start for every mop run: the lead-in from the home posture to a take's first pose.

The human is already at their first pose when a take's video starts; the robot starts at home (over
the box centre). Every robot run of chapter 4 — method 1's execution, PILQR's rollouts, the robot
views the TCN is trained on, and ``mimic eval mop`` — therefore begins from the same state: the
UR10e reset at home, then driven for :data:`LEAD_IN_S` = 2 s at :data:`LEAD_IN_HZ` = 30 Hz toward
the take's first joint pose ``q_start`` (velocity-limited; the far corners of the box are reached in
about 1 s). The lead-in is neither recorded nor costed: step 0 of every run is the state at its end.

:func:`start_state` computes that state once (a 30 Hz adapter, whatever the caller's control rate);
:func:`lead_in` puts any adapter into it with ``reset_to``, so a 10 Hz PILQR rollout and a 30 Hz
method-1 execution start bit-identical.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from mimic.errors import SimulationError
from mimic.robots.ur10e_mop import UR10eMopAdapter
from mimic.robots.ur10e_scene import HOME_Q_RAD

LEAD_IN_S = 2.0  # home → the take's first pose, before step 0 (not recorded, not costed)
LEAD_IN_HZ = 30.0  # the video rate; the lead-in's control rate whatever the run's rate


def start_q_or_home(q_start_rad: np.ndarray | tuple[float, ...] | None) -> np.ndarray:
    """``q_start_rad`` as a (6,) float array, or the home posture for None."""
    if q_start_rad is None:
        return HOME_Q_RAD.copy()
    q = np.asarray(q_start_rad, dtype=float).reshape(-1)
    if q.shape != (6,) or not np.all(np.isfinite(q)):
        raise SimulationError(
            f"a mop run's start pose must be 6 finite joint angles (rad), got {q_start_rad!r}"
        )
    return q


@lru_cache(maxsize=64)
def _start_state(q_key: tuple[float, ...], seconds: float) -> np.ndarray:
    robot = UR10eMopAdapter(control_freq_hz=LEAD_IN_HZ)
    try:
        robot.reset()
        for _ in range(round(seconds * LEAD_IN_HZ)):
            robot.apply_joint_targets(np.array(q_key))
        return robot.get_state()
    finally:
        robot.close()


def start_state(q_start_rad: np.ndarray | tuple[float, ...] | None, seconds: float = LEAD_IN_S) -> np.ndarray:
    """The adapter state after the lead-in toward ``q_start_rad`` (None: home), ``get_state`` layout."""
    if seconds < 0 or not np.isfinite(seconds):
        raise SimulationError(f"the lead-in must last a finite time >= 0 s, got {seconds}")
    q = start_q_or_home(q_start_rad)
    return _start_state(tuple(float(v) for v in q), float(seconds)).copy()


def lead_in(
    robot: UR10eMopAdapter, q_start_rad: np.ndarray | tuple[float, ...] | None, seconds: float = LEAD_IN_S
) -> dict[str, np.ndarray]:
    """Reset ``robot`` to the state after the lead-in (:func:`start_state`); returns its observation."""
    robot.reset()
    return robot.reset_to(start_state(q_start_rad, seconds))
