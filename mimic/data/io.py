"""Reading datasets: ``LeRobotDataset`` with errors that name the path and what is wrong.

* :func:`read_info` checks ``DIR/meta/info.json`` (exists, is JSON, has the keys LeRobot v3.0
  needs, with the right types) without importing lerobot;
* :func:`load_dataset` returns a ``LeRobotDataset`` of a local folder, or a :class:`DatasetError`
  naming the folder and the problem (never a download attempt, never a bare traceback);
* :func:`episode_frames` gives every non-video column of one episode as numpy arrays (``(T, d)``
  for vectors, ``(T,)`` for scalars), :func:`episode_video_frames` the decoded ``(T, H, W, 3)``
  uint8 frames of one camera.

Compatibility shims for the libraries underneath (FFmpeg's log level, the datasets progress bars)
live here too, in :func:`quiet_ffmpeg` and :func:`quiet_progress`.
"""

from __future__ import annotations

import ctypes
import functools
import json
from pathlib import Path
from typing import Any

import numpy as np

from mimic.errors import DatasetError, EpisodeIndexError

INFO = "meta/info.json"
CODEBASE_VERSION = "v3.0"
# keys of info.json that LeRobot v3.0 needs, with their JSON types
INFO_KEYS: dict[str, type | tuple[type, ...]] = {
    "codebase_version": str,
    "fps": (int, float),
    "features": dict,
    "total_episodes": int,
    "total_frames": int,
    "total_tasks": int,
    "data_path": str,
}
AV_LOG_ERROR = 16  # libavutil/log.h


def repo_id_for(root: str | Path) -> str:
    """The repo id mimic uses for a local folder (LeRobot wants one; any will do)."""
    return f"local/{Path(root).resolve().name}"


@functools.cache
def quiet_ffmpeg() -> None:
    """Silence FFmpeg's own logging below errors (libx264 prints pages of statistics otherwise).

    lerobot calls ``av.logging.restore_default_callback()`` after every encode, which hands logging
    back to FFmpeg's default callback; that callback obeys ``av_log_set_level``, which PyAV does not
    expose, so it is called in the libavutil that PyAV bundles.
    """
    import av

    libs = Path(av.__file__).resolve().parent.parent / "av.libs"
    for lib in sorted(libs.glob("libavutil*.so*")):
        ctypes.CDLL(str(lib)).av_log_set_level(AV_LOG_ERROR)


def quiet_progress() -> Any:
    """A context in which the ``datasets`` package shows no progress bars (lerobot's own helper)."""
    from lerobot.utils.utils import SuppressProgressBars

    return SuppressProgressBars()


def read_info(root: str | Path) -> dict[str, Any]:
    """``root/meta/info.json`` as a dict, or a DatasetError naming the path and what is missing."""
    root = Path(root)
    if not root.exists():
        raise DatasetError(f"dataset folder {root} does not exist")
    if not root.is_dir():
        raise DatasetError(f"{root} is not a folder (a dataset is a folder with meta/info.json)")
    path = root / INFO
    if not path.is_file():
        raise DatasetError(f"{root} is not a LeRobot dataset: {path} is missing")
    try:
        info = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise DatasetError(f"{path} is not valid JSON ({e.msg} at line {e.lineno} column {e.colno})") from e
    except UnicodeDecodeError as e:
        raise DatasetError(f"{path} is not valid JSON (not UTF-8 text: {e.reason})") from e
    if not isinstance(info, dict):
        raise DatasetError(f"{path} must hold a JSON object, got {type(info).__name__}")
    problems = [f"missing key {k!r}" for k in INFO_KEYS if k not in info]
    problems += [
        f"key {k!r} must be {_json_type(tp)}, got {info[k]!r}"
        for k, tp in INFO_KEYS.items()
        if k in info and (not isinstance(info[k], tp) or isinstance(info[k], bool))
    ]
    if not problems and info["codebase_version"] != CODEBASE_VERSION:
        problems.append(f"codebase_version is {info['codebase_version']!r}; mimic reads {CODEBASE_VERSION!r}")
    if not problems:
        problems += _feature_problems(info["features"])
    if problems:
        raise DatasetError(f"{path}: " + "; ".join(problems))
    return info


def _json_type(tp: type | tuple[type, ...]) -> str:
    names = {int: "an integer", float: "a number", str: "a string", dict: "an object"}
    tps = tp if isinstance(tp, tuple) else (tp,)
    return names[tps[-1]] if len(tps) > 1 else names[tps[0]]


def _feature_problems(features: dict[str, Any]) -> list[str]:
    out = []
    for key, ft in features.items():
        if not isinstance(ft, dict) or "dtype" not in ft or "shape" not in ft:
            out.append(f"feature {key!r} needs 'dtype' and 'shape', got {ft!r}")
        elif not isinstance(ft["shape"], list) or not all(isinstance(n, int) and n > 0 for n in ft["shape"]):
            out.append(f"feature {key!r}: shape must be a list of positive integers, got {ft['shape']!r}")
    return out


