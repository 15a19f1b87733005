"""Replay recorded joint trajectories on a robot adapter and measure the divergence per step.

Two modes (robomimic's ``playback_dataset`` contract):

* **kinematic**: write the recorded ``q_t`` and recompute poses (``mj_kinematics``; no physics).
  Joint divergence is zero by construction; the end-effector divergence checks that the model
  reproduces the recorded poses (a different model XML would show up here).
* **dynamic**: ``reset_to`` the recorded initial state, then apply the recorded action ``a_t``
  for one control period per frame. Frame ``t``'s recorded state is the state *before* ``a_t``
  (LeRobot convention), so the replayed state before step ``t`` is compared with it.

Per-step divergence (arrays of length ``T``):

    e_q[t]   = sqrt(mean_j (q̂_t,j − q_t,j)²)                     joint RMS (rad)
    e_eef[t] = max_e ‖p̂_t,e − p_t,e‖ · 1000                 end-effector position (mm)

Arrays are ``(T, n_joints)`` for joints and ``(T, 7)`` poses ``[x y z qx qy qz qw]`` per end effector (``RobotAdapter.end_effectors``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from mimic.errors import SimulationError
from mimic.robots.adapter import RobotAdapter

StepHook = Callable[[int, np.ndarray, np.ndarray | None], None]  # (t, q_achieved, q_commanded)


@dataclass(frozen=True)
class Divergence:
    """Per-step divergence of a replay from the recorded states."""

    joint_rms_rad: np.ndarray  # (T,)
    eef_mm: np.ndarray  # (T,)

    def summary(self) -> dict[str, float]:
        return {
            "joint_rms_rad_max": float(np.max(self.joint_rms_rad, initial=0.0)),
            "joint_rms_rad_mean": float(np.mean(self.joint_rms_rad)) if self.joint_rms_rad.size else 0.0,
            "eef_mm_max": float(np.max(self.eef_mm, initial=0.0)),
            "eef_mm_mean": float(np.mean(self.eef_mm)) if self.eef_mm.size else 0.0,
        }


def divergence(
    q_replayed: np.ndarray,
    q_recorded: np.ndarray,
    eef_replayed: dict[str, np.ndarray],
    eef_recorded: dict[str, np.ndarray],
) -> Divergence:
    """Per-step joint RMS (rad) and worst-arm end-effector position error (mm)."""
    e_q = np.sqrt(np.mean((np.asarray(q_replayed, float) - np.asarray(q_recorded, float)) ** 2, axis=1))
    per_arm = [
        np.linalg.norm(eef_replayed[a][:, :3] - np.asarray(eef_recorded[a], float)[:, :3], axis=1)
        for a in eef_recorded
    ]
    e_eef = np.max(np.stack(per_arm), axis=0) * 1000.0 if per_arm else np.zeros(len(e_q))
    return Divergence(e_q, e_eef)


def replay_kinematic(
    adapter: RobotAdapter, q_rad: np.ndarray, arms: tuple[str, ...], hook: StepHook | None = None
) -> dict[str, np.ndarray]:
    """Set each recorded ``q_rad[t]`` (T, n) and return the poses ``{effector: (T, 7)}`` of ``arms``
    (names from :attr:`RobotAdapter.end_effectors`)."""
    q_rad = np.asarray(q_rad, dtype=float)
    eef = {arm: np.empty((len(q_rad), 7)) for arm in arms}
    for t, q in enumerate(q_rad):
        adapter.set_joint_positions(q)
        for arm in arms:
            pos, quat = adapter.eef_pose(arm)
            eef[arm][t, :3], eef[arm][t, 3:] = pos, quat
        if hook is not None:
            hook(t, q, None)
    return eef


def replay_dynamic(
    adapter: RobotAdapter,
    initial_state: np.ndarray,
    actions: np.ndarray,
    arms: tuple[str, ...],
    hook: StepHook | None = None,
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """From ``initial_state``, apply each ``actions[t]`` (T, n); return the states before each action.

    Returns ``q (T, n)`` and ``{arm: (T, 7)}``: entry ``t`` is observed *before* ``actions[t]``.
    """
    actions = np.asarray(actions, dtype=float)
    obs = adapter.reset_to(initial_state)
    q = np.empty((len(actions), len(adapter.joint_names)))
    eef = {arm: np.empty((len(actions), 7)) for arm in arms}
    for t, a_t in enumerate(actions):
        q[t] = obs["q_rad"]
        for arm in arms:
            eef[arm][t] = obs[f"eef.{arm}"]
        if hook is not None:
            hook(t, q[t], a_t)
        try:
            obs = adapter.apply_joint_targets(a_t)
        except SimulationError as e:
            raise SimulationError(f"dynamic replay failed at frame {t}: {e}") from e
    return q, eef
