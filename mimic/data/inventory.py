"""What is on disk in a dataset folder: the facts validation and repair both reason from.

:func:`take_inventory` reads only parquet footers, the episodes-meta tables and video packet
headers (no frame decoding), so it is fast enough to run before every resume. It finds:

* files that cannot be read (a parquet without footer: its writer was killed before ``close``; or
  one whose footer reads but whose rows do not decode: bytes damaged inside it);
* the episodes listed in readable episodes-meta files, with the files each one refers to;
* how many rows each data file holds per episode, how many frames each episode's video holds;
* leftovers of an interrupted episode: ``images/`` PNG staging, ``tmp*`` folders of the streaming
  video encoder, ``*.tmp`` files of an interrupted atomic write, mimic's ``.mimic-create``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

LEFTOVER_DIRS = {
    "images": "PNG staging of an interrupted episode",
    ".mimic-create": "an interrupted dataset creation",
}
QUARANTINE = ".mimic-quarantine"


@dataclass
class EpisodeEntry:
    """One row of the episodes-meta tables (``meta/episodes/*/*.parquet``)."""

    index: int  # episode_index
    length: int  # frames
    from_index: int  # dataset_from_index (global frame index of the first frame)
    to_index: int  # dataset_to_index (one past the last)
    tasks: list[str]
    meta_file: str  # the episodes-meta file holding this row (relative to the root)
    data_file: str  # the data parquet holding its frames (relative)
    videos: dict[str, tuple[str, float, float]]  # video key -> (file, from_timestamp s, to_timestamp s)
    stats: dict[str, dict[str, Any]]  # per-feature episode stats as stored


@dataclass
class Inventory:
    """Everything :func:`take_inventory` found (paths relative to the dataset root)."""

    root: Path
    unreadable: dict[str, str] = field(default_factory=dict)  # file -> why it cannot be read
    episodes: list[EpisodeEntry] = field(default_factory=list)  # sorted by index
    data_rows: dict[str, dict[int, int]] = field(default_factory=dict)  # data file -> {episode: rows}
    data_files: list[str] = field(default_factory=list)  # every readable data parquet
    meta_files: list[str] = field(default_factory=list)  # every readable episodes-meta parquet
    video_files: list[str] = field(default_factory=list)  # every .mp4 under videos/
    leftovers: dict[str, str] = field(default_factory=dict)  # file/folder -> what it is

    def video_frames(self, episode: EpisodeEntry, key: str, fps: float) -> int | None:
        """Frames of ``key`` in ``episode``'s time range (None when the file is missing/unreadable)."""
        rel, start, end = episode.videos[key]
        if rel not in self.video_files or rel in self.unreadable:
            return None
        return count_video_frames(self.root / rel, start, end, fps)


def _rel(root: Path, path: Path) -> str:
    return path.relative_to(root).as_posix()


def _read_parquet_footer(path: Path) -> str | None:
    """None if ``path`` is a complete parquet file, else why not."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        pq.read_metadata(path)
    except (pa.ArrowInvalid, OSError) as e:
        size = path.stat().st_size
        if size == 0:
            return "empty parquet file (its writer was killed before writing anything)"
        detail = "no valid footer" if "magic" in str(e) else str(e).splitlines()[0]
        if _ends_with_magic(path):  # closed by its writer: the footer's bytes were damaged since
            return f"damaged parquet ({size} bytes, {detail}): it was closed by its writer, its bytes changed since"
        return f"unreadable parquet ({size} bytes, {detail}: its writer was killed before closing it)"
    return None


def _ends_with_magic(path: Path) -> bool:
    """Whether ``path`` ends with parquet's ``PAR1`` (a writer killed before ``close`` leaves none)."""
    try:
        with open(path, "rb") as f:
            f.seek(-4, 2)
            return f.read(4) == b"PAR1"
    except OSError:
        return False


def read_rows(path: Path, columns: list[str] | None = None) -> tuple[Any, str | None]:
    """``(table, None)`` of a parquet file whose footer reads, or ``(None, why)`` when its rows do not
    decode (bytes damaged inside the file: the footer is intact, a column chunk is not)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        return pq.read_table(path, columns=columns), None
    except (pa.ArrowException, OSError, ValueError) as e:
        first = str(e).splitlines()[0] if str(e) else type(e).__name__
        return None, f"damaged parquet: its footer reads but its rows do not decode ({first})"


def video_size(path: Path) -> tuple[int, int] | None:
    """``(height, width)`` of the first video stream (None when unreadable)."""
    import av

    try:
        with av.open(str(path)) as container:
            ctx = container.streams.video[0].codec_context
            size = int(ctx.height), int(ctx.width)
    except (av.FFmpegError, IndexError, OSError):
        return None
    return size


def count_video_frames(path: Path, start_s: float, end_s: float, fps: float) -> int | None:
    """Video packets of the first video stream with ``start_s <= pts < end_s``, without decoding.

    None when the file is unreadable.
    """
    import av

    half = 0.5 / fps
    try:
        with av.open(str(path)) as container:
            stream = container.streams.video[0]
            time_base = stream.time_base
            if time_base is None:  # no timing: packets cannot be placed in the episode's range
                return None
            n = 0
            for packet in container.demux(stream):
                if packet.pts is None:
                    continue
                t = float(packet.pts * time_base)
                n += start_s - half <= t < end_s - half
    except (av.FFmpegError, IndexError, OSError):
        return None
    return n


def _episode_entries(root: Path, rel: str, info: dict[str, Any], video_keys: list[str]) -> list[EpisodeEntry]:
    data_path, video_path = info["data_path"], info.get("video_path")
    out = []
    table, _ = read_rows(root / rel)
    for row in [] if table is None else table.to_pylist():
        videos = {}
        for key in video_keys:
            if f"videos/{key}/chunk_index" in row and video_path:
                file = video_path.format(
                    video_key=key,
                    chunk_index=row[f"videos/{key}/chunk_index"],
                    file_index=row[f"videos/{key}/file_index"],
                )
                videos[key] = (
                    file,
                    float(row[f"videos/{key}/from_timestamp"]),
                    float(row[f"videos/{key}/to_timestamp"]),
                )
        stats: dict[str, dict[str, Any]] = {}
        for col, value in row.items():
            if col.startswith("stats/"):
                feat, _, stat = col[len("stats/") :].rpartition("/")
                stats.setdefault(feat, {})[stat] = value
        out.append(
            EpisodeEntry(
                index=int(row["episode_index"]),
                length=int(row["length"]),
                from_index=int(row["dataset_from_index"]),
                to_index=int(row["dataset_to_index"]),
                tasks=list(row.get("tasks") or []),
                meta_file=rel,
                data_file=data_path.format(
                    chunk_index=row["data/chunk_index"], file_index=row["data/file_index"]
                ),
                videos=videos,
                stats=stats,
            )
        )
    return out


def take_inventory(root: str | Path, info: dict[str, Any]) -> Inventory:
    """The :class:`Inventory` of ``root`` whose (readable) ``info.json`` is ``info``."""
    root = Path(root)
    inv = Inventory(root)
    video_keys = [k for k, ft in info["features"].items() if ft.get("dtype") == "video"]
    for rel in sorted(_rel(root, p) for p in (root / "meta" / "episodes").glob("*/*.parquet")):
        reason = _read_parquet_footer(root / rel) or read_rows(root / rel)[1]
        if reason:
            inv.unreadable[rel] = reason
            continue
        inv.meta_files.append(rel)
        inv.episodes += _episode_entries(root, rel, info, video_keys)
    inv.episodes.sort(key=lambda e: e.index)
    for rel in sorted(_rel(root, p) for p in (root / "data").glob("*/*.parquet")):
        reason = _read_parquet_footer(root / rel)
        if reason:
            inv.unreadable[rel] = reason
            continue
        table, reason = read_rows(root / rel, ["episode_index"])
        if table is None or reason:
            inv.unreadable[rel] = reason or "damaged parquet"
            continue
        inv.data_files.append(rel)
        indices, counts = _unique_counts(table.column("episode_index").to_numpy())
        inv.data_rows[rel] = dict(zip(indices, counts, strict=True))
    inv.video_files = sorted(_rel(root, p) for p in (root / "videos").glob("**/*.mp4"))
    for rel in list(inv.video_files):
        if (root / rel).stat().st_size == 0:
            inv.unreadable[rel] = "empty video file"
    _find_leftovers(root, inv)
    return inv


def _unique_counts(column: Any) -> tuple[list[int], list[int]]:
    import numpy as np

    indices, counts = np.unique(np.asarray(column), return_counts=True)
    return [int(i) for i in indices], [int(c) for c in counts]


def _find_leftovers(root: Path, inv: Inventory) -> None:
    for name, what in LEFTOVER_DIRS.items():
        if (root / name).exists():
            inv.leftovers[name] = what
    for path in sorted(root.glob("tmp*")):
        if path.is_dir():
            inv.leftovers[_rel(root, path)] = "temporary folder of the video encoder (an interrupted episode)"
    for path in sorted(root.glob("meta/**/*.tmp")):
        inv.leftovers[_rel(root, path)] = "half-written temporary file of an interrupted atomic write"


def unreferenced_files(inv: Inventory, episodes: list[EpisodeEntry]) -> list[str]:
    """Readable data, episodes-meta and video files that none of ``episodes`` refers to."""
    used = {e.data_file for e in episodes} | {e.meta_file for e in episodes}
    used |= {v[0] for e in episodes for v in e.videos.values()}
    files = [*inv.data_files, *inv.meta_files, *inv.video_files]
    return [rel for rel in files if rel not in used and rel not in inv.unreadable]
