"""The declared perturbations of a take's imitation, and their rollouts through PILQR's own ``MopSim``.

The **imitation** of a take is the IK of the human's mop path (ground truth where the footage has it,
else method 1's MIL track) executed open loop under one start and one clock (docs/mop.md): after
the lead-in to its first pose, the target of step t is the pose for the human frame at the step's
end. Each **perturbation** changes that path and is executed the same way:

* ``shift±1``, ``shift±2``: the path run 1 or 2 control steps early (−) or late (+);
* ``u±d``, ``v±d`` for d in 2, 5, 10, 20 cm: a constant offset forward/back, left/right (clipped
  into the box as :func:`mimic.eval.mop_reward.displaced_paths` does);
* ``raised``, ``lowered``: the mop joint 3 cm above / 2 cm below the working height;
* ``frozen`` (the first point held), ``reversed`` (the path backwards), ``half`` (half-size about
  its mean), ``home`` (the robot holding its home posture, started at home).

:func:`candidate_rollouts` returns every candidate's states and actions; the cost of any weight
setting is then a function of them (:mod:`.weights`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mimic.errors import DatasetError
from mimic.policies.mop_tracking.ik import solve_waypoints
from mimic.policies.mop_tracking.pipeline import waypoints_world
from mimic.policies.pilqr.lqr import LinearGaussianController
from mimic.policies.pilqr.mop import LAYOUT, MopSim
from mimic.robots.ur10e_scene import BOX_DEPTH_M, BOX_WIDTH_M, HOME_Q_RAD, MOP_JOINT_HEIGHT_M

OFFSETS_M = (0.02, 0.05, 0.10, 0.20)
RAISE_M, LOWER_M = 0.03, -0.02
MARGIN_M = 0.06  # offsets are clipped this far inside the tape


@dataclass(frozen=True)
class Candidate:
    """A robot path to cost: ``uv`` (T + 1, 2) box frame at PILQR's instants, mop-joint height offset."""

    name: str
    uv: np.ndarray | None  # None: the home posture
    dz_m: float = 0.0


def human_uv_at_steps(
    uv_frames: np.ndarray, ok: np.ndarray, frame_index: np.ndarray, where: str
) -> np.ndarray:
    """The human path at PILQR's instants 0..T (T + 1, 2): frames ``frame_index`` and the last step's end.

    Raises :class:`DatasetError` naming ``where`` when the take has no tracked frames at all.
    """
    if not np.any(ok):
        raise DatasetError(
            f"{where}: no tracked frames (the mop head was never found); cannot build its imitation"
        )
    idx = np.asarray(frame_index, dtype=int)
    step = int(idx[-1] - idx[-2]) if len(idx) > 1 else 1
    ends = np.minimum(np.append(idx, idx[-1] + step), len(uv_frames) - 1)
    return np.asarray(uv_frames, float)[ends]


def clip_to_box(uv: np.ndarray) -> np.ndarray:
    """Box-frame points (n, 2) clipped :data:`MARGIN_M` inside the tape."""
    return np.stack(
        [np.clip(uv[:, 0], MARGIN_M, BOX_DEPTH_M - MARGIN_M),
         np.clip(uv[:, 1], -BOX_WIDTH_M / 2 + MARGIN_M, BOX_WIDTH_M / 2 - MARGIN_M)], axis=1,
    )  # fmt: skip


def declared_perturbations(uv: np.ndarray) -> list[Candidate]:
    """The imitation (first) and every declared perturbation of the path ``uv`` (T + 1, 2)."""
    n = len(uv)
    out = [Candidate("imitation", uv)]
    for s in (-2, -1, 1, 2):
        out.append(Candidate(f"shift{s:+d}", uv[np.clip(np.arange(n) - s, 0, n - 1)]))
    for d in OFFSETS_M:
        for axis, name in ((0, "u"), (1, "v")):
            for sign in (1.0, -1.0):
                delta = np.zeros(2)
                delta[axis] = sign * d
                out.append(
                    Candidate(f"{name}{'+' if sign > 0 else '-'}{d * 100:.0f}cm", clip_to_box(uv + delta))
                )
    mean = uv.mean(axis=0)
    out += [
        Candidate("raised", uv, RAISE_M), Candidate("lowered", uv, LOWER_M),
        Candidate("frozen", np.repeat(uv[:1], n, axis=0)), Candidate("reversed", uv[::-1].copy()),
        Candidate("half", mean + 0.5 * (uv - mean)), Candidate("home", None),
    ]  # fmt: skip
    return out


def candidate_targets(c: Candidate) -> np.ndarray:
    """Joint poses (T + 1, 6) at PILQR's instants: the IK of the candidate's path (home: home)."""
    if c.uv is None:
        return np.tile(HOME_Q_RAD, (1, 1))
    return solve_waypoints(waypoints_world(c.uv), HOME_Q_RAD, height_m=MOP_JOINT_HEIGHT_M + c.dz_m).q_rad


def run_open_loop(sim: MopSim, q: np.ndarray, T: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """States X (T, dX), actions U (T, dU) and the pad's world position at each state (T, 3) of the
    open-loop run: start q[0], step t's target q[t+1]."""
    q = np.asarray(q, float)
    if len(q) == 1:
        q = np.repeat(q, T + 1, axis=0)
    pol = LinearGaussianController(
        np.zeros((T, 6, LAYOUT.dim)), q[1 : T + 1], np.tile(1e-12 * np.eye(6), (T, 1, 1))
    )
    sim.set_start(q[0])
    x = sim.reset()
    X, U, heads = [], [], []
    for t in range(T):
        X.append(x)
        heads.append(sim.robot.observe()["mop_head_pos"].copy())
        U.append(pol.act(t, x, np.zeros(6)))
        x = sim.step(U[-1])
    return np.array(X), np.array(U), np.array(heads)


def candidate_runs(
    sim: MopSim, uv: np.ndarray, T: int
) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """``name → (X, U, pad positions)`` for the imitation and every declared perturbation of ``uv``."""
    return {c.name: run_open_loop(sim, candidate_targets(c), T) for c in declared_perturbations(uv)}


def candidate_rollouts(sim: MopSim, uv: np.ndarray, T: int) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """``name → (X, U)`` for the imitation and every declared perturbation of ``uv`` (T + 1, 2)."""
    return {k: (X, U) for k, (X, U, _) in candidate_runs(sim, uv, T).items()}
