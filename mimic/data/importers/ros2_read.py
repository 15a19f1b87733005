"""Reading a ROS 2 bag (rosbag2's MCAP storage) for ``mimic import ros2-bag``: the mapped topics'
samples (header or receive stamps), decoded with ``mcap_ros2``, and images decoded on demand."""

from __future__ import annotations

import struct
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from mimic.data.importers.ros2_map import (
    COMPRESSED,
    JOINTS,
    POSE,
    RAW_ENCODINGS,
    BagMap,
    TopicFeature,
    TopicSamples,
)
from mimic.errors import DatasetError, ValidationError

# -- reading the bag --------------------------------------------------------------------------


MCAP_MAGIC = b"\x89MCAP0\r\n"  # the first 8 bytes of every MCAP file (its spec)


def _stamp_ns(msg: Any, log_time: int, stamp: str) -> int:
    if stamp == "log":
        return int(log_time)
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def _value(feat: TopicFeature, msg: Any, where: str) -> Any:
    if feat.type == POSE:
        p, q = msg.pose.position, msg.pose.orientation
        return [p.x, p.y, p.z, q.x, q.y, q.z, q.w]
    if feat.type == JOINTS:
        index = {n: i for i, n in enumerate(msg.name)}
        missing = [j for j in feat.joints if j not in index]
        values = getattr(msg, feat.field)
        if missing or len(values) != len(msg.name):
            raise DatasetError(
                f"{where}: JointState lacks joints {missing} or its {feat.field} has "
                f"{len(values)} values for {len(msg.name)} names (joints in the message: {list(msg.name)})"
            )
        return [values[index[j]] for j in feat.joints]
    return None  # images: only the time is kept here, the pixels are streamed by ImageCursor


class BagStream:
    """Decoded messages of some topics, in log-time order when the bag is indexed.

    A bag whose recorder was killed has no summary (or a torn last chunk): it is then read as a
    stream in file order up to the last complete chunk, and :attr:`cut` says where it stopped.
    """

    def __init__(self, f: Any, topics: list[str]) -> None:
        from mcap.exceptions import McapError
        from mcap.reader import NonSeekingReader, make_reader
        from mcap_ros2.decoder import DecoderFactory

        self._f, self._topics = f, topics
        self.cut: str | None = None
        try:
            self._reader = make_reader(f, decoder_factories=[DecoderFactory()])
            self.summary = self._reader.get_summary()
        except (McapError, struct.error):  # a torn footer/summary
            self.summary = None
        if self.summary is None:
            f.seek(0)
            self._reader = NonSeekingReader(f, decoder_factories=[DecoderFactory()])

    def __iter__(self) -> Iterator[tuple[Any, Any, Any, Any]]:
        from mcap.exceptions import McapError

        # a stream read must not sort (sorting reads everything first, and a torn chunk loses all)
        it = self._reader.iter_decoded_messages(topics=self._topics, log_time_order=self.summary is not None)
        while True:
            try:
                item = next(it)
            except StopIteration:
                return
            except (McapError, struct.error) as e:  # the mcap stream reader raises both on torn records
                if self.summary is not None:
                    raise
                self.cut = f"the bag ends early (a killed recorder?): read up to byte {self._f.tell()} ({e})"
                return
            yield item


def read_bag(bag: Path, bag_map: BagMap) -> tuple[dict[str, TopicSamples], str | None]:
    """Decode the mapped topics of ``bag``: (samples per feature, a note when the bag was cut short).

    Unknown topics and type mismatches are reported together.
    """
    from mcap.exceptions import McapError

    by_topic: dict[str, list[tuple[str, TopicFeature]]] = {}
    for key, feat in bag_map.features.items():
        by_topic.setdefault(feat.topic, []).append((key, feat))
    times: dict[str, list[int]] = {k: [] for k in bag_map.features}
    values: dict[str, list[Any]] = {k: [] for k in bag_map.features}
    logs: dict[str, list[int]] = {k: [] for k in bag_map.features}
    seen: dict[str, str] = {}  # topic → schema name
    if not bag.is_file():
        raise DatasetError(f"bag {bag} does not exist (give the .mcap file of a ROS 2 bag)")
    with open(bag, "rb") as f:
        head = f.read(len(MCAP_MAGIC))
    if head != MCAP_MAGIC:
        raise DatasetError(
            f"{bag} is not an MCAP file (it does not start with MCAP's magic bytes; give the .mcap file of a ROS 2 bag)"
        )
    try:
        with open(bag, "rb") as f:
            stream = BagStream(f, list(by_topic))
            if stream.summary is not None:
                seen = {
                    c.topic: stream.summary.schemas[c.schema_id].name
                    for c in stream.summary.channels.values()
                }
                _check_topics(bag, bag_map, seen)
            for schema, channel, message, msg in stream:
                seen[channel.topic] = schema.name
                for key, feat in by_topic[channel.topic]:
                    times[key].append(_stamp_ns(msg, message.log_time, bag_map.stamp))
                    logs[key].append(message.log_time)
                    values[key].append(
                        _value(feat, msg, f"{bag} {channel.topic} at log time {message.log_time} ns")
                    )
    except (McapError, OSError, ValueError) as e:
        raise DatasetError(f"cannot read the bag {bag}: {e}") from e
    _check_topics(bag, bag_map, seen, require_samples=times)
    out = {}
    for key, feat in bag_map.features.items():
        t = np.asarray(times[key], dtype=np.int64)
        order = np.argsort(t, kind="stable")  # header stamps may arrive out of order
        vals = None if feat.is_image else np.asarray(values[key], dtype=np.float64)[order]
        out[key] = TopicSamples(t[order], vals, order, np.asarray(logs[key], dtype=np.int64)[order])
    return out, stream.cut


