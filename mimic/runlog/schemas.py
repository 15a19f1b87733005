"""JSON schemas of the run log's MCAP channels, and the message builders that follow them.

Where a Foxglove schema fits, the channel uses it under its Foxglove name (so Foxglove Studio and
other MCAP tools show the data natively): ``foxglove.CompressedImage`` for cameras,
``foxglove.FrameTransforms`` for link poses, ``foxglove.SceneUpdate`` for points and line strips,
``foxglove.Log`` for text. The schemas are written here field for field after the published
Foxglove message definitions (https://docs.foxglove.dev/docs/visualization/message-schemas).
Scalars and joint states have no Foxglove equivalent and use the ``mimic.*`` schemas below.

Times in Foxglove messages are ``{"sec": int, "nsec": int}`` wall-clock (UNIX epoch) times; every
mimic message also carries the run's ``frame`` and ``sim_time`` (s) where they are set.
"""

from __future__ import annotations

import base64
from collections.abc import Sequence
from typing import Any

import numpy as np

_TIME = {
    "type": "object",
    "title": "time",
    "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999},
    },
}
_NUM = {"type": "number"}
_VEC3 = {"title": "foxglove.Vector3", "type": "object", "properties": {k: _NUM for k in "xyz"}}
_QUAT = {"title": "foxglove.Quaternion", "type": "object", "properties": {k: _NUM for k in "xyzw"}}
_POSE = {"title": "foxglove.Pose", "type": "object", "properties": {"position": _VEC3, "orientation": _QUAT}}
_COLOR = {"title": "foxglove.Color", "type": "object", "properties": {k: _NUM for k in "rgba"}}
_POINT3 = {"title": "foxglove.Point3", "type": "object", "properties": {k: _NUM for k in "xyz"}}
_STEP = {
    "frame": {"type": ["integer", "null"], "description": "run-log frame index"},
    "sim_time": {"type": ["number", "null"], "description": "simulated time, s"},
}


def _obj(title: str, description: str, properties: dict[str, Any]) -> dict[str, Any]:
    return {"title": title, "description": description, "type": "object", "properties": properties}


COMPRESSED_IMAGE = _obj(
    "foxglove.CompressedImage",
    "A compressed image",
    {
        "timestamp": _TIME,
        "frame_id": {"type": "string"},
        "data": {"type": "string", "contentEncoding": "base64"},
        "format": {"type": "string", "description": "jpeg, png, ..."},
    },
)

FRAME_TRANSFORMS = _obj(
    "foxglove.FrameTransforms",
    "An array of FrameTransform messages",
    {
        "transforms": {
            "type": "array",
            "items": _obj(
                "foxglove.FrameTransform",
                "A transform between two reference frames in 3D space",
                {
                    "timestamp": _TIME,
                    "parent_frame_id": {"type": "string"},
                    "child_frame_id": {"type": "string"},
                    "translation": _VEC3,
                    "rotation": _QUAT,
                },
            ),
        }
    },
)

_SPHERE = _obj("foxglove.SpherePrimitive", "A sphere", {"pose": _POSE, "size": _VEC3, "color": _COLOR})
_LINE = _obj(
    "foxglove.LinePrimitive",
    "A line (type 0 = LINE_STRIP)",
    {
        "type": {"type": "integer", "description": "0 LINE_STRIP, 1 LINE_LOOP, 2 LINE_LIST"},
        "pose": _POSE,
        "thickness": _NUM,
        "scale_invariant": {"type": "boolean"},
        "points": {"type": "array", "items": _POINT3},
        "color": _COLOR,
        "colors": {"type": "array", "items": _COLOR},
        "indices": {"type": "array", "items": {"type": "integer"}},
    },
)
_ENTITY = _obj(
    "foxglove.SceneEntity",
    "A visual element in a 3D scene",
    {
        "timestamp": _TIME,
        "frame_id": {"type": "string"},
        "id": {"type": "string"},
        "lifetime": {"type": "object", "title": "duration", "properties": _TIME["properties"]},
        "frame_locked": {"type": "boolean"},
        "spheres": {"type": "array", "items": _SPHERE},
        "lines": {"type": "array", "items": _LINE},
    },
)
SCENE_UPDATE = _obj(
    "foxglove.SceneUpdate",
    "An update to the entities displayed in a 3D scene",
    {
        "deletions": {"type": "array", "items": {"type": "object"}},
        "entities": {"type": "array", "items": _ENTITY},
    },
)

LOG = _obj(
    "foxglove.Log",
    "A log message",
    {
        "timestamp": _TIME,
        "level": {
            "type": "integer",
            "description": "0 UNKNOWN, 1 DEBUG, 2 INFO, 3 WARNING, 4 ERROR, 5 FATAL",
        },
        "message": {"type": "string"},
        "name": {"type": "string"},
        "file": {"type": "string"},
        "line": {"type": "integer", "minimum": 0},
    },
)

SCALARS = _obj(
    "mimic.Scalars",
    "Named scalar values at one step (a float logged alone is stored under the name 'value')",
    {"timestamp": _TIME, **_STEP, "values": {"type": "object", "additionalProperties": _NUM}},
)

