"""Compose Baxter scenes with robosuite's model API and compile them to a ``mujoco.MjModel``.

The scene is robosuite's own composition (``robosuite.models.robots.Baxter`` on its default
``RethinkMinimalMount``, an arena, optional ``RethinkGripper`` hands, objects, cameras) so that the
simulated robot is exactly the MJCF robosuite simulates; mimic then drives MuJoCo directly.

Extension hook (used by the chapter-2 pick-and-place scene): pass a :class:`SceneSpec` to
:class:`mimic.robots.baxter.BaxterAdapter`::

    from robosuite.models.objects import BoxObject
    spec = SceneSpec(arena="table", grippers=True,
                     objects=(lambda: BoxObject("box", size=(0.02, 0.02, 0.02)),),
                     object_poses={"box_main": ((0.0, 0.0, 0.83), (1, 0, 0, 0))},
                     on_reset=my_randomiser)
    adapter = BaxterAdapter(scene=spec)

``objects`` are *factories* (robosuite ``MujocoObject`` instances carry XML state, so each compile
needs fresh ones); ``customize(task)`` may edit the composed ``ManipulationTask`` MJCF before it is
compiled (add sites, lights, geoms); ``on_reset(model, data, rng)`` randomises the scene after the
robot is put in its home posture (before ``mj_forward``).
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mimic.errors import ConfigError

ARENAS = ("empty", "table")
ROBOT_PREFIX = "robot0_"  # robosuite's naming prefix of robot 0


@dataclass(frozen=True)
class CameraSpec:
    """A fixed camera added to the arena (world frame)."""

    name: str  # camera name (must not clash with robosuite's)
    pos_m: tuple[float, float, float]  # position in the world (m)
    quat_wxyz: tuple[float, float, float, float]  # orientation (MuJoCo order w x y z)
    fovy_deg: float = 45.0  # vertical field of view


@dataclass(frozen=True)
class SceneSpec:
    """What goes into the Baxter world besides the robot."""

    arena: str = "empty"  # "empty" (floor) or "table" (robosuite TableArena)
    name: str = ""  # a named task scene (e.g. "pick-place") that replay can rebuild; "" = the arena
    table_full_size: tuple[float, float, float] = (0.8, 0.8, 0.05)  # table L W H (m), arena "table"
    table_offset: tuple[float, float, float] = (0.0, 0.0, 0.8)  # table top centre (m), arena "table"
    grippers: bool = False  # mount robosuite's RethinkGripper on both hands
    objects: tuple[Callable[[], Any], ...] = ()  # factories of robosuite MujocoObjects
    object_poses: dict[str, tuple[Sequence[float], Sequence[float]]] = field(default_factory=dict)
    # ^ free-joint name -> (pos_m, quat_wxyz) set at reset (before on_reset)
    cameras: tuple[CameraSpec, ...] = ()  # extra fixed cameras
    customize: Callable[[Any], None] | None = None  # edit the ManipulationTask before compiling
    on_reset: Callable[[Any, Any, np.random.Generator], None] | None = None  # (model, data, rng)

    def __post_init__(self) -> None:
        if self.arena not in ARENAS:
            raise ConfigError(f"scene arena {self.arena!r} is unknown; known: {', '.join(ARENAS)}")


@dataclass(frozen=True)
class CompiledScene:
    """A compiled Baxter world."""

    xml: str  # the composed MJCF (absolute asset paths, as robosuite writes it)
    xml_sha256: str  # hash of portable_xml(xml) (stored with datasets; replay refuses a mismatch)
    model: Any  # mujoco.MjModel
    base_offset_m: tuple[float, float, float]  # where robosuite puts the robot base for this arena


def _arena(spec: SceneSpec) -> Any:
    from robosuite.models.arenas import EmptyArena, TableArena

    if spec.arena == "table":
        return TableArena(table_full_size=spec.table_full_size, table_offset=spec.table_offset)
    return EmptyArena()


def _robot(spec: SceneSpec, base_offset_m: np.ndarray) -> Any:
    from robosuite.models.bases import robot_base_factory
    from robosuite.models.grippers import gripper_factory
    from robosuite.models.robots import Baxter

    robot = Baxter()
    robot.add_base(base=robot_base_factory(robot.default_base, idn=0))
    robot.update_joints()
    robot.update_actuators()
    for arm in robot.arms:
        name = robot.default_gripper[arm] if spec.grippers else None
        robot.add_gripper(gripper_factory(name, idn=f"0_{arm}"), robot.eef_name[arm])
    robot.set_base_xpos(base_offset_m)
    return robot


def base_offset(spec: SceneSpec) -> np.ndarray:
    """robosuite's ``Baxter.base_xpos_offset`` for the arena (m, world frame)."""
    from robosuite.models.robots import Baxter

    offsets = Baxter().base_xpos_offset
    if spec.arena == "table":
        return np.asarray(offsets["table"](spec.table_full_size[0]), dtype=float)
    return np.asarray(offsets["empty"], dtype=float)


