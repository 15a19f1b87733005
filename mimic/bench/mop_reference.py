"""The per-frame mop rollouts as they ran before the lockstep path: the baseline of ``mimic bench --suite mop``.

:func:`per_frame_rollouts` is the loop the bench timed before (2.55 s per iteration on a quiet
machine, docs/mop_rl.md): one :class:`~mimic.policies.pilqr.mop.MopSim`, one rollout after another,
one first-person frame rendered and embedded per call, and the PD loop of every physics substep in
plain numpy (:func:`reference_substeps`, which the adapter's buffered loop must equal bit for bit:
tests/policies/pilqr/test_lockstep.py).
"""

from __future__ import annotations

import types

import numpy as np

from mimic.policies.pilqr.lqr import LinearGaussianController
from mimic.policies.pilqr.mop import LAYOUT, MopSim
from mimic.robots.ur10e_mop import KD, KP, UR10eMopAdapter
from mimic.robots.ur10e_scene import TORQUE_LIMITS_NM, VEL_LIMITS_RAD_S


def reference_substeps(robot: UR10eMopAdapter, q_target: np.ndarray) -> None:
    """``robot.n_substeps`` physics steps toward ``q_target`` with the PD loop written plainly."""
    max_step = VEL_LIMITS_RAD_S * robot.model.opt.timestep
    d = robot.data
    for _ in range(robot.n_substeps):
        robot._q_cmd = robot._q_cmd + np.clip(q_target - robot._q_cmd, -max_step, max_step)
        robot._mj.mj_step1(robot.model, d)
        q, qd = d.qpos[robot._arm_qpos], d.qvel[robot._arm_dof]
        tau = KP * (robot._q_cmd - q) - KD * qd + d.qfrc_bias[robot._arm_dof]
        d.ctrl[:] = np.clip(tau, -TORQUE_LIMITS_NM, TORQUE_LIMITS_NM)
        robot._mj.mj_step2(robot.model, d)


def reference_sim(sim: MopSim) -> MopSim:
    """``sim`` with its robot stepped by :func:`reference_substeps` (the loop before buffering)."""
    robot = sim.robot
    robot._substeps = types.MethodType(reference_substeps, robot)  # type: ignore[method-assign]
    return sim


def per_frame_rollouts(
    sim: MopSim, pol: LinearGaussianController, noise: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(X (N,T,dX), U (N,T,dU)): one rollout of ``pol`` per row of ``noise`` (N, T, dU), one after another."""
    N, T, dU = noise.shape
    X, U = np.zeros((N, T, LAYOUT.dim)), np.zeros((N, T, dU))
    for i in range(N):
        x = sim.reset()
        for t in range(T):
            X[i, t], U[i, t] = x, pol.act(t, x, noise[i, t])
            if t < T - 1:
                x = sim.step(U[i, t])
    return X, U
