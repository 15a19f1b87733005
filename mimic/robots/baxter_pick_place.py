"""The chapter-2 pick-and-place scene: Baxter with grippers, a table, a white box at A, a target B.

Built on the Baxter adapter's scene hook (:class:`mimic.robots.baxter_scene.SceneSpec`): robosuite's
``TableArena`` (1.2 m wide so both A and B lie in the right arm's workspace), ``RethinkGripper`` hands,
a 4 cm white ``BoxObject`` (density 300 kg/m³ ≈ 19 g, like the light box of Figure 6) and a front
camera for the teleoperator's view. Each trial draws A and B (seeded): A on the right half of the
table, B 0.2–0.4 m further left, both in front of the robot (world frame, metres).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mimic.errors import UnknownNameError
from mimic.robots.baxter_scene import ARENAS, CameraSpec, SceneSpec

BOX_HALF_M = 0.02
TABLE_TOP_Z_M = 0.9  # table top (m): see the module docstring for why 0.90
TABLE_FULL_SIZE_M = (0.8, 1.2, 0.05)  # table length (x), width (y), thickness; centred on the world origin
BOX_JOINT = "box_joint0"
VIEW_CAMERA = "teleop_view"
VIEW_POS_M = (1.0, -0.3, 1.5)  # in front of the robot, above the table (the operator's VR viewpoint)
VIEW_TARGET_M = (-0.1, -0.35, 0.95)
SCENE_NAME = "pick-place"
# Where Baxter's kinematic base (``robot0_base``, pinocchio's frame) sits in this scene's world (m, no
# rotation): robosuite's table-arena offset for the 0.8 m table plus Baxter's mount; and the grip site's
# distance beyond the hand frame along its z axis (RethinkGripper). Both checked against the compiled
# scene by tests/teleop/test_pick_place_range.py.
BASE_IN_WORLD_M = (-0.66, 0.0, 0.924)
GRIP_BELOW_HAND_M = 0.109


@dataclass(frozen=True)
class PickPlaceLayout:
    """Where the box starts (A) and where it must go (B), world frame."""

    A_m: np.ndarray  # (3,) box centre at the start
    B_m: np.ndarray  # (3,) box centre at the goal


def sample_layout(rng: np.random.Generator) -> PickPlaceLayout:
    z = TABLE_TOP_Z_M + BOX_HALF_M
    A = np.array([rng.uniform(-0.15, -0.05), rng.uniform(-0.52, -0.46), z])
    B = np.array([rng.uniform(-0.15, -0.05), A[1] + rng.uniform(0.20, 0.26), z])
    return PickPlaceLayout(A, B)


def pick_place_scene(layout: PickPlaceLayout) -> SceneSpec:
    """The :class:`SceneSpec` of one trial (box at A)."""
    from robosuite.models.objects import BoxObject

    def box() -> object:
        return BoxObject(
            "box",
            size=(BOX_HALF_M,) * 3,
            rgba=(0.95, 0.95, 0.95, 1.0),
            density=300.0,
            friction=(1.5, 0.005, 0.0001),
        )

    return SceneSpec(
        arena="table",
        name=SCENE_NAME,
        table_full_size=TABLE_FULL_SIZE_M,
        table_offset=(0.0, 0.0, TABLE_TOP_Z_M),
        grippers=True,
        objects=(box,),
        object_poses={BOX_JOINT: (tuple(layout.A_m), (1.0, 0.0, 0.0, 0.0))},
        cameras=(CameraSpec(VIEW_CAMERA, VIEW_POS_M, look_at_wxyz(VIEW_POS_M, VIEW_TARGET_M), 55.0),),
    )


def named_scene(name: str) -> SceneSpec:
    """The scene a dataset's ``scene_name`` names: an arena (``"empty"``, ``"table"``) or ``"pick-place"``.

    The pick-and-place model does not depend on the layout (the box is placed at reset and its pose
    is part of the simulator state), so a recorded episode's ``initial_state`` restores its layout.
    """
    if name == SCENE_NAME:
        return pick_place_scene(sample_layout(np.random.default_rng(0)))
    if name not in ARENAS:
        raise UnknownNameError("Baxter scene", name, (*ARENAS, SCENE_NAME))
    return SceneSpec(arena=name)


def look_at_wxyz(
    pos: tuple[float, float, float], target: tuple[float, float, float]
) -> tuple[float, float, float, float]:
    """MuJoCo camera quaternion (w x y z) at ``pos`` looking at ``target`` (cameras look along −z, y up)."""
    from scipy.spatial.transform import Rotation

    z = np.asarray(pos, float) - np.asarray(target, float)
    z /= np.linalg.norm(z)
    x = np.cross([0.0, 0.0, 1.0], z)
    x /= np.linalg.norm(x)
    q = Rotation.from_matrix(np.stack([x, np.cross(z, x), z], axis=1)).as_quat()
    return (float(q[3]), float(q[0]), float(q[1]), float(q[2]))


def box_position(adapter: object) -> np.ndarray:
    """World position of the box centre (3,)."""
    import mujoco

    m, d = adapter.model, adapter.data  # type: ignore[attr-defined]
    j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, BOX_JOINT)
    adr = m.jnt_qposadr[j]
    return d.qpos[adr : adr + 3].copy()


def grip_site(adapter: object, arm: str = "right") -> tuple[np.ndarray, np.ndarray]:
    """World position (3,) and rotation matrix (3, 3) of the gripper's grip site (between the fingertips)."""
    import mujoco

    m, d = adapter.model, adapter.data  # type: ignore[attr-defined]
    s = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"gripper0_{arm}_grip_site")
    return d.site_xpos[s].copy(), d.site_xmat[s].reshape(3, 3).copy()