def portable_xml(xml: str) -> str:
    """``xml`` with robosuite's install folder replaced by ``<robosuite>``.

    robosuite writes absolute asset paths into the composed MJCF; the model hash stored with a
    dataset must not depend on where the virtual environment lives.
    """
    import robosuite

    return xml.replace(str(Path(robosuite.__file__).resolve().parent), "<robosuite>")


def compile_scene(spec: SceneSpec) -> CompiledScene:
    """Compose robot + arena + objects + cameras with robosuite and compile with MuJoCo."""
    import mujoco
    from robosuite.models.tasks import ManipulationTask

    offset = base_offset(spec)
    arena = _arena(spec)
    arena.set_origin([0, 0, 0])
    for cam in spec.cameras:
        arena.set_camera(
            cam.name, list(cam.pos_m), list(cam.quat_wxyz), camera_attribs={"fovy": str(cam.fovy_deg)}
        )
    objects = [make() for make in spec.objects]
    task = ManipulationTask(mujoco_arena=arena, mujoco_robots=[_robot(spec, offset)], mujoco_objects=objects)
    if spec.customize is not None:
        spec.customize(task)
    xml = task.get_xml()
    try:
        model = mujoco.MjModel.from_xml_string(xml)
    except ValueError as e:  # a customize() hook or object that produced invalid MJCF
        raise ConfigError(f"the composed Baxter scene does not compile: {e}") from e
    digest = hashlib.sha256(portable_xml(xml).encode()).hexdigest()
    return CompiledScene(xml, digest, model, (float(offset[0]), float(offset[1]), float(offset[2])))


BAXTER_RED = (0.55, 0.06, 0.06, 1.0)  # RGBA of the arm links in the fast renderer
DARK_GREY = (0.18, 0.18, 0.18, 1.0)  # torso, head, pedestal


def set_render_appearance(model: Any, quality: str) -> None:
    """Rendering-only edits of the compiled model (physics and the XML hash are unchanged).

    Both qualities hide robosuite's translucent end-effector target markers (``*_eef_target``
    bodies). ``fast`` (collision geometry only) also colours the robot's collision geoms like
    Baxter (red arms, dark torso/head/pedestal instead of MuJoCo's default green) and moves the
    arena's primitive visual geoms (floor plane, walls, table top and legs: a handful of faces)
    into geom group 2, so images show the floor and the table without robosuite's visual meshes.
    """
    import mujoco

    for g in range(model.ngeom):
        body = model.body(int(model.geom_bodyid[g])).name
        group, gtype = int(model.geom_group[g]), int(model.geom_type[g])
        if body.endswith("_eef_target"):
            model.geom_rgba[g, 3] = 0.0  # alpha 0: MuJoCo skips the geom
        elif quality != "fast":
            continue
        elif body.startswith(ROBOT_PREFIX) and group == 0:
            arm_link = any(s in body for s in ("_shoulder", "_elbow", "_forearm", "_wrist"))
            model.geom_rgba[g] = BAXTER_RED if arm_link else DARK_GREY
        elif body.startswith("fixed_mount") and group == 0:
            model.geom_rgba[g] = DARK_GREY
        elif (
            group == 1
            and gtype != mujoco.mjtGeom.mjGEOM_MESH
            and not body.startswith((ROBOT_PREFIX, "fixed_mount", "gripper"))
        ):
            model.geom_group[g] = 2
