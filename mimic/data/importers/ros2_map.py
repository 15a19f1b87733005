"""The map file of ``mimic import ros2-bag``: which topic fills which feature (see ``ros2_bag``).

Also the per-feature sample container the reader fills and the resampler reads.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mimic.config import ConfigError, from_dict, require
from mimic.data.spec import image, pose_names, vector

POSE, JOINTS = "geometry_msgs/PoseStamped", "sensor_msgs/JointState"
COMPRESSED, RAW = "sensor_msgs/CompressedImage", "sensor_msgs/Image"
MSG_TYPES = (POSE, JOINTS, COMPRESSED, RAW)
RAW_ENCODINGS = {"rgb8": 3, "bgr8": 3, "rgba8": 4, "bgra8": 4, "mono8": 1}


@dataclass(frozen=True)
class TopicFeature:
    """One ``[features."KEY"]`` table of a map file: which topic fills a dataset feature, and how."""

    topic: str  # ROS 2 topic name, e.g. "/vive/right"
    type: str  # message type, one of MSG_TYPES ("pkg/Type"; "pkg/msg/Type" also accepted)
    joints: tuple[str, ...] = ()  # JointState: joint names, in the feature's dimension order
    field: str = "position"  # JointState: "position" (rad|m), "velocity" or "effort"
    names: tuple[str, ...] = ()  # per-dimension names (default: x y z qx qy qz qw / the joint names)
    height: int = 0  # image features: height in pixels (required)
    width: int = 0  # image features: width in pixels (required)
    resize: bool = False  # image features: rescale other sizes (cv2 INTER_AREA) instead of refusing
    interpolation: str = ""  # "linear" (default for poses/joints) or "nearest" (images: always)

    def __post_init__(self) -> None:
        object.__setattr__(self, "type", self.type.replace("/msg/", "/"))
        require(self.type in MSG_TYPES, f"type must be one of {', '.join(MSG_TYPES)}, got {self.type!r}")
        require(
            self.topic.startswith("/"),
            f"topic must be an absolute ROS name like '/vive/right', got {self.topic!r}",
        )
        require(
            self.interpolation in ("", "linear", "nearest"),
            f"interpolation must be linear or nearest, got {self.interpolation!r}",
        )
        if self.type == JOINTS:
            require(len(self.joints) > 0, "a sensor_msgs/JointState feature needs joints = [names...]")
            require(len(set(self.joints)) == len(self.joints), f"joints repeat a name: {list(self.joints)}")
            require(
                self.field in ("position", "velocity", "effort"),
                f"field must be position, velocity or effort, got {self.field!r}",
            )
        elif self.joints:
            raise ConfigError(f"joints applies to sensor_msgs/JointState only, not {self.type}")
        if self.is_image:
            require(self.height > 0 and self.width > 0, f"{self.type} features need height and width > 0")
            require(self.interpolation != "linear", "images are resampled by nearest sample only")
        elif self.names:
            require(
                len(self.names) == self.dims,
                f"names has {len(self.names)} entries, the feature has {self.dims} dimensions",
            )

    @property
    def is_image(self) -> bool:
        return self.type in (COMPRESSED, RAW)

    @property
    def dims(self) -> int:
        return 7 if self.type == POSE else len(self.joints)

    @property
    def linear(self) -> bool:
        return not self.is_image and self.interpolation != "nearest"

    def lerobot_feature(self) -> dict[str, Any]:
        if self.is_image:
            return image(self.height, self.width)
        default = pose_names() if self.type == POSE else list(self.joints)
        return vector(list(self.names) or default)


@dataclass(frozen=True)
class BagMap:
    """The top level of a map file (the ``features`` tables are parsed into :class:`TopicFeature`)."""

    fps: int  # dataset frames per second
    task: str = "teleoperation"  # the "task" string of every frame
    robot: str | None = None  # robot registry name recorded in the spec (e.g. "baxter")
    stamp: str = "header"  # sample time: "header" (header.stamp) or "log" (bag log time)
    features: dict[str, Any] = field(default_factory=dict)  # feature key → TopicFeature

    def __post_init__(self) -> None:
        require(1 <= self.fps <= 1000, f"fps must be in 1..1000, got {self.fps}")
        require(self.stamp in ("header", "log"), f"stamp must be 'header' or 'log', got {self.stamp!r}")
        require(len(self.features) > 0, 'the map defines no [features."KEY"] tables')


def load_map(path: Path) -> BagMap:
    """Parse and validate a map file; every bad key of every feature is reported at once."""
    if not path.is_file():
        raise ConfigError(f"map file {path} does not exist")
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: not valid TOML: {e}") from e
    raw_feats = data.pop("features", {})
    if not isinstance(raw_feats, dict):
        raise ConfigError(f"{path}: 'features' must be a table of tables")
    feats, problems = {}, []
    for key, table in raw_feats.items():
        if not isinstance(table, dict):
            problems.append(f"[features.{key!r}] must be a table")
            continue
        try:
            feats[key] = from_dict(TopicFeature, table, source=f"[features.{key!r}]")
        except ConfigError as e:
            problems.append(str(e))
    if problems:
        raise ConfigError(f"{path}: " + "; ".join(problems))
    return from_dict(BagMap, {**data, "features": feats}, source=str(path))


@dataclass
class TopicSamples:
    """Every sample of one feature, sorted by time: values of poses/joints; images are read later."""

    times_ns: np.ndarray  # (n,) int64 sample times
    values: np.ndarray | None  # (n, d) float64 for poses/joints; None for images (see ImageCursor)
    arrival: np.ndarray  # (n,) int: position of each sample in the topic's log-time order
    log_ns: np.ndarray  # (n,) int64 log time of each sample (checks the second pass over images)
