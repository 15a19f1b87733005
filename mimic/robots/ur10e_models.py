"""The UR10e, the mop and the mopping scene as robosuite models, and the assembled scene MJCF.

robosuite's way: :class:`UR10e` is a ``ManipulatorModel`` (robosuite's metaclass registers it in
``REGISTERED_ROBOTS``, so ``robosuite.models.robots.create_robot("UR10e")`` works),
:class:`MopGripper` a ``GripperModel`` (registered in robosuite's ``GRIPPER_MAPPING`` by
:func:`register_with_robosuite`, so ``gripper_factory("MopGripper")`` works) and :class:`MopArena`
an ``Arena``. :func:`scene_xml` composes them exactly as robosuite composes a task
(``MujocoWorldBase`` + arena + robot with its gripper mounted on the flange) and returns the one
MJCF that both MuJoCo (:mod:`mimic.robots.ur10e_mop`) and pinocchio
(:func:`scene_mjcf_path`) load: one kinematic source of truth.

Source files: ``robots/ur10e/robot.xml``, ``robots/mop/mop.xml``, ``robots/scene/mop_arena.xml``
(the pedestal) in ``robots/scene/mop_room.xml`` (the room shared with the human footage).
Names in the assembled scene carry robosuite's prefixes: ``robot0_`` (arm), ``gripper0_`` (mop).
"""

from __future__ import annotations

import hashlib
import tempfile
from functools import lru_cache
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from mimic.errors import SimulationError
from mimic.resources import resource_path
from mimic.robots.ur10e_room import room_parts
from mimic.robots.ur10e_scene import BOX_NEAR_X_M, HOME_Q_RAD

UR10E_XML = resource_path("robots/ur10e/robot.xml")
MOP_XML = resource_path("robots/mop/mop.xml")
ARENA_XML = resource_path("robots/scene/mop_arena.xml")
ROBOTS_DIR = UR10E_XML.parents[1]

PEDESTAL_HEIGHT_M = 0.80  # top of the stand in robots/scene/mop_arena.xml
# The base is yawed by pi on the stand, so that reaching the box (world +x) needs a shoulder-pan
# angle near 0 and the whole box stays inside the +-pi joint limits the IK baseline uses.
BASE_YAW_RAD = np.pi
ROBOT_PREFIX = "robot0_"
GRIPPER_PREFIX = "gripper0_"
# Control/physics timing: 30 Hz control (the video frame rate), 20 physics substeps of 1/600 s.
PHYSICS_TIMESTEP_S = 1.0 / 600.0


def _robosuite() -> Any:
    """Import robosuite quietly (it logs warnings about optional packages on import)."""
    import logging

    logging.getLogger("robosuite_logs").setLevel(logging.ERROR)
    import robosuite

    robosuite.macros.IMAGE_CONVENTION = "opencv"
    return robosuite


def _robot_class() -> type:
    """robosuite's ``ManipulatorModel`` of the UR10e (defined on first use)."""
    from robosuite.models.robots.manipulators.manipulator_model import ManipulatorModel

    class UR10e(ManipulatorModel):
        """Universal Robots UR10e (DH kinematics, UR's link masses), low-poly geometry."""

        arms: ClassVar[list[str]] = ["right"]  # robosuite reads this class attribute

        def __init__(self, idn: int | str = 0) -> None:
            super().__init__(str(UR10E_XML), idn=idn)

        @property
        def default_base(self) -> str:
            return "NullMount"

        @property
        def default_gripper(self) -> dict[str, str]:
            return {"right": "MopGripper"}

        @property
        def default_controller_config(self) -> dict[str, str]:
            return {"right": "default_ur5e"}

        @property
        def init_qpos(self) -> np.ndarray:

            return HOME_Q_RAD.copy()

        @property
        def base_xpos_offset(self) -> dict[str, Any]:
            return {
                "bins": (-0.5, -0.1, 0),
                "empty": (-0.6, 0, 0),
                "table": lambda length: (-0.16 - length / 2, 0, 0),
            }

        @property
        def top_offset(self) -> np.ndarray:
            return np.array((0, 0, 1.0))

        @property
        def _horizontal_radius(self) -> float:
            return 0.5

        @property
        def arm_type(self) -> str:
            return "single"

    return UR10e


def _gripper_class() -> type:
    """robosuite's ``GripperModel`` of the passive mop (defined on first use)."""
    from robosuite.models.grippers.gripper_model import GripperModel

    class MopGripper(GripperModel):
        """A floor mop: handle fixed to the flange, head on a passive damped 2-DoF joint (no actuators)."""

        def __init__(self, idn: int | str = 0) -> None:
            super().__init__(str(MOP_XML), idn=idn)

        def format_action(self, action: np.ndarray) -> np.ndarray:
            return np.zeros(0)  # passive: nothing to actuate

        @property
        def init_qpos(self) -> np.ndarray:
            return np.zeros(2)

        @property
        def _important_geoms(self) -> dict[str, list[str]]:
            return {
                "left_finger": [],
                "right_finger": [],
                "left_fingerpad": [],
                "right_fingerpad": [],
                "mop_pad": ["head_pad"],
            }

    return MopGripper


