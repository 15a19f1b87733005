"""``mimic dataset validate``: every problem of a dataset folder, found at once.

Checks, in order (each problem is one line naming the file, episode, feature, frame and value):

1. ``meta/info.json`` exists, is JSON, has the LeRobot v3.0 keys (:func:`mimic.data.io.read_info`);
2. files: every parquet has its footer, no leftovers of an interrupted episode;
3. counts agree: ``info.json`` totals = episodes meta = data parquet rows = video frames, episode
   indices are ``0..n-1``, ``stats.json``/``tasks.parquet`` readable and consistent, one
   ``meta/mimic_episodes.jsonl`` line per episode;
4. content of every episode: column shapes/dtypes = ``info.json`` features, no NaN/inf,
   ``frame_index = 0..T-1``, timestamps increase in steps of ``1/fps`` (``mimic.data.checks.TOLERANCE_S``), global
   ``index`` contiguous, actions inside ``meta["joint_limits"]`` of ``meta/mimic.json``;
5. ``LeRobotDataset`` loads it and decodes its first and last frame (only when 1-3 found nothing);
6. with ``deep``: every parquet file has the SHA-256 recorded when it was saved (:mod:`mimic.data.checksums`).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mimic.data.checks import episode_value_problems, schema_problems
from mimic.data.checksums import CHECKSUMS, checksum_problems, read_checksums
from mimic.data.inventory import (
    EpisodeEntry,
    Inventory,
    read_rows,
    take_inventory,
    unreferenced_files,
    video_size,
)
from mimic.data.io import load_dataset, read_info
from mimic.data.spec import MIMIC_EPISODES, read_spec
from mimic.errors import DatasetError, ValidationError


@dataclass
class Report:
    """The outcome of :func:`check_dataset`."""

    root: Path
    problems: list[str]
    episodes: int  # episodes listed in info.json
    frames: int  # frames listed in info.json
    checked: list[str]  # what was checked (for the summary line)
    fatal: bool = False  # info.json unusable: nothing else could be checked


def check_dataset(
    root: str | Path, *, load: bool = True, progress: bool = False, deep: bool = False
) -> Report:
    """Run every check on ``root``; never raises for a broken dataset, returns its problems.

    ``deep`` also verifies every parquet file against the SHA-256 recorded when it was saved.
    """
    root = Path(root)
    try:
        info = read_info(root)
    except DatasetError as e:
        return Report(root, [str(e)], 0, 0, ["info.json"], fatal=True)
    problems: list[str] = []
    inv = take_inventory(root, info)
    recorded = read_checksums(root)
    problems += [
        f"{rel}: {why}"
        if rel not in recorded
        else f"{rel}: unreadable, but it was complete when saved (its SHA-256 is recorded): its bytes changed since"
        for rel, why in inv.unreadable.items()
    ]
    problems += [f"{rel}: leftover {why}" for rel, why in inv.leftovers.items()]
    problems += [
        f"{rel}: no episode refers to it (written by an interrupted save)"
        for rel in unreferenced_files(inv, inv.episodes)
    ]
    problems += count_problems(root, info, inv)
    checked = ["info.json", "files", "counts", "content"]
    if deep:
        bad, verified = checksum_problems(root)
        problems += checksum_file_problems(root) + bad
        checked.insert(2, f"checksums of {verified} file(s)")
    problems += content_problems(root, info, inv, progress=progress)
    if load and not problems:
        problems += load_problems(root, info)
        checked.append("LeRobotDataset load")
    return Report(root, problems, int(info["total_episodes"]), int(info["total_frames"]), checked)


def checksum_file_problems(root: Path) -> list[str]:
    """``meta/mimic_checksums.json`` that exists but cannot be read: nothing can be verified."""
    path = root / CHECKSUMS
    if not path.is_file():
        return []
    try:
        doc = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        return [f"{CHECKSUMS}: unreadable ({e}); no file can be verified against its checksum"]
    if not isinstance(doc, dict) or not isinstance(doc.get("files"), dict):
        return [f"{CHECKSUMS}: no 'files' object; no file can be verified against its checksum"]
    return []


def validate_dataset(root: str | Path) -> Report:
    """:func:`check_dataset`, raising :class:`ValidationError` listing every problem."""
    report = check_dataset(root)
    if report.fatal:
        raise DatasetError(report.problems[0])
    if report.problems:
        raise ValidationError(str(report.root), report.problems)
    return report


# -- counts ------------------------------------------------------------------------------------


def count_problems(root: Path, info: dict[str, Any], inv: Inventory) -> list[str]:
    """info.json totals vs episodes meta vs data rows vs video frames vs the jsonl."""
    out = []
    eps = inv.episodes
    n, frames = int(info["total_episodes"]), int(info["total_frames"])
    indices = [e.index for e in eps]
    if indices != list(range(len(eps))):
        out.append(f"meta/episodes: episode indices are {_ranges(indices)}, expected 0..{len(eps) - 1}")
    if len(eps) != n:
        out.append(f"meta/info.json: total_episodes is {n}, meta/episodes lists {len(eps)} episode(s)")
    if sum(e.length for e in eps) != frames:
        out.append(
            f"meta/info.json: total_frames is {frames}, the episodes meta sums to {sum(e.length for e in eps)}"
        )
    rows = sum(sum(r.values()) for r in inv.data_rows.values())
    if rows != frames:
        out.append(f"data/: the parquet files hold {rows} frame(s), meta/info.json total_frames is {frames}")
    for e in eps:
        out += episode_file_problems(inv, info, e)
        out += video_size_problems(inv, info, e)
    out += _meta_file_problems(root, info, eps)
    out += jsonl_problems(root, n)
    return out


def episode_file_problems(inv: Inventory, info: dict[str, Any], e: EpisodeEntry) -> list[str]:
    """Whether episode ``e``'s data rows and videos are all there (empty list: complete)."""
    out = []
    rows = inv.data_rows.get(e.data_file, {}).get(e.index, 0)
    if e.data_file in inv.unreadable:
        out.append(f"episode {e.index}: its data file {e.data_file} is unreadable")
    elif e.data_file not in inv.data_rows:
        out.append(f"episode {e.index}: its data file {e.data_file} is missing")
    elif rows != e.length:
        out.append(
            f"episode {e.index}: {e.data_file} holds {rows} frame(s), the episodes meta says {e.length}"
        )
    if e.to_index - e.from_index != e.length:
        out.append(
            f"episode {e.index}: dataset index range {e.from_index}..{e.to_index} does not span its {e.length} frames"
        )
    for key in (k for k, ft in info["features"].items() if ft.get("dtype") == "video"):
        if key not in e.videos:
            out.append(f"episode {e.index}: no video of {key!r} in the episodes meta")
            continue
        got = inv.video_frames(e, key, float(info["fps"]))
        if got is None:
            out.append(f"episode {e.index}: video {e.videos[key][0]} of {key!r} is missing or unreadable")
        elif got != e.length:
            out.append(f"episode {e.index}: video of {key!r} has {got} frame(s), the parquet has {e.length}")
    return out


