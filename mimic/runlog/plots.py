"""Plot channels of the run log's MCAP: scalar series in a schema rerun's MCAP loader plots.

rerun 0.41's MCAP loader turns no protobuf message into a time series (Foxglove's protobuf schemas
have no plain scalar message, and a custom one such as ``mimic.Scalars`` arrives as a decoded
message, not a plot). Of the ROS 2 messages it decodes, ``sensor_msgs/msg/JointState`` becomes
``Scalars`` with series names (``<topic>/position``, one series per ``name``), so every scalar
and joint series is also written as a JointState channel (schema encoding ``ros2msg``, message
encoding ``cdr``), next to the protobuf channel of the same path, which is kept as it was:

| call | protobuf channel (Foxglove, mimic's reader) | plot channel | in rerun (``rerun run.mcap``) |
|---|---|---|---|
| ``scalars(p, {k: v})`` | ``/p`` ``mimic.Scalars`` | ``/p/plot``: ``name = [k…]``, ``position = [v…]`` | ``/p/plot/position``: ``Scalars``, series ``k…`` |
| ``joints(p, names, commanded, achieved)`` | ``/p`` ``mimic.JointState`` | ``/p/commanded``, ``/p/achieved`` | ``/p/commanded/position``, ``/p/achieved/position`` |

Foxglove decodes the plot channels too (ROS 2 CDR). The header stamp is the message's wall time
(rerun also puts it on a ``ros2_timestamp`` timeline). The CDR bytes are written here (little
endian, XCDR1 alignment) and checked against ``mcap_ros2``'s own decoder in the tests.
"""

from __future__ import annotations

import functools
import struct
from collections.abc import Sequence

SCHEMA_NAME = "sensor_msgs/msg/JointState"
SCHEMA_ENCODING = "ros2msg"
MESSAGE_ENCODING = "cdr"
_RULE = "=" * 80
SCHEMA_TEXT = (
    "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n"
    f"{_RULE}\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
    f"{_RULE}\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
).encode()
_CDR_LE = b"\x00\x01\x00\x00"  # encapsulation: plain CDR, little endian


class _Cdr:
    """A little-endian CDR buffer; offsets (for alignment) count from after the encapsulation header."""

    def __init__(self) -> None:
        self.buf = bytearray(_CDR_LE)

    def _align(self, n: int) -> None:
        pad = -(len(self.buf) - 4) % n
        self.buf += b"\x00" * pad

    def u32(self, v: int) -> None:
        self._align(4)
        self.buf += struct.pack("<I", v)

    def i32(self, v: int) -> None:
        self._align(4)
        self.buf += struct.pack("<i", v)

    def string(self, s: str) -> None:
        raw = s.encode() + b"\x00"
        self.u32(len(raw))
        self.buf += raw

    def f64s(self, values: Sequence[float]) -> None:
        self.u32(len(values))
        if len(values):
            self._align(8)
            self.buf += struct.pack(f"<{len(values)}d", *values)


@functools.lru_cache(maxsize=256)
def _names_part(names: tuple[str, ...], frame_id: str) -> bytes:
    """The CDR of everything between the stamp and the position values (fixed per name list),
    padded so that the values start 8-aligned."""
    w = _Cdr()
    w.i32(0)
    w.u32(0)  # the stamp's place (overwritten)
    w.string(frame_id)
    w.u32(len(names))
    for name in names:
        w.string(name)
    w.u32(len(names))  # position: one value per name
    if names:
        w._align(8)
    return bytes(w.buf[12:])


_EMPTY_TAIL = struct.pack("<II", 0, 0)  # velocity and effort: empty


def joint_state_cdr(ns: int, names: Sequence[str], position: Sequence[float], frame_id: str = "") -> bytes:
    """A ``sensor_msgs/msg/JointState`` in CDR: ``names`` with their ``position`` values, stamped ``ns``."""
    names = tuple(names)
    if len(position) != len(names):
        raise ValueError(f"JointState: {len(position)} positions for {len(names)} names")
    sec, nsec = divmod(int(ns), 1_000_000_000)
    values = struct.pack(f"<{len(names)}d", *position)
    return _CDR_LE + struct.pack("<iI", sec, nsec) + _names_part(names, frame_id) + values + _EMPTY_TAIL
