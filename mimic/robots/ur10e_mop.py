"""The simulated UR10e with a mop: the :class:`~mimic.robots.adapter.RobotAdapter` of thesis ch. 4.

The model is robosuite's composition of the UR10e, the mop gripper and the mopping arena
(:mod:`mimic.robots.ur10e_models`); it is stepped with raw MuJoCo (no robosuite env overhead),
the fast path for rollouts and rendering.

Control (:meth:`UR10eMopAdapter.apply_joint_targets`): one control step lasts
``1 / control_freq_hz`` s (default 30 Hz = the video frame rate) of ``n_substeps`` physics steps
of 1/600 s. The commanded position ``q_cmd`` moves toward the target at most at the UR10e's joint
velocity limits (120/120/180/180/180/180 deg/s) and a PD loop with gravity/Coriolis
compensation drives the torque motors::

    tau = clip(K_p (q_cmd - q) - K_d qd + qfrc_bias, -tau_max, tau_max)      (tau_max: UR datasheet)

The mop head is passive (damped 2-DoF joint) and touches the floor through soft contact.

State (:meth:`get_state`): ``[time, qpos (8), qvel (8), q_cmd (6)]`` float64 — MuJoCo's
``mjSTATE_INTEGRATION`` (``na = 0``) followed by the controller's commanded position; qpos/qvel order:
the six arm joints then ``head_pitch``, ``head_roll``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from mimic.errors import SimulationError, UnknownNameError
from mimic.robots.adapter import body_pose_arrays, instability_count
from mimic.robots.render_env import outside_view, setup_rendering
from mimic.robots.ur10e_models import PHYSICS_TIMESTEP_S, scene_hash, scene_xml
from mimic.robots.ur10e_scene import ARM_JOINTS, HOME_Q_RAD, TORQUE_LIMITS_NM, VEL_LIMITS_RAD_S

# first_person: on the mop handle's bracket, looking at the head (what the TCN reward sees; before
# 2026-12-12 it was the fixed mast camera, now "mast", whose view the TCN could not relate to the
# demonstrator's head camera: docs/mop_rl.md)
CAMERAS = {"third_person": "third_person", "first_person": "gripper0_head_cam", "mast": "robot0_mast"}
KP = np.array([4000.0, 4000.0, 2000.0, 500.0, 500.0, 300.0])  # N m / rad
KD = np.array([200.0, 200.0, 100.0, 25.0, 25.0, 12.0])  # N m s / rad
HEAD_JOINTS = ("gripper0_head_pitch", "gripper0_head_roll")  # qpos order: pitch, roll
ARM_LIMIT_RAD = 2 * np.pi  # datasheet joint range ±2π (IK callers restrict to ±π themselves)


def _block(idx: np.ndarray) -> slice | np.ndarray:
    """``idx`` as a slice when it is a contiguous run (indexing by it then gives a view)."""
    if len(idx) and np.array_equal(idx, np.arange(idx[0], idx[0] + len(idx))):
        return slice(int(idx[0]), int(idx[0]) + len(idx))
    return idx


class UR10eMopAdapter:
    """UR10e on an 0.8 m pedestal holding a mop, in the yellow-box mopping scene (raw MuJoCo)."""

    name = "ur10e-mop"
    joint_names: tuple[str, ...] = ARM_JOINTS
    # the handle's joint centre (site gripper0_mop_joint): rigid on the flange, so a function of q;
    # the pad below it hangs on the passive head joint (eef.mop_head in observe(), not an end effector)
    end_effectors: tuple[str, ...] = ("mop_joint",)

    def __init__(self, control_freq_hz: float = 30.0) -> None:
        setup_rendering()
        import mujoco

        self._mj = mujoco
        self.model = mujoco.MjModel.from_xml_string(scene_xml())
        self.data = mujoco.MjData(self.model)
        self.control_freq_hz = float(control_freq_hz)
        self.n_substeps = max(1, round(1.0 / (self.control_freq_hz * PHYSICS_TIMESTEP_S)))
        self._hash = scene_hash()
        self._arm_qpos = np.array([self.model.joint("robot0_" + j).qposadr[0] for j in ARM_JOINTS])
        self._arm_dof = np.array([self.model.joint("robot0_" + j).dofadr[0] for j in ARM_JOINTS])
        self._head_site = self.model.site("gripper0_mop_head").id
        self._joint_site = self.model.site("gripper0_mop_joint").id
        self._flange_site = self.model.site("robot0_flange").id
        self._pad_geom = self.model.geom("gripper0_head_pad").id
        self._eef_body = self.model.body("gripper0_eef").id
        self._head_qpos = np.array([self.model.joint(j).qposadr[0] for j in HEAD_JOINTS])
        self._head_dof = np.array([self.model.joint(j).dofadr[0] for j in HEAD_JOINTS])
        self._bodies = [self.model.body(i).name for i in range(self.model.nbody)]
        self._bodies = [b for b in self._bodies if b.startswith(("robot0_", "gripper0_"))]
        self._body_ids = np.array([self.model.body(b).id for b in self._bodies], dtype=np.intp)
        self._q_cmd = HOME_Q_RAD.copy()
        self._renderers: dict[tuple[int, int], Any] = {}
        self._vopt = mujoco.MjvOption()
        self._vopt.sitegroup[:] = 0  # hide the marker sites in camera images
        self._ready = False

    # -- protocol ---------------------------------------------------------------------------

    @classmethod
    def from_serialized(cls, meta: dict[str, Any]) -> UR10eMopAdapter:
        """The adapter :meth:`serialize` described (its control rate)."""
        return cls(control_freq_hz=float(meta.get("control_freq_hz", 30.0)))

    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        lo = self.model.jnt_range[[self.model.joint("robot0_" + j).id for j in ARM_JOINTS], 0]
        hi = self.model.jnt_range[[self.model.joint("robot0_" + j).id for j in ARM_JOINTS], 1]
        return lo.copy(), hi.copy()

    def reset(self, seed: int | None = None) -> dict[str, np.ndarray]:
        """Home posture (mop joint 0.10 m above the box centre, pad 6 cm up), at rest: the head
        hangs level (:meth:`_level_head`), as it does after a while under gravity."""
        self._mj.mj_resetData(self.model, self.data)
        self.data.qpos[self._arm_qpos] = HOME_Q_RAD
        self._q_cmd = HOME_Q_RAD.copy()
        self._mj.mj_forward(self.model, self.data)
        self._level_head()
        self._ready = True
        return self.observe()

    def state_size(self) -> int:
        return self._mj.mj_stateSize(self.model, self._mj.mjtState.mjSTATE_INTEGRATION) + len(ARM_JOINTS)

    def get_state(self) -> np.ndarray:
        self._check_ready()
        spec = self._mj.mjtState.mjSTATE_INTEGRATION
        phys = np.empty(self._mj.mj_stateSize(self.model, spec))
        self._mj.mj_getState(self.model, self.data, phys, spec)
        return np.concatenate([phys, self._q_cmd])

    def reset_to(self, state: np.ndarray) -> dict[str, np.ndarray]:
        state = np.asarray(state, dtype=float)
        if state.shape != (self.state_size(),):
            raise SimulationError(
                f"ur10e-mop state must have shape ({self.state_size()},), got {state.shape}"
            )
        n = len(ARM_JOINTS)
        self._mj.mj_setState(self.model, self.data, state[:-n], self._mj.mjtState.mjSTATE_INTEGRATION)
        self._q_cmd = state[-n:].copy()
        self._mj.mj_forward(self.model, self.data)
        self._ready = True
        return self.observe()

    def set_joint_positions(self, q_rad: np.ndarray) -> None:
        q = self._check_q(q_rad)
        self.data.qpos[self._arm_qpos] = q
        self.data.qvel[:] = 0.0
        self._q_cmd = q.copy()
        self._mj.mj_forward(self.model, self.data)
        self._ready = True

    def apply_joint_targets(self, q_target_rad: np.ndarray) -> dict[str, np.ndarray]:
        """One control step (``n_substeps`` physics steps) toward ``q_target_rad`` (6,); :meth:`observe` after it."""
        self.step_joint_targets(q_target_rad)
        return self.observe()

    def step_joint_targets(self, q_target_rad: np.ndarray) -> None:
        """:meth:`apply_joint_targets` without building the observation (read :meth:`proprio`)."""
        self._check_ready()
        q_target = self._check_q(q_target_rad)
        d = self.data
        resets = instability_count(self._mj, d)
        self._substeps(q_target)
        # mj_step2 leaves body/site/camera poses one substep old: recompute them for the new qpos
        # (kinematics only, so the integration state and the next step are unchanged)
        self._mj.mj_kinematics(self.model, d)
        self._mj.mj_comPos(self.model, d)
        self._mj.mj_camlight(self.model, d)
        # MuJoCo resets the state itself on a bad position/velocity/acceleration (then it is finite): count it
        unstable = instability_count(self._mj, d) != resets
        if unstable or not np.all(np.isfinite(d.qpos)) or not np.all(np.isfinite(d.qvel)):
            raise SimulationError(
                f"ur10e-mop physics became unstable at t={d.time:.3f} s (NaN or huge state; MuJoCo reset it)"
            )

    def proprio(self) -> np.ndarray:
        """``[q_rad (6), qd_rad_s (6), mop_height_m (1)]``: the parts of :meth:`observe` PILQR's state holds."""
        self._check_ready()
        d = self.data
        return np.concatenate(
            [d.qpos[self._arm_qpos], d.qvel[self._arm_dof], d.site_xpos[self._head_site][2:3]]
        )

    def _substeps(self, q_target: np.ndarray) -> None:
        """``n_substeps`` physics steps of the rate-limited PD loop of the module docstring.

        Written with preallocated buffers and ``out=`` ufuncs, the commanded positions computed
        before the physics (the loop runs 60 times per 10 Hz control step, so Python overhead was
        half its time); the arithmetic is the plain form's, operation by operation, so the result is
        bit-identical to (tests: ``mimic.bench.mop_reference.reference_substeps``)::

            q_cmd = q_cmd + clip(q_target - q_cmd, -v_max dt, v_max dt);  mj_step1
            ctrl = clip(K_p (q_cmd - q) - K_d qd + qfrc_bias, -tau_max, tau_max);  mj_step2
        """
        m, d, mj = self.model, self.data, self._mj
        step1, step2, minimum, maximum = mj.mj_step1, mj.mj_step2, np.minimum, np.maximum
        subtract, multiply, add = np.subtract, np.multiply, np.add
        max_step = VEL_LIMITS_RAD_S * m.opt.timestep
        lo_step, lo_tau = -max_step, -TORQUE_LIMITS_NM
        qpos, qvel, bias, ctrl = d.qpos, d.qvel, d.qfrc_bias, d.ctrl
        iq, iv = _block(self._arm_qpos), _block(self._arm_dof)  # slices read views, not copies
        a, b = np.empty(6), np.empty(6)
        # q_cmd depends on q_target and itself only: its n_substeps values first, up to the fixed point
        # where the rate limiter stops moving it (every later substep commands the same)
        q_cmd, c = np.empty((self.n_substeps, 6)), self._q_cmd
        for s in range(self.n_substeps):
            subtract(q_target, c, out=a)
            add(c, minimum(maximum(a, lo_step, out=a), max_step, out=a), out=q_cmd[s])
            if (q_cmd[s] == c).all():
                q_cmd[s + 1 :] = c
                break
            c = q_cmd[s]
        for s in range(self.n_substeps):
            step1(m, d)  # kinematics + qfrc_bias of the *current* state
            multiply(KP, subtract(q_cmd[s], qpos[iq], out=a), out=a)
            add(subtract(a, multiply(KD, qvel[iv], out=b), out=a), bias[iv], out=a)
            ctrl[:] = minimum(maximum(a, lo_tau, out=a), TORQUE_LIMITS_NM, out=a)
            step2(m, d)
        self._q_cmd = q_cmd[-1].copy()

    def observe(self) -> dict[str, np.ndarray]:
        """``q_rad`` (6), ``qd_rad_s`` (6), ``mop_q_rad`` (2: pitch, roll), ``q_cmd_rad`` (6),
        ``eef.mop_head`` / ``eef.mop_joint`` / ``eef.flange`` (7: x y z qx qy qz qw, world, m),
        ``mop_head_pos`` (3, world m: the pad's bottom centre), ``mop_height_m`` (1: its z),
        ``mop_contact_force_n`` (1: normal force of the pad on the floor)."""
        self._check_ready()
        d = self.data
        head = d.site_xpos[self._head_site].copy()
        return {
            "q_rad": d.qpos[self._arm_qpos].copy(),
            "qd_rad_s": d.qvel[self._arm_dof].copy(),
            "mop_q_rad": d.qpos[6:8].copy(),
            "q_cmd_rad": self._q_cmd.copy(),
            "eef.mop_head": self._site_pose(self._head_site),
            "eef.mop_joint": self._site_pose(self._joint_site),
            "eef.flange": self._site_pose(self._flange_site),
            "mop_head_pos": head,
            "mop_height_m": head[2:3].copy(),
            "mop_contact_force_n": np.array([self._pad_force()]),
        }

    def eef_pose(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """World ``(pos_m, quat_xyzw)`` of end effector ``name`` (:attr:`end_effectors`)."""
        if name not in self.end_effectors:
            raise UnknownNameError("end effector", name, self.end_effectors)
        pose = self._site_pose(self._joint_site)
        return pose[:3], pose[3:]

    def link_poses(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        names, pos, quat = self.link_pose_arrays()
        return {n: (pos[i], quat[i]) for i, n in enumerate(names)}

    def link_pose_arrays(self) -> tuple[tuple[str, ...], np.ndarray, np.ndarray]:
        self._check_ready()
        return (tuple(self._bodies), *body_pose_arrays(self.data, self._body_ids))

    def render(self, camera: str, width: int = 128, height: int = 128) -> np.ndarray:
        self._check_ready()
        r = self._renderer(camera, width, height)
        r.update_scene(self.data, camera=CAMERAS[camera], scene_option=self._vopt)
        return r.render().copy()

    def render_batch(self, robots: Sequence[UR10eMopAdapter], camera: str, out: np.ndarray) -> np.ndarray:
        """``out[i]`` = ``robots[i].render(camera, W, H)`` for ``out`` (N, H, W, 3) uint8, all drawn by
        this adapter's one renderer (one GL context for every robot).

        Geoms wholly outside the camera's view are left out of each scene
        (:func:`~mimic.robots.render_env.outside_view`; their alpha is 0 while the scene is built,
        which ``mjv_updateScene`` skips): from the mop's first-person camera most of the arm is out
        of view, and drawing it was half of a frame's time. The pixels are :meth:`render`'s (tests).
        """
        if out.ndim != 4 or out.shape[0] != len(robots) or out.shape[3] != 3 or out.dtype != np.uint8:
            raise SimulationError(
                f"render_batch: out must be ({len(robots)}, H, W, 3) uint8, got {out.shape} {out.dtype}"
            )
        r = self._renderer(camera, out.shape[2], out.shape[1])
        cam = self.model.camera(CAMERAS[camera]).id
        alpha = self.model.geom_rgba[:, 3].copy()
        try:
            for robot, frame in zip(robots, out, strict=True):
                robot._check_ready()
                self.model.geom_rgba[:, 3] = np.where(
                    outside_view(self.model, robot.data, cam, out.shape[2] / out.shape[1]), 0.0, alpha
                )
                r.update_scene(robot.data, camera=cam, scene_option=self._vopt)
                r.render(out=frame)
        finally:
            self.model.geom_rgba[:, 3] = alpha
        return out

    def _renderer(self, camera: str, width: int, height: int) -> Any:
        if camera not in CAMERAS:
            raise UnknownNameError("camera", camera, CAMERAS)
        key = (height, width)
        if key not in self._renderers:
            self._renderers[key] = self._mj.Renderer(self.model, height=height, width=width)
        return self._renderers[key]

    def cameras(self) -> list[str]:
        return list(CAMERAS)

    def serialize(self) -> dict[str, Any]:
        import importlib.metadata as md

        return {
            "robot": self.name,
            "model_sha256_16": self._hash,
            "mujoco": md.version("mujoco"),
            "robosuite": md.version("robosuite"),
            "control_freq_hz": self.control_freq_hz,
            "physics_timestep_s": float(self.model.opt.timestep),
            "n_substeps": self.n_substeps,
            "joint_names": list(self.joint_names),
        }

    def close(self) -> None:
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()
        self._ready = False

    # -- helpers ----------------------------------------------------------------------------

    def _level_head(self) -> None:
        """Set the passive head joints to where the head hangs at rest: its z axis (handle → pad)
        straight down, pad flat. With the head at 0 (aligned with the 40° handle) it takes
        seconds to swing level (damping 0.05 N m s/rad against a gravity torque of 0.03 N m/rad),
        so a reset robot put its pad down tilted ~30°, where the pad wedges under the stiff arm
        and jams (docs/mop.md, "The mop-pad jam").

        Head z in the eef frame is ``R_y(pitch) R_x(roll) e_z = (cos r sin p, −sin r, cos r cos p)``;
        equal to ``d = R_eef^T (0, 0, −1)``: ``roll = asin(−d_y)``, ``pitch = atan2(d_x, d_z)``.
        """
        R_world_eef = self.data.xmat[self._eef_body].reshape(3, 3)
        d = R_world_eef.T @ np.array([0.0, 0.0, -1.0])
        self.data.qpos[self._head_qpos] = [np.arctan2(d[0], d[2]), np.arcsin(np.clip(-d[1], -1.0, 1.0))]
        self.data.qvel[self._head_dof] = 0.0
        self._mj.mj_forward(self.model, self.data)

    def _check_ready(self) -> None:
        if not self._ready:
            raise SimulationError("ur10e-mop: call reset() (or reset_to/set_joint_positions) first")

    def _check_q(self, q_rad: np.ndarray) -> np.ndarray:
        q = np.asarray(q_rad, dtype=float)
        if q.shape != (6,) or not np.all(np.isfinite(q)):
            raise SimulationError(f"ur10e-mop joint vector must be 6 finite values (rad), got {q!r}")
        return q

    def _site_pose(self, site: int) -> np.ndarray:
        mat = self.data.site_xmat[site]
        quat_wxyz = np.empty(4)
        self._mj.mju_mat2Quat(quat_wxyz, mat)
        return np.concatenate([self.data.site_xpos[site], quat_wxyz[[1, 2, 3, 0]]])

    def _pad_force(self) -> float:
        total = 0.0
        f6 = np.empty(6)
        for i in range(self.data.ncon):
            c = self.data.contact[i]
            if self._pad_geom in (c.geom1, c.geom2):
                self._mj.mj_contactForce(self.model, self.data, i, f6)
                total += f6[0]
        return float(total)