def video_size_problems(inv: Inventory, info: dict[str, Any], e: EpisodeEntry) -> list[str]:
    """Videos of ``e`` whose frame size differs from ``info.json``'s feature shape (H, W)."""
    out = []
    for key, (rel, _, _) in e.videos.items():
        size = video_size(inv.root / rel) if rel in inv.video_files else None
        want = tuple(info["features"][key]["shape"][:2])
        if size is not None and size != want:
            out.append(
                f"episode {e.index}: video of {key!r} is {size[0]}x{size[1]}, info.json says {want[0]}x{want[1]}"
            )
    return out


def _meta_file_problems(root: Path, info: dict[str, Any], eps: list[EpisodeEntry]) -> list[str]:
    out = []
    tasks_path = root / "meta/tasks.parquet"
    if eps and not tasks_path.is_file():
        out.append("meta/tasks.parquet is missing")
    elif tasks_path.is_file():
        import pyarrow as pa
        import pyarrow.parquet as pq

        try:
            n_tasks = pq.read_metadata(tasks_path).num_rows
            if n_tasks != int(info["total_tasks"]):
                out.append(
                    f"meta/info.json: total_tasks is {info['total_tasks']}, meta/tasks.parquet has {n_tasks}"
                )
        except (pa.ArrowInvalid, OSError):
            out.append("meta/tasks.parquet: unreadable parquet (no valid footer)")
    stats_path = root / "meta/stats.json"
    if eps and stats_path.is_file():
        try:
            stats = json.loads(stats_path.read_text())
        except json.JSONDecodeError as e:
            return [*out, f"meta/stats.json is not valid JSON ({e.msg} at line {e.lineno})"]
        count = stats_count(stats, info)
        if count is not None and count != int(info["total_frames"]):
            out.append(
                f"meta/stats.json: counts {count} frame(s), meta/info.json total_frames is {info['total_frames']}"
            )
    elif eps:
        out.append("meta/stats.json is missing")
    return out


