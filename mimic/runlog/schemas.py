"""Protobuf messages of the run log's MCAP channels, and the builders that fill them.

Every channel is protobuf-encoded (MCAP ``message_encoding = "protobuf"``, the schema a
``FileDescriptorSet``), so that stock MCAP tools decode it without mimic:

| what | message | rerun's MCAP loader | Foxglove |
|---|---|---|---|
| camera images | ``foxglove.CompressedImage`` | ``EncodedImage`` | Image panel |
| link poses | ``foxglove.FrameTransforms`` | ``Transform3D`` per link | 3D panel (TF tree) |
| points, line strips | ``foxglove.SceneUpdate`` | decoded protobuf fields | 3D panel |
| text | ``foxglove.Log`` | ``TextLog`` | Log panel |
| scalar series | ``mimic.Scalars`` (below) | decoded protobuf fields | Plot panel |
| joint plots | ``mimic.JointState`` (below) | decoded protobuf fields | Plot panel |

The Foxglove schemas come from the ``foxglove-schemas-protobuf`` package. Foxglove has no message
for named scalars or for commanded-vs-achieved joints, so those two are defined here (proto3, built
with ``descriptor_pb2``: no generated code). Times are ``google.protobuf.Timestamp`` wall-clock
(UNIX epoch) times; the two mimic messages also carry the run's ``frame`` and ``sim_time`` (s) as
protobuf wrappers (absent where unset). Doubles carry NaN and ±inf as they are (the JSON channels of earlier
versions wrote ``null``, breaking their own schema).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.Log_pb2 import Log
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory, timestamp_pb2, wrappers_pb2
from google.protobuf.message import Message

_F = descriptor_pb2.FieldDescriptorProto


def _mimic_messages() -> dict[str, type[Message]]:
    """``mimic.Scalars`` and ``mimic.JointState``, built from a hand-written file descriptor."""
    fp = descriptor_pb2.FileDescriptorProto(name="mimic/runlog.proto", package="mimic", syntax="proto3")
    fp.dependency.extend(["google/protobuf/timestamp.proto", "google/protobuf/wrappers.proto"])

    def field(
        msg: Any, name: str, number: int, kind: int, repeated: bool = False, type_name: str = ""
    ) -> None:
        label = _F.LABEL_REPEATED if repeated else _F.LABEL_OPTIONAL
        f = msg.field.add(name=name, number=number, type=kind, label=label)
        if type_name:
            f.type_name = type_name

    scalars = fp.message_type.add(name="Scalars")
    entry = scalars.nested_type.add(name="ValuesEntry")
    entry.options.map_entry = True
    field(entry, "key", 1, _F.TYPE_STRING)
    field(entry, "value", 2, _F.TYPE_DOUBLE)
    joints = fp.message_type.add(name="JointState")
    for msg in (scalars, joints):
        field(msg, "timestamp", 1, _F.TYPE_MESSAGE, type_name=".google.protobuf.Timestamp")
        field(msg, "frame", 2, _F.TYPE_MESSAGE, type_name=".google.protobuf.Int64Value")  # absent: not set
        field(msg, "sim_time", 3, _F.TYPE_MESSAGE, type_name=".google.protobuf.DoubleValue")  # s
    field(scalars, "values", 4, _F.TYPE_MESSAGE, repeated=True, type_name=".mimic.Scalars.ValuesEntry")
    field(joints, "name", 4, _F.TYPE_STRING, repeated=True)
    field(joints, "commanded", 5, _F.TYPE_DOUBLE, repeated=True)  # rad or m; empty: not logged
    field(joints, "achieved", 6, _F.TYPE_DOUBLE, repeated=True)
    pool = descriptor_pool.DescriptorPool()
    for dep in (timestamp_pb2, wrappers_pb2):
        proto = descriptor_pb2.FileDescriptorProto()
        dep.DESCRIPTOR.CopyToProto(proto)
        pool.Add(proto)
    pool.Add(fp)
    return {
        n: message_factory.GetMessageClass(pool.FindMessageTypeByName(f"mimic.{n}"))
        for n in ("Scalars", "JointState")
    }


_MIMIC = _mimic_messages()
Scalars = _MIMIC["Scalars"]
JointState = _MIMIC["JointState"]
LEVELS: dict[str, Log.Level.ValueType] = {
    "TRACE": Log.DEBUG,
    "DEBUG": Log.DEBUG,
    "INFO": Log.INFO,
    "WARN": Log.WARNING,
    "WARNING": Log.WARNING,
    "ERROR": Log.ERROR,
    "CRITICAL": Log.FATAL,
    "FATAL": Log.FATAL,
}


def file_descriptor_set(message: Message | type[Message]) -> bytes:
    """The MCAP schema of a protobuf channel: the message's file and every file it imports."""
    out = descriptor_pb2.FileDescriptorSet()
    seen: set[str] = set()

    def add(fd: Any) -> None:
        if fd.name in seen:
            return
        seen.add(fd.name)
        for dep in fd.dependencies:
            add(dep)
        proto = out.file.add()
        fd.CopyToProto(proto)

    add(message.DESCRIPTOR.file)
    return out.SerializeToString()