def load_dataset(root: str | Path, **kwargs: Any) -> Any:
    """``LeRobotDataset`` of the local folder ``root`` (``kwargs`` go to its constructor)."""
    root = Path(root)
    info = read_info(root)
    if info["total_episodes"] == 0 or not any((root / "data").glob("*/*.parquet")):
        raise DatasetError(
            f"{root} has no saved episodes (info.json total_episodes = {info['total_episodes']})"
        )
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    quiet_ffmpeg()
    try:
        with quiet_progress():
            return LeRobotDataset(repo_id_for(root), root=root, **kwargs)
    except Exception as e:  # any failure inside lerobot becomes one message naming the folder
        raise DatasetError(
            f"LeRobotDataset cannot load {root} ({type(e).__name__}: {e}); "
            f"`mimic dataset validate {root}` lists what is wrong"
        ) from e


def _episode_dataset(source: str | Path | Any, k: int) -> Any:
    """A LeRobotDataset holding episode ``k`` (``source`` is a folder or a loaded dataset)."""
    if not isinstance(source, str | Path):
        n = int(source.meta.total_episodes)
        if not 0 <= k < n:
            raise EpisodeIndexError(k, n, source.root)
        return source
    n = int(read_info(source)["total_episodes"])
    if not 0 <= k < n:
        raise EpisodeIndexError(k, n, source)
    return load_dataset(source, episodes=[k])


def episode_frames(source: str | Path | Any, k: int) -> dict[str, np.ndarray]:
    """Every non-video column of episode ``k`` as arrays with the frame first.

    ``source`` is a dataset folder or a loaded ``LeRobotDataset``. Vectors come back ``(T, d)`` in
    their stored dtype, one-element features ``(T,)``; ``task`` is omitted (see ``task_index``).
    """
    ds = _episode_dataset(source, k)
    ep = ds.meta.episodes[k]
    table = ds.hf_dataset.data.table if hasattr(ds.hf_dataset.data, "table") else ds.hf_dataset.data
    episode = np.asarray(table.column("episode_index").to_numpy())
    rows = np.flatnonzero(episode == k)
    if len(rows) != int(ep["length"]):
        raise DatasetError(
            f"{ds.root}: episode {k} has {len(rows)} rows in data/, episodes meta says {ep['length']}"
        )
    out: dict[str, np.ndarray] = {}
    for key, ft in ds.meta.features.items():
        if ft["dtype"] in ("video", "image") or key not in table.column_names:
            continue
        column = table.column(key).take(rows)
        values = column.to_pylist() if ft["dtype"] == "string" else column.combine_chunks()
        out[key] = _to_numpy(values, ft)
    return out


def _to_numpy(values: Any, ft: dict[str, Any]) -> np.ndarray:
    if ft["dtype"] == "string":
        return np.asarray(values, dtype=object)
    shape = tuple(ft["shape"])
    # fixed-size lists (the recorder) or variable-length ones (lerobot-edit-dataset merge)
    if hasattr(values, "flatten") and hasattr(values.type, "value_type"):
        flat = values.flatten().to_numpy(zero_copy_only=False)
        return flat.reshape((len(values), *shape)).astype(ft["dtype"], copy=False)
    return np.asarray(values.to_numpy(zero_copy_only=False)).astype(ft["dtype"], copy=False)


def episode_video_frames(source: str | Path | Any, k: int, key: str) -> np.ndarray:
    """Decoded frames ``(T, H, W, 3)`` uint8 of camera ``key`` in episode ``k``."""
    ds = _episode_dataset(source, k)
    if key not in ds.meta.video_keys:
        raise DatasetError(
            f"{ds.root} has no video feature {key!r}; video features: {', '.join(ds.meta.video_keys) or '(none)'}"
        )
    from lerobot.datasets.video_utils import decode_video_frames

    ep = ds.meta.episodes[k]
    start = float(ep[f"videos/{key}/from_timestamp"])
    timestamps = [start + i / ds.meta.fps for i in range(int(ep["length"]))]
    path = ds.root / ds.meta.get_video_file_path(k, key)
    if not path.is_file():
        raise DatasetError(f"{path}: video of {key!r} (episode {k}) is missing")
    quiet_ffmpeg()
    try:
        frames = decode_video_frames(path, timestamps, ds.tolerance_s, ds._video_backend, return_uint8=True)
    except Exception as e:  # a decoder failure (truncated or corrupt file) names the file, not the decoder
        raise DatasetError(
            f"{path}: cannot decode {key!r} of episode {k} at {timestamps[0]:.3f}-{timestamps[-1]:.3f} s "
            f"({type(e).__name__}: {str(e).splitlines()[0] if str(e) else 'no message'}); "
            "the file is truncated or corrupt (`mimic dataset validate --deep` checks it against its checksum)"
        ) from None
    if frames.shape[0] != len(timestamps):
        raise DatasetError(
            f"{path}: {frames.shape[0]} frames of {key!r} for the {len(timestamps)} of episode {k}"
        )
    return frames.permute(0, 2, 3, 1).numpy()  # (T, C, H, W) -> (T, H, W, C)
