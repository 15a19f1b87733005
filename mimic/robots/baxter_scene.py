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

    xml: str  # the composed MJCF
    xml_sha256: str  # hash of ``xml`` (stored with datasets; replay refuses a mismatch)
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
    digest = hashlib.sha256(xml.encode()).hexdigest()
    return CompiledScene(xml, digest, model, (float(offset[0]), float(offset[1]), float(offset[2])))