def _step(msg: Message, frame: int | None, sim_time: float | None) -> None:
    if frame is not None:
        msg.frame.value = int(frame)
    if sim_time is not None:
        msg.sim_time.value = float(sim_time)


def scalars(ns: int, frame: int | None, sim_time: float | None, values: dict[str, float]) -> Message:
    """A ``mimic.Scalars`` message: named values at one step (a lone float under ``"value"``)."""
    msg = Scalars()
    msg.timestamp.FromNanoseconds(ns)
    _step(msg, frame, sim_time)
    msg.values.update(values)
    return msg


def joint_state(
    ns: int,
    frame: int | None,
    sim_time: float | None,
    names: Sequence[str],
    commanded: Iterable[float] | None,
    achieved: Iterable[float] | None,
) -> Message:
    """A ``mimic.JointState``: joint ``names`` with their ``commanded`` and ``achieved`` positions."""
    msg = JointState()
    msg.timestamp.FromNanoseconds(ns)
    _step(msg, frame, sim_time)
    msg.name.extend(names)
    if commanded is not None:
        msg.commanded.extend(commanded)
    if achieved is not None:
        msg.achieved.extend(achieved)
    return msg


def compressed_image(ns: int, frame_id: str, data: bytes, fmt: str = "jpeg") -> Message:
    """A ``foxglove.CompressedImage`` (``data``: the encoded bytes, ``fmt`` jpeg or png)."""
    msg = CompressedImage(frame_id=frame_id, data=data, format=fmt)
    msg.timestamp.FromNanoseconds(ns)
    return msg


class FrameTransformsMessage:
    """``foxglove.FrameTransforms`` for one parent and a fixed set of child frames.

    The message is built once and its numbers overwritten per call (a 25-link robot at 100 Hz
    would otherwise spend most of its logging time building messages); :meth:`__call__` returns
    the same message each time, so serialise it before the next call.
    """

    def __init__(self, parent: str, names: Sequence[str]) -> None:
        self._msg = FrameTransforms()
        for name in names:
            self._msg.transforms.add(parent_frame_id=parent, child_frame_id=f"{parent}/{name}")

    def __call__(self, ns: int, pos: np.ndarray, quat: np.ndarray) -> Message:
        """The message with frame ``i`` at ``pos[i]`` m (n, 3), orientation ``quat[i]`` xyzw (n, 4)."""
        sec, nsec = divmod(ns, 1_000_000_000)
        for item, p, q in zip(self._msg.transforms, pos.tolist(), quat.tolist(), strict=True):
            stamp = item.timestamp
            stamp.seconds, stamp.nanos = sec, nsec
            tr, rot = item.translation, item.rotation
            tr.x, tr.y, tr.z = p
            rot.x, rot.y, rot.z, rot.w = q
        return self._msg