def stats_count(stats: dict[str, Any], info: dict[str, Any]) -> int | None:
    """Frames counted by ``stats.json`` (its first non-visual feature's ``count``)."""
    for key, ft in info["features"].items():
        if ft.get("dtype") not in ("video", "image", "string") and isinstance(stats.get(key), dict):
            count = stats[key].get("count")
            return int(np.asarray(count).reshape(-1)[0]) if count is not None else None
    return None


def jsonl_problems(root: Path, n_episodes: int) -> list[str]:
    """One parseable ``meta/mimic_episodes.jsonl`` line per saved episode, no stale ones."""
    if read_spec(root) is None:
        return []  # not written by mimic: no per-episode extras expected
    path = root / MIMIC_EPISODES
    lines = path.read_text().splitlines() if path.is_file() else []
    out, seen = [], set()
    for number, line in enumerate(lines, 1):
        try:
            index = json.loads(line).get("episode_index")
        except (json.JSONDecodeError, AttributeError):
            out.append(f"{MIMIC_EPISODES} line {number}: not valid JSON (torn by a crash)")
            continue
        if not isinstance(index, int) or index >= n_episodes:
            out.append(
                f"{MIMIC_EPISODES} line {number}: episode {index} was never saved (only {n_episodes} are)"
            )
        elif index in seen:
            out.append(f"{MIMIC_EPISODES} line {number}: a second line for episode {index}")
        seen.add(index)
    missing = sorted(set(range(n_episodes)) - seen)
    if missing:
        out.append(f"{MIMIC_EPISODES}: no line for episode(s) {_ranges(missing)}")
    return out


def _ranges(values: list[int]) -> str:
    if not values:
        return "(none)"
    parts, start, prev = [], values[0], values[0]
    for v in [*values[1:], None]:
        if v is not None and v == prev + 1:
            prev = v
            continue
        parts.append(f"{start}" if start == prev else f"{start}..{prev}")
        if v is not None:
            start = prev = v
    return ", ".join(parts)


# -- content -----------------------------------------------------------------------------------


def content_problems(
    root: Path, info: dict[str, Any], inv: Inventory, *, progress: bool = False
) -> list[str]:
    """Schema of every data file, then values of every episode (NaN/inf, timestamps, limits)."""
    spec = read_spec(root)
    limits = spec.joint_limits() if spec else None
    names = {
        k: (ft.get("names") if isinstance(ft.get("names"), list) else None)
        for k, ft in info["features"].items()
    }
    from tqdm import tqdm

    out = []
    for rel in tqdm(
        inv.data_files, desc="validate", unit="file", disable=None if progress else True, leave=False
    ):
        table, damaged = read_rows(root / rel)
        if table is None:
            out.append(f"{rel}: {damaged}")
            continue
        schema_issues = schema_problems(rel, table.schema, info["features"])
        out += schema_issues
        if schema_issues:
            continue
        episode = table.column("episode_index").to_numpy()
        for index in sorted(set(episode.tolist())):
            rows = np.flatnonzero(episode == index)
            out += episode_value_problems(index, table.take(rows), info, names, limits)
    return out


def load_problems(root: Path, info: dict[str, Any]) -> list[str]:
    """Load with ``LeRobotDataset`` and read the first and last frame (decoding videos)."""

    if int(info["total_episodes"]) == 0:
        return ["the dataset has no saved episodes (LeRobotDataset cannot load an empty dataset)"]
    try:
        ds = load_dataset(root)
        for i in (0, len(ds) - 1):
            ds[i]
    except DatasetError as e:
        return [str(e)]
    except Exception as e:  # decoding failures inside lerobot/torchcodec, reported as a problem
        return [f"LeRobotDataset loads {root} but cannot read a frame ({type(e).__name__}: {e})"]
    if len(ds) != int(info["total_frames"]) or ds.num_episodes != int(info["total_episodes"]):
        return [
            f"LeRobotDataset sees {ds.num_episodes} episode(s) / {len(ds)} frame(s), info.json {info['total_episodes']} / {info['total_frames']}"
        ]
    return []
