"""Kinematics with pinocchio, built from the same MJCF file that MuJoCo simulates.

Poses are ``(pos_m, quat_xyzw)`` in the model's world frame (the MJCF world; for Baxter that is the
robot base at the origin of ``robot.xml``). Joint vectors ``q_rad`` are ordered as
:attr:`Kinematics.joint_names`.

IK is damped least squares on the 6-D frame error (``pinocchio.log6`` of ``T_target⁻¹ T``, in the
LOCAL frame) with joint-limit clamping after every step, optionally restricted to a subset of joints
(one arm of a two-arm robot) and with a nullspace pull toward a rest posture. DLS is local: from
one start it stalls against a joint limit for ~18 % of random full-pose Baxter targets;
``ik(..., restarts=20)`` retries from seeded random configurations and reaches 99.8 % of them
(``docs/robots.md`` has the measurement).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TypedDict

import numpy as np
import pinocchio as pin

from mimic.errors import UnknownNameError

Pose = tuple[np.ndarray, np.ndarray]  # (pos_m (3,), quat_xyzw (4,))


@dataclass(frozen=True)
class IKResult:
    q_rad: np.ndarray  # solution, full joint vector (nq,)
    success: bool  # position and rotation errors within tolerance
    pos_err_m: float  # ‖p - p*‖ at the solution
    rot_err_rad: float  # angle of R*ᵀR at the solution
    iterations: int


class _DLSOptions(TypedDict):
    """The options of one damped least-squares solve (see :meth:`Kinematics.ik`)."""

    joints: np.ndarray | None
    q_rest_rad: np.ndarray | None
    rest_gain: float
    position_only: bool
    damping: float
    max_iters: int
    tol_pos_m: float
    tol_rot_rad: float
    max_step_rad: float
    null_tol_rad: float | None


class Kinematics:
    """Forward/inverse kinematics of a fixed-base serial or tree robot."""

    def __init__(self, model: pin.Model) -> None:
        self.model = model
        self.data = model.createData()
        self.joint_names: tuple[str, ...] = tuple(model.names[1:])
        self.lower_rad = np.array(model.lowerPositionLimit, dtype=float)
        self.upper_rad = np.array(model.upperPositionLimit, dtype=float)

    @classmethod
    def from_mjcf(cls, path: str | Path) -> Kinematics:
        """Load the kinematic tree of an MJCF file (fixed base)."""
        return cls(pin.buildModelFromMJCF(str(path)))

    @property
    def nq(self) -> int:
        return self.model.nq

    def frame_id(self, frame: str) -> int:
        if not self.model.existFrame(frame):
            raise UnknownNameError("frame", frame, [f.name for f in self.model.frames])
        return self.model.getFrameId(frame)

    def joint_indices(self, names: list[str] | tuple[str, ...]) -> np.ndarray:
        """Indices into ``q`` of the named (1-DoF) joints."""
        missing = [n for n in names if n not in self.joint_names]
        if missing:
            raise UnknownNameError("joint", missing[0], self.joint_names)
        return np.array([self.model.joints[self.model.getJointId(n)].idx_q for n in names])

    def fk_se3(self, q_rad: np.ndarray, frame: str) -> pin.SE3:
        fid = self.frame_id(frame)
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q_rad, dtype=float))
        return self.data.oMf[fid].copy()

    def fk(self, q_rad: np.ndarray, frame: str) -> Pose:
        """World pose of ``frame``: ``(pos_m, quat_xyzw)``."""
        T = self.fk_se3(q_rad, frame)
        return T.translation.copy(), pin.Quaternion(T.rotation).coeffs().copy()

    def fk_many(self, q_rad: np.ndarray, frames: list[str]) -> dict[str, Pose]:
        """Poses of several frames for one configuration (one kinematics pass)."""
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q_rad, dtype=float))
        out = {}
        for f in frames:
            T = self.data.oMf[self.frame_id(f)]
            out[f] = (T.translation.copy(), pin.Quaternion(T.rotation).coeffs().copy())
        return out

    def clamp(self, q_rad: np.ndarray) -> np.ndarray:
        return np.clip(q_rad, self.lower_rad, self.upper_rad)

    def random_q(self, rng: np.random.Generator, margin_rad: float = 0.0) -> np.ndarray:
        """A uniformly random configuration ``margin_rad`` inside the joint limits."""
        return rng.uniform(self.lower_rad + margin_rad, self.upper_rad - margin_rad)

    def ik(
        self,
        target: Pose | pin.SE3,
        frame: str,
        q0_rad: np.ndarray,
        *,
        joints: np.ndarray | None = None,
        q_rest_rad: np.ndarray | None = None,
        rest_gain: float = 0.0,
        position_only: bool = False,
        damping: float = 1e-4,
        max_iters: int = 200,
        tol_pos_m: float = 1e-4,
        tol_rot_rad: float = 1e-3,
        max_step_rad: float = 0.3,
        null_tol_rad: float | None = None,
        restarts: int = 0,
        rng: np.random.Generator | None = None,
    ) -> IKResult:
        """Damped least-squares IK for ``frame`` (joint limits respected by clamping).

        Each step solves ``dq = -Jᵀ (J Jᵀ + λ I)⁻¹ e`` with ``e = log6(T*⁻¹ T)`` (local frame),
        plus ``(I - J⁺J) · rest_gain · (q_rest - q)`` when a rest posture is given (the nullspace
        term resolves redundancy toward a preferred, e.g. elbow-down, posture).

        By default a solve stops as soon as the pose is within tolerance, so a warm-started solve
        barely moves along the self-motion manifold and the redundant joints keep whatever the
        history left them at. With ``null_tol_rad`` it also iterates, once the pose is reached,
        until a whole step (task + nullspace) moves the joints by less than that norm: the
        solution is then the posture closest to ``q_rest`` among those reaching the target (a
        local minimum of ``‖q - q_rest‖`` on the self-motion manifold), a function of the target
        rather than of the path taken to it.

        DLS is a local method: from one start it can stall against a joint limit or in a
        configuration where the clamped step points away from the goal. With ``restarts > 0``
        a failed solve is retried from up to ``restarts`` uniformly random configurations of the
        ``joints`` subset (the other joints keep ``q0``; ``rng`` defaults to a fixed seed, so
        results are deterministic) and the first success, else the smallest error, is returned.
        """
        kwargs = _DLSOptions(
            joints=joints,
            q_rest_rad=q_rest_rad,
            rest_gain=rest_gain,
            position_only=position_only,
            damping=damping,
            max_iters=max_iters,
            tol_pos_m=tol_pos_m,
            tol_rot_rad=tol_rot_rad,
            max_step_rad=max_step_rad,
            null_tol_rad=null_tol_rad,
        )
        best = self._ik_once(target, frame, q0_rad, **kwargs)
        if restarts > 0 and not best.success:
            best = self._restart(best, target, frame, q0_rad, kwargs, restarts, rng)
        return best

    def _restart(
        self,
        best: IKResult,
        target: Pose | pin.SE3,
        frame: str,
        q0_rad: np.ndarray,
        kwargs: _DLSOptions,
        restarts: int,
        rng: np.random.Generator | None,
    ) -> IKResult:
        """Retry a failed solve from up to ``restarts`` random configurations of the ``joints`` subset
        (the others keep ``q0``); the first success, else the smallest error (see :meth:`ik`)."""
        joints = kwargs["joints"]
        idx = np.arange(self.nq) if joints is None else np.asarray(joints)
        rng = rng if rng is not None else np.random.default_rng(0)
        for _ in range(restarts):
            if best.success:
                break
            q_start = np.asarray(q0_rad, dtype=float).copy()
            q_start[idx] = rng.uniform(self.lower_rad[idx], self.upper_rad[idx])
            res = self._ik_once(target, frame, q_start, **kwargs)
            its = best.iterations + res.iterations
            if res.success or res.pos_err_m + res.rot_err_rad < best.pos_err_m + best.rot_err_rad:
                best = IKResult(res.q_rad, res.success, res.pos_err_m, res.rot_err_rad, its)
            else:
                best = IKResult(best.q_rad, False, best.pos_err_m, best.rot_err_rad, its)
        return best

    def _ik_once(
        self,
        target: Pose | pin.SE3,
        frame: str,
        q0_rad: np.ndarray,
        *,
        joints: np.ndarray | None,
        q_rest_rad: np.ndarray | None,
        rest_gain: float,
        position_only: bool,
        damping: float,
        max_iters: int,
        tol_pos_m: float,
        tol_rot_rad: float,
        max_step_rad: float,
        null_tol_rad: float | None = None,
    ) -> IKResult:
        """One DLS solve from ``q0_rad`` (see :meth:`ik`)."""
        T_goal = target if isinstance(target, pin.SE3) else _se3(*target)
        fid = self.frame_id(frame)
        idx = np.arange(self.nq) if joints is None else np.asarray(joints)
        q = self.clamp(np.asarray(q0_rad, dtype=float).copy())
        rows = slice(0, 3) if position_only else slice(0, 6)
        it = 0
        for it in range(1, max_iters + 1):
            pin.framesForwardKinematics(self.model, self.data, q)
            T = self.data.oMf[fid]
            err6 = pin.log6(T_goal.actInv(T)).vector
            pos_err = float(np.linalg.norm(T.translation - T_goal.translation))
            rot_err = float(np.linalg.norm(err6[3:]))
            reached = pos_err < tol_pos_m and (position_only or rot_err < tol_rot_rad)
            if reached and (null_tol_rad is None or q_rest_rad is None or rest_gain <= 0):
                return IKResult(q, True, pos_err, rot_err, it)
            J6 = pin.computeFrameJacobian(self.model, self.data, q, fid, pin.LOCAL)
            if position_only:  # position error in the world frame, world-aligned Jacobian
                J6 = pin.computeFrameJacobian(self.model, self.data, q, fid, pin.LOCAL_WORLD_ALIGNED)
                err = T.translation - T_goal.translation
            else:
                J6 = pin.Jlog6(T_goal.actInv(T)) @ J6
                err = err6
            J = J6[rows][:, idx]
            JJt = J @ J.T + damping * np.eye(J.shape[0])
            dq_sub = -J.T @ np.linalg.solve(JJt, err)
            if q_rest_rad is not None and rest_gain > 0:
                N = np.eye(len(idx)) - J.T @ np.linalg.solve(JJt, J)
                dq_sub += N @ (rest_gain * (q_rest_rad[idx] - q[idx]))
                settled = null_tol_rad is not None and np.linalg.norm(dq_sub) < null_tol_rad
                if reached and settled:  # settled on the self-motion manifold
                    return IKResult(q, True, pos_err, rot_err, it)
            step = np.max(np.abs(dq_sub))
            if step > max_step_rad:
                dq_sub *= max_step_rad / step
            q[idx] += dq_sub
            q = self.clamp(q)
        pin.framesForwardKinematics(self.model, self.data, q)
        T = self.data.oMf[fid]
        pos_err = float(np.linalg.norm(T.translation - T_goal.translation))
        rot_err = float(np.linalg.norm(pin.log3(T_goal.rotation.T @ T.rotation)))
        ok = pos_err < tol_pos_m and (position_only or rot_err < tol_rot_rad)
        return IKResult(q, ok, pos_err, rot_err, it)


def _se3(pos_m: np.ndarray, quat_xyzw: np.ndarray) -> pin.SE3:
    x, y, z, w = np.asarray(quat_xyzw, dtype=float)
    return pin.SE3(pin.Quaternion(w, x, y, z).normalized().toRotationMatrix(), np.asarray(pos_m, float))
