"""The mopping room shared by the robot scene and the human footage (``robots/scene/mop_room.xml``).

One MJCF file describes the lab floor, the yellow box, the wall, the light and the third-person
camera, in the box frame (origin at the middle of the near tape edge, x = u into the box, y = v to
the left). :func:`room_parts` returns its elements placed at a given x offset: the robot scene puts
the room at ``BOX_NEAR_X_M`` in its world frame (:class:`~mimic.robots.ur10e_models` ``MopArena``),
the human footage at 0 (:func:`mimic.sources.mop_human.scene_xml`). Neither renderer has a copy of
the room's numbers, so the two cannot drift apart.
"""

from __future__ import annotations

import copy
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from mimic.errors import ConfigError
from mimic.resources import resource_path

ROOM_XML = resource_path("robots/scene/mop_room.xml")


@dataclass(frozen=True)
class RoomParts:
    """The room's MJCF elements (fresh copies, safe to append to another tree)."""

    assets: list[ET.Element]  # textures and materials
    bodies: list[ET.Element]  # worldbody children: floor, tape, wall, light, third_person camera
    headlight: dict[str, str]  # attributes of <visual><headlight>

    def xml(self) -> tuple[str, str]:
        """``(asset children, worldbody children)`` as MJCF text, for a scene written as a string."""
        return (
            "\n".join(ET.tostring(e, encoding="unicode") for e in self.assets),
            "\n".join(ET.tostring(e, encoding="unicode") for e in self.bodies),
        )


@lru_cache(maxsize=1)
def _room_tree(path: Path = ROOM_XML) -> ET.Element:
    try:
        return ET.parse(path).getroot()
    except (OSError, ET.ParseError) as e:
        raise ConfigError(f"{path}: cannot read the mopping room MJCF: {e}") from e


def room_parts(origin_x_m: float) -> RoomParts:
    """The room's elements with the box frame's origin at ``(origin_x_m, 0, 0)`` of the caller's world."""
    root = _room_tree()
    bodies = [copy.deepcopy(e) for e in _children(root, "worldbody")]
    for e in bodies:
        x, y, z = (float(v) for v in (e.get("pos") or "0 0 0").split())
        e.set("pos", f"{x + origin_x_m:.6g} {y:.6g} {z:.6g}")
    headlight = root.find("visual/headlight")
    return RoomParts(
        assets=[copy.deepcopy(e) for e in _children(root, "asset")],
        bodies=bodies,
        headlight=dict(headlight.attrib) if headlight is not None else {},
    )


def _children(root: ET.Element, tag: str) -> list[ET.Element]:
    section = root.find(tag)
    if section is None:
        raise ConfigError(f"{ROOM_XML}: the mopping room MJCF has no <{tag}>")
    return list(section)