def _arena_class() -> type:
    """robosuite's ``Arena`` of the mopping room (defined on first use)."""
    from robosuite.models.arenas import Arena

    class MopArena(Arena):
        """The robot's pedestal in the shared mopping room (robots/scene/mop_room.xml: floor, the
        yellow 3 ft x 4 ft outline, wall, light, third-person camera), placed with the box's near
        edge at ``BOX_NEAR_X_M``."""

        def __init__(self) -> None:
            super().__init__(str(ARENA_XML))
            room = room_parts(BOX_NEAR_X_M)
            for e in room.assets:
                self.asset.append(e)
            for e in room.bodies:
                self.worldbody.append(e)
            self.floor = self.worldbody.find("./geom[@name='floor']")

    return MopArena


@lru_cache(maxsize=1)
def model_classes() -> dict[str, type]:
    """Define (once) and return the robosuite classes ``UR10e``, ``MopGripper``, ``MopArena``.

    Defined lazily so that importing mimic does not import robosuite (slow, noisy).
    """
    _robosuite()
    return {"UR10e": _robot_class(), "MopGripper": _gripper_class(), "MopArena": _arena_class()}


def register_with_robosuite() -> None:
    """Make ``MopGripper`` known to robosuite's gripper factory (``UR10e`` registers itself)."""
    from robosuite.models.grippers import GRIPPER_MAPPING, register_gripper

    gripper = model_classes()["MopGripper"]
    if GRIPPER_MAPPING.get("MopGripper") is not gripper:
        register_gripper(gripper)


@lru_cache(maxsize=1)
def scene_xml() -> str:
    """The assembled scene MJCF (robosuite composition of arena + UR10e + mop), as a string.

    Physics: timestep 1/600 s, no shadows/multisampling (fast CPU rendering), the robot base on
    the pedestal top at ``(0, 0, PEDESTAL_HEIGHT_M)``.
    """
    _robosuite()
    from robosuite.models import MujocoWorldBase

    register_with_robosuite()
    classes = model_classes()
    world = MujocoWorldBase()
    robot = classes["UR10e"](idn=0)
    robot.add_gripper(classes["MopGripper"](idn=0))
    robot.set_base_xpos(np.array([0.0, 0.0, PEDESTAL_HEIGHT_M]))
    robot.set_base_ori(np.array([0.0, 0.0, BASE_YAW_RAD]))
    world.merge(robot)  # the robot tree first: pinocchio's MJCF parser reads the first body tree
    world.merge(classes["MopArena"]())
    _fast_render_options(world.root)
    return world.get_xml()


def _fast_render_options(root: Any) -> None:
    """Timestep and visual quality (no shadow map, no multisampling) on the composed XML tree."""
    import xml.etree.ElementTree as ET

    root.find("option").set("timestep", f"{PHYSICS_TIMESTEP_S:.10g}")
    visual = root.find("visual")
    if visual is None:
        visual = ET.SubElement(root, "visual")
    ET.SubElement(visual, "quality", {"shadowsize": "0", "offsamples": "0"})
    ET.SubElement(visual, "global", {"offwidth": "640", "offheight": "480"})
    ET.SubElement(visual, "headlight", room_parts(0.0).headlight)  # the shared room's


def scene_hash() -> str:
    """SHA-256 (first 16 hex) of the assembled scene MJCF: replay refuses a different model."""
    return hashlib.sha256(scene_xml().encode()).hexdigest()[:16]


@lru_cache(maxsize=1)
def scene_mjcf_path() -> Path:
    """The assembled scene written to a file (pinocchio parses files), named by its hash."""
    path = Path(tempfile.gettempdir()) / f"mimic-ur10e-mop-{scene_hash()}.xml"
    if not path.is_file():
        tmp = path.with_suffix(f".{np.random.randint(1 << 30)}.tmp")
        tmp.write_text(scene_xml())
        tmp.replace(path)
    return path


def base_pose_world() -> tuple[np.ndarray, np.ndarray]:
    """``(pos_m, quat_wxyz)`` of the robot's root body ``robot0_base`` in the world."""
    import xml.etree.ElementTree as ET

    body = ET.fromstring(scene_xml()).find(".//body[@name='robot0_base']")
    if body is None:
        raise SimulationError("the assembled UR10e scene has no body 'robot0_base'")
    pos = np.array([float(v) for v in (body.get("pos") or "0 0 0").split()])
    quat = np.array([float(v) for v in (body.get("quat") or "1 0 0 0").split()])
    return pos, quat / np.linalg.norm(quat)