JOINT_STATE = _obj(
    "mimic.JointState",
    "Joint positions, commanded and achieved (rad or m), laid out like sensor_msgs/JointState",
    {
        "timestamp": _TIME,
        **_STEP,
        "name": {"type": "array", "items": {"type": "string"}},
        "commanded": {"type": ["array", "null"], "items": _NUM},
        "achieved": {"type": ["array", "null"], "items": _NUM},
    },
)

LEVELS = {"TRACE": 1, "DEBUG": 1, "INFO": 2, "WARN": 3, "WARNING": 3, "ERROR": 4, "CRITICAL": 5, "FATAL": 5}


def stamp(ns: int) -> dict[str, int]:
    """A Foxglove time ``{"sec", "nsec"}`` from nanoseconds since the UNIX epoch."""
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def compressed_image(ns: int, frame_id: str, data: bytes, fmt: str = "jpeg") -> dict[str, Any]:
    """A ``foxglove.CompressedImage`` message; ``data`` is base64-encoded as JSON requires."""
    return {
        "timestamp": stamp(ns),
        "frame_id": frame_id,
        "data": base64.b64encode(data).decode(),
        "format": fmt,
    }


class FrameTransformsMessage:
    """``foxglove.FrameTransforms`` messages for one parent and a fixed set of child frames.

    The message dicts are built once and their numbers overwritten per call (a 25-link robot at
    100 Hz would otherwise spend most of its logging time building dicts); :meth:`__call__`
    returns the same dict each time, so serialise it before the next call.
    """

    def __init__(self, parent: str, names: Sequence[str]) -> None:
        self._t = {"sec": 0, "nsec": 0}
        self._items = [
            {
                "timestamp": self._t,
                "parent_frame_id": parent,
                "child_frame_id": f"{parent}/{name}",
                "translation": {"x": 0.0, "y": 0.0, "z": 0.0},
                "rotation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
            }
            for name in names
        ]
        self._msg = {"transforms": self._items}

    def __call__(self, ns: int, pos: np.ndarray, quat: np.ndarray) -> dict[str, Any]:
        """The message with frame ``i`` at ``pos[i]`` m (n, 3), orientation ``quat[i]`` xyzw (n, 4)."""
        self._t["sec"], self._t["nsec"] = divmod(ns, 1_000_000_000)
        for item, p, q in zip(self._items, pos.tolist(), quat.tolist(), strict=True):
            tr, rot = item["translation"], item["rotation"]
            tr["x"], tr["y"], tr["z"] = p
            rot["x"], rot["y"], rot["z"], rot["w"] = q
        return self._msg


def _rgba(color: Sequence[float] | None) -> dict[str, float]:
    """A Foxglove colour from RGB(A) in 0..1 or 0..255."""
    c = [0.2, 0.6, 1.0, 1.0] if color is None else [float(x) for x in color]
    if max(c) > 1.0:
        c = [x / 255.0 for x in c]
    if len(c) == 3:
        c.append(1.0)
    return {"r": c[0], "g": c[1], "b": c[2], "a": c[3]}


_IDENTITY = {
    "position": {"x": 0.0, "y": 0.0, "z": 0.0},
    "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
}


def _entity(ns: int, frame_id: str, entity_id: str, **prims: list) -> dict[str, Any]:
    return {
        "timestamp": stamp(ns),
        "frame_id": frame_id,
        "id": entity_id,
        "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": False,
        **prims,
    }


def scene_points(ns: int, frame_id: str, entity_id: str, xyz: np.ndarray, colors, radii) -> dict[str, Any]:
    """A ``foxglove.SceneUpdate`` drawing ``xyz`` (N, 3) m as spheres of diameter ``2 * radii``."""
    n = len(xyz)
    cols = (
        np.broadcast_to(np.asarray(colors, dtype=float), (n, np.shape(colors)[-1]))
        if colors is not None
        else None
    )
    rad = np.broadcast_to(np.asarray(0.01 if radii is None else radii, dtype=float), (n,))
    spheres = []
    for i in range(n):
        d = 2.0 * float(rad[i])
        pose = {
            "position": dict(zip("xyz", map(float, xyz[i]), strict=True)),
            "orientation": _IDENTITY["orientation"],
        }
        spheres.append(
            {
                "pose": pose,
                "size": {"x": d, "y": d, "z": d},
                "color": _rgba(None if cols is None else cols[i]),
            }
        )
    return {"deletions": [], "entities": [_entity(ns, frame_id, entity_id, spheres=spheres)]}


def scene_line_strip(
    ns: int, frame_id: str, entity_id: str, xyz: np.ndarray, color, width: float
) -> dict[str, Any]:
    """A ``foxglove.SceneUpdate`` drawing ``xyz`` (N, 3) m as one LINE_STRIP of ``width`` m."""
    line = {
        "type": 0,
        "pose": _IDENTITY,
        "thickness": float(width),
        "scale_invariant": False,
        "points": [dict(zip("xyz", map(float, p), strict=True)) for p in xyz],
        "color": _rgba(color),
        "colors": [],
        "indices": [],
    }
    return {"deletions": [], "entities": [_entity(ns, frame_id, entity_id, lines=[line])]}


def log_message(ns: int, name: str, message: str, level: str) -> dict[str, Any]:
    """A ``foxglove.Log`` message."""
    return {
        "timestamp": stamp(ns),
        "level": LEVELS.get(level.upper(), 0),
        "message": message,
        "name": name,
        "file": "",
        "line": 0,
    }