def _rgba(color: Any, target: Any) -> None:
    """Fill a ``foxglove.Color`` from RGB(A) in 0..1 or 0..255 (default a light blue)."""
    c = [0.2, 0.6, 1.0, 1.0] if color is None else [float(x) for x in color]
    if max(c) > 1.0:
        c = [x / 255.0 for x in c]
    if len(c) == 3:
        c.append(1.0)
    target.r, target.g, target.b, target.a = c


def _entity(ns: int, frame_id: str, entity_id: str) -> tuple[Message, Any]:
    msg = SceneUpdate()
    entity = msg.entities.add(frame_id=frame_id, id=entity_id, frame_locked=False)
    entity.timestamp.FromNanoseconds(ns)
    return msg, entity


def scene_points(ns: int, frame_id: str, entity_id: str, xyz: np.ndarray, colors: Any, radii: Any) -> Message:
    """A ``foxglove.SceneUpdate`` drawing ``xyz`` (N, 3) m as spheres of diameter ``2 * radii``."""
    n = len(xyz)
    cols = (
        np.broadcast_to(np.asarray(colors, dtype=float), (n, np.shape(colors)[-1]))
        if colors is not None
        else None
    )
    rad = np.broadcast_to(np.asarray(0.01 if radii is None else radii, dtype=float), (n,))
    msg, entity = _entity(ns, frame_id, entity_id)
    for i in range(n):
        sphere = entity.spheres.add()
        sphere.pose.position.x, sphere.pose.position.y, sphere.pose.position.z = map(float, xyz[i])
        sphere.pose.orientation.w = 1.0
        d = 2.0 * float(rad[i])
        sphere.size.x = sphere.size.y = sphere.size.z = d
        _rgba(None if cols is None else cols[i], sphere.color)
    return msg


def scene_line_strip(
    ns: int, frame_id: str, entity_id: str, xyz: np.ndarray, color: Any, width: float
) -> Message:
    """A ``foxglove.SceneUpdate`` drawing ``xyz`` (N, 3) m as one LINE_STRIP of ``width`` m."""
    msg, entity = _entity(ns, frame_id, entity_id)
    line = entity.lines.add(type=0, thickness=float(width), scale_invariant=False)
    line.pose.orientation.w = 1.0
    for p in np.asarray(xyz, dtype=float):
        point = line.points.add()
        point.x, point.y, point.z = map(float, p)
    _rgba(color, line.color)
    return msg


def log_message(ns: int, name: str, message: str, level: str) -> Message:
    """A ``foxglove.Log`` (level 1 DEBUG, 2 INFO, 3 WARNING, 4 ERROR, 5 FATAL)."""
    msg = Log(level=LEVELS.get(level.upper(), Log.UNKNOWN), message=message, name=name)
    msg.timestamp.FromNanoseconds(ns)
    return msg


def to_dict(msg: Message) -> dict[str, Any]:
    """A decoded message as plain Python: every field (scalar defaults included; an unset message
    field is None), Timestamps as ``{"sec", "nsec"}``, wrappers as their value, maps as dicts,
    repeated fields as lists, bytes as bytes."""
    out: dict[str, Any] = {}
    for fd in msg.DESCRIPTOR.fields:
        value = getattr(msg, fd.name)
        if fd.message_type is not None and fd.message_type.GetOptions().map_entry:
            out[fd.name] = dict(value)
        elif fd.is_repeated:
            out[fd.name] = [_value(v) if fd.message_type is not None else v for v in value]
        elif fd.message_type is not None:
            out[fd.name] = _value(value) if msg.HasField(fd.name) else None
        else:
            out[fd.name] = value
    return out


def _value(msg: Message) -> Any:
    name = msg.DESCRIPTOR.full_name
    if name == "google.protobuf.Timestamp":
        return {"sec": msg.seconds, "nsec": msg.nanos}
    if name.startswith("google.protobuf.") and name.endswith("Value"):
        return msg.value
    return to_dict(msg)
