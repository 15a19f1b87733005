"""The robot adapter: the one small interface through which mimic reaches every simulated robot.

Contract (after robomimic's ``EnvBase``):

* joint vectors are ``q_rad`` in :attr:`RobotAdapter.joint_names` order (radians; metres for
  prismatic joints); poses are ``(pos_m (3,), quat_xyzw (4,))`` in the world frame;
* :meth:`get_state` returns the full simulator state as one flat float64 vector
  (``[time, qpos, qvel, act]`` as MuJoCo's ``mjSTATE_PHYSICS``-style layout the adapter documents);
  :meth:`reset_to` restores it exactly, so a replay can start from a recorded initial state;
* :meth:`set_joint_positions` is the kinematic path (write qpos, ``mj_forward``; no dynamics);
  :meth:`apply_joint_targets` is one control step (``1 / control_freq_hz`` seconds of physics with
  joint-position control toward the targets);
* :meth:`serialize` returns the metadata stored with a dataset so replay can refuse a mismatch
  (robot name, model XML hash, robosuite/mujoco versions, control rate); the adapter class's
  ``from_serialized(meta)`` builds the adapter that metadata describes (scene, control rate), the
  way replay and the gymnasium environments make one;
* :attr:`end_effectors` names the poses :meth:`eef_pose` answers and :meth:`observe` reports as
  ``eef.<name>``; a dataset stores them as ``observation.eef.<name>``, which replay compares;
* calling :meth:`observe`, :meth:`render` or a step before :meth:`reset` raises
  :class:`~mimic.errors.SimulationError`; unstable physics (NaN state) raises it too.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

Pose = tuple[np.ndarray, np.ndarray]


class RobotAdapter(Protocol):
    name: str  # registry name, e.g. "baxter"
    joint_names: tuple[str, ...]  # controlled joints, order of every q vector
    end_effectors: tuple[str, ...]  # names of eef_pose / observe()["eef.<name>"], e.g. ("right", "left")
    control_freq_hz: float  # rate of apply_joint_targets
    model: Any  # the compiled mujoco.MjModel (the viewer logs its collision geometry)

    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """``(lower_rad, upper_rad)`` of the controlled joints."""
        ...

    def reset(self, seed: int | None = None) -> dict[str, np.ndarray]:
        """Reset to the home posture (seeded scene randomisation, if any); return :meth:`observe`."""
        ...

    def reset_to(self, state: np.ndarray) -> dict[str, np.ndarray]:
        """Restore a state from :meth:`get_state`; return :meth:`observe`."""
        ...

    def get_state(self) -> np.ndarray:
        """The full simulator state, flat float64."""
        ...

    def state_size(self) -> int:
        """Length of :meth:`get_state` (what :meth:`reset_to` accepts)."""
        ...

    def set_joint_positions(self, q_rad: np.ndarray) -> None:
        """Kinematic update: set the joints and recompute poses (no physics)."""
        ...

    def apply_joint_targets(self, q_target_rad: np.ndarray) -> dict[str, np.ndarray]:
        """One control step toward the targets; return :meth:`observe`."""
        ...

    def observe(self) -> dict[str, np.ndarray]:
        """At least ``q_rad``, ``qd_rad_s`` and one ``eef.<name>`` pose (7,) per end effector."""
        ...

    def eef_pose(self, name: str) -> Pose:
        """World pose of end effector ``name`` (one of :attr:`end_effectors`) now."""
        ...

    def link_poses(self) -> dict[str, Pose]:
        """World pose of every link body (for the viewer)."""
        ...

    def link_pose_arrays(self) -> tuple[tuple[str, ...], np.ndarray, np.ndarray]:
        """The same poses as :meth:`link_poses` in array form, for per-step logging:
        ``(names, positions (n, 3) m, quaternions (n, 4) xyzw)``, fresh arrays."""
        ...

    def render(self, camera: str, width: int = 128, height: int = 128) -> np.ndarray:
        """An RGB image ``(height, width, 3)`` uint8 from the named camera (OpenCV convention)."""
        ...

    def cameras(self) -> list[str]:
        """Names accepted by :meth:`render`."""
        ...

    def serialize(self) -> dict[str, Any]:
        """Metadata stored with a dataset (JSON-serialisable)."""
        ...

    def close(self) -> None: ...


WXYZ_TO_XYZW = np.array([1, 2, 3, 0])  # MuJoCo's quaternion layout -> the adapters' (xyzw)


def body_pose_arrays(data: Any, ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World positions (n, 3) m and xyzw quaternions (n, 4) of the MuJoCo bodies ``ids`` (fresh arrays)."""
    return data.xpos.take(ids, axis=0), data.xquat.take(ids, axis=0).take(WXYZ_TO_XYZW, axis=1)


def instability_count(mj: Any, data: Any) -> int:
    """How often MuJoCo has flagged a bad position, velocity or acceleration in ``data``.

    MuJoCo answers such a state by resetting ``data`` to the model's ``qpos0`` (with a warning),
    so the state is finite again afterwards; an adapter compares this count before and after a
    step and raises :class:`~mimic.errors.SimulationError` when it grew.
    """
    w = mj.mjtWarning
    return int(sum(data.warning[k].number for k in (w.mjWARN_BADQPOS, w.mjWARN_BADQVEL, w.mjWARN_BADQACC)))
