"""Baxter in robosuite, driven through MuJoCo directly (the fast path).

The world is composed by robosuite (:mod:`mimic.robots.baxter_scene`) and stepped with the
``mujoco`` bindings: one :meth:`BaxterAdapter.apply_joint_targets` call is ``1 / control_freq_hz``
seconds of physics in ``n_substeps = round(1 / (control_freq_hz · timestep))`` MuJoCo steps.

Joint-position control (computed torque with gravity/Coriolis compensation), per physics substep:

    r(s)  = q₀ + (q* − q₀) · s,   ṙ = (q* − q₀) / T          (s = elapsed / T ∈ (0, 1], from q₀ at the step start)
    τ     = M(q) [K_p (r − q) + K_d (ṙ − q̇)] + c(q, q̇)        (c = MuJoCo's qfrc_bias: gravity + Coriolis)
    τ     ← clip(τ, robosuite's actuator torque limits)         (50/100/50/50/15/15/15 N·m per arm)

with ``K_p = ω²``, ``K_d = 2ζω`` (ω = 40 rad/s, ζ = 1: critically damped, ω·dt = 0.08 so explicit
Euler at robosuite's 2 ms step is far from its stability limit). Scaling by the joint-space inertia
``M(q)`` makes every joint a unit second-order system, so one pair of gains fits shoulder and
wrist alike; the ramp reference avoids a torque spike at every 50 ms target update. The controller
has no internal state (the ramp starts at the measured ``q₀``), so the MuJoCo state *is* the whole
state and :meth:`reset_to` reproduces trajectories bit for bit. We use robosuite's own torque
actuators rather than MuJoCo ``<position>`` actuators because those would need the MJCF edited (a
different model than robosuite's) and cannot compensate gravity.

State layout (:meth:`get_state`): MuJoCo's ``mjSTATE_INTEGRATION`` vector (time, qpos, qvel, act,
warm-start accelerations, ctrl, ...; ``mujoco.mj_stateSize`` elements) so that a restored state
steps identically. Poses are world-frame ``(pos_m, quat_xyzw)``; the robot base sits at robosuite's
arena offset (``base_transform``), which maps pinocchio's ``robot.xml`` frame to the world.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mimic.errors import SimulationError, UnknownNameError
from mimic.robots.adapter import Pose, body_pose_arrays, instability_count
from mimic.robots.baxter_model import ARMS, hand_frame, joint_names, neutral_q
from mimic.robots.baxter_pick_place import named_scene
from mimic.robots.baxter_scene import ROBOT_PREFIX, SceneSpec, compile_scene, set_render_appearance
from mimic.robots.render_env import OffscreenRenderer, configure_model_for_rendering, setup_rendering

OMEGA_RAD_S = 40.0  # closed-loop natural frequency of the joint PD (rad/s)
ZETA = 1.0  # damping ratio (critically damped)


def _xyzw(quat_wxyz: np.ndarray) -> np.ndarray:
    return np.array([quat_wxyz[1], quat_wxyz[2], quat_wxyz[3], quat_wxyz[0]])


class BaxterAdapter:
    """The :class:`~mimic.robots.adapter.RobotAdapter` of robosuite's Baxter (two 7-DoF arms).

    ``scene`` is ``"empty"``, ``"table"`` or a :class:`~mimic.robots.baxter_scene.SceneSpec`
    (objects, grippers, cameras, customize/on_reset hooks: the extension point for task scenes).
    ``cameras`` restricts the names :meth:`render` accepts (default: every camera of the model).
    ``render_quality`` is ``"fast"`` (datasets) or ``"pretty"``.
    """

    name = "baxter"
    end_effectors: tuple[str, ...] = ARMS

    def __init__(
        self,
        scene: str | SceneSpec = "empty",
        cameras: tuple[str, ...] | None = None,
        control_freq_hz: float = 20.0,
        render_quality: str = "fast",
        omega_rad_s: float = OMEGA_RAD_S,
        zeta: float = ZETA,
    ) -> None:
        setup_rendering()
        import mujoco

        self._mj = mujoco
        self.scene = scene if isinstance(scene, SceneSpec) else SceneSpec(arena=scene)
        self.compiled = compile_scene(self.scene)
        self.model = self.compiled.model
        configure_model_for_rendering(self.model, render_quality)
        set_render_appearance(self.model, render_quality)
        self.data = mujoco.MjData(self.model)
        self.control_freq_hz = float(control_freq_hz)
        self.n_substeps = self._substeps()
        self.kp, self.kd = omega_rad_s**2, 2.0 * zeta * omega_rad_s
        self.joint_names = tuple(n for arm in ARMS for n in joint_names(arm))
        self._index_joints()
        self._make_io()
        all_cams = [self.model.camera(i).name for i in range(self.model.ncam)]
        for cam in cameras or ():
            if cam not in all_cams:
                raise UnknownNameError("camera", cam, all_cams)
        self._cameras = list(cameras) if cameras else all_cams
        self._renderer = OffscreenRenderer(self.model, render_quality)
        self._state_spec = mujoco.mjtState.mjSTATE_INTEGRATION
        self._ready = False
        self._rng = np.random.default_rng(0)

    @classmethod
    def from_serialized(cls, meta: dict[str, Any]) -> BaxterAdapter:
        """The adapter :meth:`serialize` described: its scene (by name) and control rate."""

        scene = named_scene(str(meta.get("scene_name") or meta.get("scene") or "empty"))
        return cls(scene=scene, control_freq_hz=float(meta.get("control_freq_hz", 20.0)))

    # -- model indexing --------------------------------------------------------------------

    def _substeps(self) -> int:
        n = 1.0 / (self.control_freq_hz * self.model.opt.timestep)
        if self.control_freq_hz <= 0 or abs(n - round(n)) > 1e-6:
            raise SimulationError(
                f"control_freq_hz={self.control_freq_hz} is not a whole number of {self.model.opt.timestep} s physics steps"
            )
        return round(n)

    def _index_joints(self) -> None:
        m, mj = self.model, self._mj
        jids = [mj.mj_name2id(m, mj.mjtObj.mjOBJ_JOINT, ROBOT_PREFIX + n) for n in self.joint_names]
        self._qadr = np.array([m.jnt_qposadr[j] for j in jids])
        self._dadr = np.array([m.jnt_dofadr[j] for j in jids])
        self._lower, self._upper = m.jnt_range[jids, 0].copy(), m.jnt_range[jids, 1].copy()
        act = [
            int(np.flatnonzero((m.actuator_trnid[:, 0] == j) & (m.actuator_trntype == 0))[0]) for j in jids
        ]
        self._act = np.array(act)
        self._tau_lo, self._tau_hi = m.actuator_ctrlrange[act, 0].copy(), m.actuator_ctrlrange[act, 1].copy()
        self._a_full, self._tau_full = np.zeros(m.nv), np.zeros(m.nv)
        self._e, self._f, self._tau = (np.zeros(len(jids)) for _ in range(3))
        self._hand_bodies = {arm: m.body(ROBOT_PREFIX + hand_frame(arm)).id for arm in ARMS}
        self._base_body = m.body(ROBOT_PREFIX + "base").id
        self._link_bodies = {
            m.body(i).name.removeprefix(ROBOT_PREFIX): i
            for i in range(m.nbody)
            if m.body(i).name.startswith(ROBOT_PREFIX)
        }
        self._link_names = tuple(self._link_bodies)
        self._link_ids = np.fromiter(self._link_bodies.values(), dtype=np.intp)

    # -- protocol --------------------------------------------------------------------------

    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        return self._lower.copy(), self._upper.copy()

    def cameras(self) -> list[str]:
        return list(self._cameras)

    def reset(self, seed: int | None = None) -> dict[str, np.ndarray]:
        """Home posture (``baxter_model.neutral_q``), zero velocity, t = 0; then ``scene.on_reset``."""
        mj = self._mj
        mj.mj_resetData(self.model, self.data)
        self.data.qpos[self._qadr] = neutral_q()
        for joint, (pos, quat) in self.scene.object_poses.items():
            adr = self.model.jnt_qposadr[self.model.joint(joint).id]
            self.data.qpos[adr : adr + 7] = [*pos, *quat]
        self._rng = np.random.default_rng(seed)
        if self.scene.on_reset is not None:
            self.scene.on_reset(self.model, self.data, self._rng)
        mj.mj_forward(self.model, self.data)
        self._ready = True
        return self.observe()

    def get_state(self) -> np.ndarray:
        self._require_ready()
        state = np.empty(self._mj.mj_stateSize(self.model, self._state_spec))
        self._mj.mj_getState(self.model, self.data, state, self._state_spec)
        return state

    def state_size(self) -> int:
        return int(self._mj.mj_stateSize(self.model, self._state_spec))

    def reset_to(self, state: np.ndarray) -> dict[str, np.ndarray]:
        state = np.asarray(state, dtype=float).ravel()
        if state.size != self.state_size():
            raise SimulationError(
                f"baxter state has {state.size} values; this model expects {self.state_size()} "
                "(mjSTATE_INTEGRATION); was it recorded with another scene?"
            )
        self._mj.mj_setState(self.model, self.data, state, self._state_spec)
        self._update_poses()
        self._ready = True
        return self.observe()

    def set_joint_positions(self, q_rad: np.ndarray) -> None:
        self.data.qpos[self._qadr] = q_rad
        self.data.qvel[self._dadr] = 0.0
        self._mj.mj_kinematics(self.model, self.data)  # poses only: the fast kinematic path
        self._mj.mj_camlight(self.model, self.data)  # cameras that move with the robot
        self._ready = True

    def apply_joint_targets(self, q_target_rad: np.ndarray) -> dict[str, np.ndarray]:
        self._require_ready()
        self.step_control(np.asarray(q_target_rad, dtype=float))
        return self.observe()

    def step_control(self, q_target_rad: np.ndarray) -> None:
        """One control period of computed-torque tracking (module docstring), without observing.

        The inner loop runs on cached views of MuJoCo's buffers with preallocated outputs (8 small
        numpy ops and 3 MuJoCo calls per 2 ms substep, no temporaries). When the arm dofs are not
        contiguous (grippers interleave finger joints) they are gathered/scattered around it.
        """
        m, d, mj, n = self.model, self.data, self._mj, self.n_substeps
        v, gather = self._io, self._gather
        q0 = d.qpos[self._qadr]
        dq_ref = np.asarray(q_target_rad, dtype=float) - q0
        # c_k = K_p r(s_k) + K_d ṙ with r(s_k) = q0 + dq_ref k/n, so a = c_k − K_p q − K_d q̇
        c = (
            self.kp * (q0 + np.outer(np.arange(1, n + 1) / n, dq_ref))
            + self.kd * self.control_freq_hz * dq_ref
        )
        e, f, tau = self._e, self._f, self._tau
        resets = instability_count(mj, d)
        for k in range(n):
            mj.mj_step1(m, d)  # positions/velocities: M(q), qfrc_bias at the current state
            if gather:
                self._gather_state()
            np.multiply(v["q"], self.kp, out=e)
            np.subtract(c[k], e, out=e)
            np.multiply(v["qd"], self.kd, out=f)
            np.subtract(e, f, out=v["a"])
            if gather:
                self._a_full[self._dadr] = v["a"]
            mj.mj_mulM(m, d, self._tau_full, self._a_full)  # M(q) a
            np.add(self._tau_full[self._dadr] if gather else v["tau"], v["bias"], out=tau)  # + c(q, q̇)
            np.maximum(tau, self._tau_lo, out=tau)
            np.minimum(tau, self._tau_hi, out=v["ctrl"])
            if gather:
                d.ctrl[self._act] = v["ctrl"]
            mj.mj_step2(m, d)
        self._update_poses()
        # MuJoCo resets the state itself on a bad position/velocity/acceleration (then it is finite): count it
        if instability_count(mj, d) != resets or not np.all(np.isfinite(d.qpos)):
            raise SimulationError(
                f"Baxter physics became unstable at t={d.time:.3f} s (NaN or huge state; MuJoCo reset it)"
            )

    def _make_io(self) -> None:
        """Arrays the control loop reads/writes: views into MjData when the arm dofs are contiguous."""
        d, nj = self.data, len(self.joint_names)

        def span(idx: np.ndarray) -> slice | None:
            ok = np.array_equal(idx, np.arange(idx[0], idx[0] + idx.size))
            return slice(int(idx[0]), int(idx[0]) + idx.size) if ok else None

        sq, sd, sa = span(self._qadr), span(self._dadr), span(self._act)
        self._gather = sq is None or sd is None or sa is None
        if self._gather:
            self._io: dict[str, np.ndarray] = {
                k: np.zeros(nj) for k in ("q", "qd", "bias", "ctrl", "a", "tau")
            }
        else:  # MjData's buffers never move, so these views stay valid
            self._io = {
                "q": d.qpos[sq],
                "qd": d.qvel[sd],
                "bias": d.qfrc_bias[sd],
                "ctrl": d.ctrl[sa],
                "a": self._a_full[sd],
                "tau": self._tau_full[sd],
            }

    def _gather_state(self) -> None:
        d, v = self.data, self._io
        v["q"][:] = d.qpos[self._qadr]
        v["qd"][:] = d.qvel[self._dadr]
        v["bias"][:] = d.qfrc_bias[self._dadr]

    def _update_poses(self) -> None:
        """Body/geom/camera poses of the current qpos (mj_step2 leaves them one substep old).

        Only kinematics: the warm-start accelerations stay as the step left them, so a state saved
        now and restored by :meth:`reset_to` continues bit for bit.
        """
        mj = self._mj
        mj.mj_kinematics(self.model, self.data)
        mj.mj_comPos(self.model, self.data)
        mj.mj_camlight(self.model, self.data)

    def set_gripper(self, arm: str, opening: float) -> None:
        """Gripper command in ``[-1 (open), 1 (closed)]`` (robosuite's convention); needs grippers."""
        names = [f"gripper0_{arm}_gripper_{s}_finger_joint" for s in ("r", "l")]
        ids = [self._mj.mj_name2id(self.model, self._mj.mjtObj.mjOBJ_ACTUATOR, n) for n in names]
        if min(ids) < 0:
            raise SimulationError(
                f"no gripper on the {arm} arm: build the scene with SceneSpec(grippers=True)"
            )
        rng = self.model.actuator_ctrlrange[ids]
        u = float(np.clip(opening, -1.0, 1.0))
        self.data.ctrl[ids] = rng.mean(axis=1) + np.array([1.0, -1.0]) * u * (rng[:, 1] - rng[:, 0]) / 2

    def joint_positions(self) -> np.ndarray:
        return self.data.qpos[self._qadr].copy()

    def observe(self) -> dict[str, np.ndarray]:
        """``q_rad`` (14,), ``qd_rad_s`` (14,), ``eef.right`` / ``eef.left`` (7,) world poses, ``time_s``."""
        self._require_ready()
        d = self.data
        obs = {
            "q_rad": d.qpos[self._qadr].copy(),
            "qd_rad_s": d.qvel[self._dadr].copy(),
            "time_s": np.array([d.time]),
        }
        for arm, b in self._hand_bodies.items():
            obs[f"eef.{arm}"] = np.concatenate([d.xpos[b], _xyzw(d.xquat[b])])
        return obs

    def eef_pose(self, arm: str) -> Pose:
        b = self._hand_bodies[arm]
        return self.data.xpos[b].copy(), _xyzw(self.data.xquat[b])

    def link_poses(self) -> dict[str, Pose]:
        names, pos, quat = self.link_pose_arrays()
        return {n: (pos[i], quat[i]) for i, n in enumerate(names)}

    def link_pose_arrays(self) -> tuple[tuple[str, ...], np.ndarray, np.ndarray]:
        return (self._link_names, *body_pose_arrays(self.data, self._link_ids))

    def base_transform(self) -> Pose:
        """World pose of the ``robot.xml`` frame that pinocchio's kinematics are expressed in.

        ``robot.xml``'s root body ``base`` sits at the origin of that file, so this is the world
        pose of ``robot0_base`` (robosuite's arena offset plus the mount): ``T_world_kin``.
        """
        b = self._base_body
        return self.data.xpos[b].copy(), _xyzw(self.data.xquat[b])

    def render(self, camera: str, width: int = 128, height: int = 128) -> np.ndarray:
        self._require_ready()
        if camera not in self._cameras:
            raise UnknownNameError("camera", camera, self._cameras)
        return self._renderer.render(self.data, camera, width, height)

    def serialize(self) -> dict[str, Any]:
        import mujoco
        import robosuite

        lo, hi = self.joint_limits()
        return {
            "robot": self.name,
            "scene": self.scene.arena,
            "scene_name": self.scene.name or self.scene.arena,
            "grippers": self.scene.grippers,
            "model_xml_sha256": self.compiled.xml_sha256,
            "robosuite_version": robosuite.__version__,
            "mujoco_version": mujoco.__version__,
            "control_freq_hz": self.control_freq_hz,
            "physics_timestep_s": float(self.model.opt.timestep),
            "n_substeps": self.n_substeps,
            "controller": {"type": "computed_torque_ramp", "kp": self.kp, "kd": self.kd},
            "state_layout": "mjSTATE_INTEGRATION",
            "state_size": self.state_size(),
            "joint_limits": {"names": list(self.joint_names), "lower": lo.tolist(), "upper": hi.tolist()},
        }

    def close(self) -> None:
        self._renderer.close()
        self._ready = False

    def _require_ready(self) -> None:
        if not self._ready:
            raise SimulationError(
                "BaxterAdapter: call reset() or reset_to(state) before stepping or observing"
            )
