"""Dataset specifications: LeRobot features named per dimension, plus mimic's own metadata.

A :class:`DatasetSpec` is everything needed to create (or check a resume of) a dataset: the fps,
the LeRobot ``features`` dict (dtype, shape and per-dimension ``names``), the robot, and the
simulation metadata needed for replay. mimic's metadata lives beside LeRobot's in
``meta/mimic.json`` (dataset level) and ``meta/mimic_episodes.jsonl`` (one line per saved episode:
seed, initial simulator state, episode extras).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mimic.errors import DatasetError

MIMIC_META = "meta/mimic.json"
MIMIC_EPISODES = "meta/mimic_episodes.jsonl"
FORMAT_VERSION = 1


def vector(names: list[str] | tuple[str, ...], dtype: str = "float32") -> dict[str, Any]:
    """A 1-D LeRobot feature whose dimensions are named."""
    return {"dtype": dtype, "shape": (len(names),), "names": list(names)}


def scalar(name: str, dtype: str = "int64") -> dict[str, Any]:
    """A one-element LeRobot feature (ids, indices, flags)."""
    return {"dtype": dtype, "shape": (1,), "names": [name]}


def image(height: int, width: int, video: bool = True) -> dict[str, Any]:
    """An RGB camera feature (stored as video by default)."""
    return {
        "dtype": "video" if video else "image",
        "shape": (height, width, 3),
        "names": ["height", "width", "channels"],
    }


def pose_names(prefix: str = "") -> list[str]:
    """Names of a 7-D pose ``x y z qx qy qz qw`` (metres, unit quaternion xyzw)."""
    return [f"{prefix}{n}" for n in ("x", "y", "z", "qx", "qy", "qz", "qw")]


def joint_limits(names: list[str] | tuple[str, ...], lower: Any, upper: Any) -> dict[str, Any]:
    """The ``meta["joint_limits"]`` entry of a spec: position limits (rad or m) per named joint.

    ``mimic dataset validate`` checks every ``action`` dimension whose name is in ``names``
    against ``[lower, upper]``; store the robot's limits here at record time.
    """
    lo, hi = [float(v) for v in lower], [float(v) for v in upper]
    if not len(names) == len(lo) == len(hi):
        raise ValueError(f"joint_limits: {len(names)} names, {len(lo)} lower, {len(hi)} upper bounds")
    bad = [n for n, a, b in zip(names, lo, hi, strict=True) if not a <= b]
    if bad:
        raise ValueError(f"joint_limits: lower > upper for {', '.join(bad)}")
    return {"names": list(names), "lower": lo, "upper": hi}


@dataclass(frozen=True)
class DatasetSpec:
    """What a dataset is: created from it, and resumed only when it matches."""

    kind: str  # mimic dataset kind, e.g. "baxter-motion"
    fps: int  # frames per second of every episode
    features: dict[str, dict[str, Any]]  # LeRobot features (without the default index columns)
    robot: str | None = None  # robot registry name ("baxter", "ur10e-mop") or None
    meta: dict[str, Any] = field(default_factory=dict)  # simulator versions, model hash, control rate...

    def names(self, key: str) -> list[str]:
        """Per-dimension names of feature ``key``."""
        return list(self.features[key].get("names") or [])

    def camera_keys(self) -> list[str]:
        return [k for k, f in self.features.items() if f["dtype"] in ("video", "image")]

    def joint_limits(self) -> dict[str, Any] | None:
        """``meta["joint_limits"]`` (see :func:`joint_limits`) or None when none were stored."""
        return self.meta.get("joint_limits")

    def to_json(self) -> dict[str, Any]:
        feats = {k: {**f, "shape": list(f["shape"])} for k, f in self.features.items()}
        return {
            "format_version": FORMAT_VERSION,
            "kind": self.kind,
            "fps": self.fps,
            "robot": self.robot,
            "features": feats,
            "meta": self.meta,
        }

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> DatasetSpec:
        feats = {k: {**f, "shape": tuple(f["shape"])} for k, f in data["features"].items()}
        return cls(data["kind"], int(data["fps"]), feats, data.get("robot"), data.get("meta", {}))

    def differences(self, other: DatasetSpec) -> list[str]:
        """Human-readable differences that forbid appending ``other``'s episodes to ``self``."""
        diffs = []
        for attr in ("kind", "fps", "robot"):
            if getattr(self, attr) != getattr(other, attr):
                diffs.append(
                    f"{attr}: dataset has {getattr(self, attr)!r}, recording has {getattr(other, attr)!r}"
                )
        for key in sorted(set(self.features) | set(other.features)):
            a, b = self.features.get(key), other.features.get(key)
            if a is None or b is None:
                where = "recording" if a is None else "dataset"
                diffs.append(f"feature {key!r}: only in the {where}")
            elif (a["dtype"], tuple(a["shape"]), a.get("names")) != (
                b["dtype"],
                tuple(b["shape"]),
                b.get("names"),
            ):
                diffs.append(
                    f"feature {key!r}: dataset has {a['dtype']}{list(a['shape'])}, "
                    f"recording has {b['dtype']}{list(b['shape'])}"
                    + ("" if a.get("names") == b.get("names") else " (names differ)")
                )
        return diffs


def read_spec(root: str | Path) -> DatasetSpec | None:
    """The spec stored in ``root/meta/mimic.json`` (None for a dataset mimic did not write)."""
    path = Path(root) / MIMIC_META
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text())
        return DatasetSpec.from_json(data)
    except json.JSONDecodeError as e:
        raise DatasetError(f"{path} is not valid JSON ({e.msg} at line {e.lineno} column {e.colno})") from e
    except (KeyError, TypeError, ValueError) as e:
        raise DatasetError(f"{path}: not a mimic dataset spec (missing or bad key: {e})") from e


def read_episode_meta(root: str | Path) -> list[dict[str, Any]]:
    """Per-episode mimic metadata (``meta/mimic_episodes.jsonl``), one dict per saved episode.

    Only lines of saved episodes count: a line torn by a crash is skipped, and so is a line whose
    episode never completed (its ``episode_index`` is not below ``info.json``'s ``total_episodes``).
    """
    root = Path(root)
    path = root / MIMIC_EPISODES
    if not path.is_file():
        return []
    try:
        total = int(json.loads((root / "meta/info.json").read_text())["total_episodes"])
    except (OSError, ValueError, KeyError, TypeError):
        total = None
    by_index: dict[int, dict[str, Any]] = {}
    for line in path.read_text().splitlines():
        try:
            entry = json.loads(line)
        except json.JSONDecodeError:
            continue  # a line torn by a crash; the lines around it are intact
        index = entry.get("episode_index") if isinstance(entry, dict) else None
        if isinstance(index, int) and (total is None or index < total):
            by_index[index] = entry  # the last line of an index wins (a re-recorded episode)
    return [by_index[i] for i in sorted(by_index)]