class ImageCursor:
    """Streams one image topic in the first pass's order, keeping only messages still needed.

    Frames ask for samples in nearly increasing order; ``get(j)`` reads ahead to arrival ``j`` and
    ``release(j)`` forgets every message before arrival ``j`` (memory stays bounded).
    """

    def __init__(self, bag: Path, topic: str) -> None:
        self._file = open(bag, "rb")  # noqa: SIM115  (closed by close())
        self._it = iter(BagStream(self._file, [topic]))
        self._buf: dict[int, tuple[int, Any]] = {}  # arrival → (log time ns, decoded message)
        self._next, self.topic = 0, topic

    def get(self, j: int) -> tuple[int, Any]:
        while j not in self._buf:
            _, _, message, msg = next(self._it)
            self._buf[self._next] = (message.log_time, msg)
            self._next += 1
        return self._buf[j]

    def release(self, j: int) -> None:
        for i in [i for i in self._buf if i < j]:
            del self._buf[i]

    def close(self) -> None:
        self._file.close()


def _check_topics(
    bag: Path, bag_map: BagMap, seen: dict[str, str], require_samples: dict | None = None
) -> None:
    problems = []
    for key, feat in bag_map.features.items():
        if feat.topic not in seen:
            problems.append(f"feature {key!r}: topic {feat.topic} is not in the bag")
        elif seen[feat.topic].replace("/msg/", "/") != feat.type:
            problems.append(
                f"feature {key!r}: topic {feat.topic} carries {seen[feat.topic]}, the map says {feat.type}"
            )
        elif require_samples is not None and not require_samples[key]:
            problems.append(f"feature {key!r}: topic {feat.topic} has no messages")
    if problems:
        listing = ", ".join(f"{t} ({s})" for t, s in sorted(seen.items())) or "(none)"
        raise ValidationError(f"{bag}: the map does not fit the bag (topics in the bag: {listing})", problems)


# -- resampling -------------------------------------------------------------------------------


def decode_image(feat: TopicFeature, msg: Any, where: str) -> np.ndarray:
    """RGB uint8 (height, width, 3) of a CompressedImage (JPEG/PNG) or Image message."""
    import cv2

    if feat.type == COMPRESSED:
        bgr = cv2.imdecode(np.frombuffer(bytes(msg.data), np.uint8), cv2.IMREAD_COLOR)
        if bgr is None:
            raise DatasetError(f"{where}: cannot decode the CompressedImage (format {msg.format!r})")
        rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
    else:
        channels = RAW_ENCODINGS.get(msg.encoding)
        if channels is None:
            raise DatasetError(
                f"{where}: Image encoding {msg.encoding!r} is not supported "
                f"(supported: {', '.join(RAW_ENCODINGS)})"
            )
        rows = np.frombuffer(bytes(msg.data), np.uint8).reshape(msg.height, msg.step)
        px = rows[:, : msg.width * channels].reshape(msg.height, msg.width, channels)
        code = {
            "bgr8": cv2.COLOR_BGR2RGB,
            "rgba8": cv2.COLOR_RGBA2RGB,
            "bgra8": cv2.COLOR_BGRA2RGB,
            "mono8": cv2.COLOR_GRAY2RGB,
        }.get(msg.encoding)
        rgb = cv2.cvtColor(px, code) if code is not None else px.copy()
    if rgb.shape[:2] != (feat.height, feat.width):
        if not feat.resize:
            raise DatasetError(
                f"{where}: image is {rgb.shape[0]}x{rgb.shape[1]}, the map declares "
                f"{feat.height}x{feat.width} (set resize = true to rescale)"
            )
        rgb = cv2.resize(rgb, (feat.width, feat.height), interpolation=cv2.INTER_AREA)
    return np.ascontiguousarray(rgb)
