"""The dataset manifest of push/pull (``mimic-manifest.json``) and how a local folder compares to one.

The manifest lists every pushed file's POSIX path relative to the dataset root, its size and its
SHA-256; :func:`parse_manifest` refuses unsafe or malformed entries, listing every problem. A pull
target is checked against a manifest before anything is written (:func:`prepare_target`): it must
be empty, a completed or interrupted pull of the same manifest (``mimic-pull.json.part`` records
which while a pull runs), or hold only files that verify; anything else is another dataset, refused
naming both, or with ``force`` moved aside (never deleted).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import time
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import Any

from tqdm import tqdm

from mimic.data.lock import LOCK_NAME, DatasetLock
from mimic.errors import DatasetError, ValidationError

MANIFEST = "mimic-manifest.json"
MANIFEST_FORMAT = "mimic-manifest"
MANIFEST_VERSION = 1
INFO = "meta/info.json"
CHUNK = 1 << 20  # bytes read/written per step
SKIP_DIRS = (
    "images",  # LeRobot's PNG staging folder (push_to_hub skips it as well)
    ".mimic-quarantine",  # what `mimic dataset repair` moved aside: local evidence, not the dataset
)
SKIP_SUFFIXES = (".part", ".tmp", ".lock")
PULL_MARKER = "mimic-pull.json.part"  # in the target while a pull is under way: source + manifest hash
_SHA256 = re.compile(r"^[0-9a-f]{64}$")


@dataclass(frozen=True)
class FileEntry:
    """One manifest line: ``path`` relative to the dataset root (POSIX), ``size`` in bytes."""

    path: str
    size: int
    sha256: str


def hash_into(h: Any, path: Path, bar: tqdm | None = None) -> Any:
    """Feed the bytes of ``path`` into the hash object ``h`` (chunked); returns ``h``."""
    with open(path, "rb") as f:
        while chunk := f.read(CHUNK):
            h.update(chunk)
            if bar is not None:
                bar.update(len(chunk))
    return h


def sha256_file(path: Path, bar: tqdm | None = None) -> str:
    """Hex SHA-256 of the file at ``path``."""
    return hash_into(hashlib.sha256(), path, bar).hexdigest()


def _pushed_files(root: Path) -> list[Path]:
    files = []
    for p in sorted(root.rglob("*")):
        rel = p.relative_to(root)
        if (
            not p.is_file()
            or rel.parts[0] in SKIP_DIRS
            or p.name.endswith(SKIP_SUFFIXES)
            or str(rel) == MANIFEST
        ):
            continue
        files.append(p)
    return files


def build_manifest(root: Path, progress: bool = True) -> list[FileEntry]:
    """Every file of the dataset at ``root`` (except staging/temporary files) with size and SHA-256."""
    files = _pushed_files(root)
    total = sum(p.stat().st_size for p in files)
    with tqdm(total=total, unit="B", unit_scale=True, desc="hash", disable=not progress) as bar:
        return [
            FileEntry(p.relative_to(root).as_posix(), p.stat().st_size, sha256_file(p, bar)) for p in files
        ]


def manifest_json(entries: list[FileEntry], root: Path) -> bytes:
    info = json.loads((root / INFO).read_text())
    doc = {
        "format": MANIFEST_FORMAT,
        "version": MANIFEST_VERSION,
        "codebase_version": info.get("codebase_version"),
        "total_bytes": sum(e.size for e in entries),
        "files": [e.__dict__ for e in entries],
    }
    return (json.dumps(doc, indent=1) + "\n").encode()


def _path_problems(path: object, root: Path) -> list[str]:
    if not isinstance(path, str) or not path:
        return [f"path {path!r} is not a non-empty string"]
    pure = PurePosixPath(path)
    if "\\" in path or pure.is_absolute() or re.match(r"^[A-Za-z]:", path):
        return [f"path {path!r} is absolute or not a POSIX relative path"]
    if any(part in ("", ".", "..") for part in path.split("/")):
        return [f"path {path!r} contains '..', '.' or an empty part"]
    if path == MANIFEST or path.endswith(".part"):
        return [f"path {path!r} is reserved"]
    root_r = root.resolve()
    node = root
    for part in pure.parts:
        node = node / part
        if node.is_symlink():
            return [f"path {path!r} goes through the symlink {node}"]
    if not (root / path).resolve().is_relative_to(root_r):
        return [f"path {path!r} lands outside {root}"]
    return []


def parse_manifest(raw: bytes, root: Path, where: str) -> list[FileEntry]:
    """Validate a manifest against the target ``root``; every problem is reported at once."""
    try:
        doc = json.loads(raw)
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise DatasetError(f"{where}: not valid JSON: {e}") from e
    if (
        not isinstance(doc, dict)
        or doc.get("format") != MANIFEST_FORMAT
        or not isinstance(doc.get("files"), list)
    ):
        raise DatasetError(
            f"{where}: not a mimic manifest (expected format {MANIFEST_FORMAT!r} and a 'files' list)"
        )
    if doc.get("version") != MANIFEST_VERSION:
        raise DatasetError(
            f"{where}: manifest version {doc.get('version')!r}; this mimic reads {MANIFEST_VERSION}"
        )
    problems, entries, seen = [], [], set()
    for i, item in enumerate(doc["files"]):
        if not isinstance(item, dict):
            problems.append(f"files[{i}] is not an object")
            continue
        path, size, sha = item.get("path"), item.get("size"), item.get("sha256")
        errs = _path_problems(path, root)
        if not isinstance(size, int) or isinstance(size, bool) or size < 0:
            errs.append(f"files[{i}] ({path!r}): size {size!r} is not a byte count >= 0")
        if not isinstance(sha, str) or not _SHA256.match(sha):
            errs.append(f"files[{i}] ({path!r}): sha256 {sha!r} is not 64 lower-case hex digits")
        if path in seen:
            errs.append(f"path {path!r} is listed twice")
        seen.add(path)
        problems += errs
        # no problems means the checks above held; the isinstance tests restate them for the types
        if not errs and isinstance(path, str) and isinstance(size, int) and isinstance(sha, str):
            entries.append(FileEntry(path, size, sha))
    if INFO not in seen:
        problems.append(f"the manifest lists no {INFO}: what it describes is not a LeRobot dataset")
    if problems:
        raise ValidationError(f"{where}: refused", problems)
    return entries


# -- push -------------------------------------------------------------------------------------


def is_intact(path: Path, e: FileEntry) -> bool:
    return path.is_file() and path.stat().st_size == e.size and sha256_file(path) == e.sha256


def _manifest_digest(raw: bytes) -> str:
    return hashlib.sha256(raw).hexdigest()


def write_pull_marker(root: Path, src: str, raw: bytes) -> None:
    """Record which manifest this folder is being pulled from, so a resumed pull recognises it."""
    tmp = root / (PULL_MARKER + ".tmp")
    tmp.write_text(json.dumps({"source": src, "manifest_sha256": _manifest_digest(raw)}))
    os.replace(tmp, root / PULL_MARKER)


def _marker_digest(root: Path) -> str | None:
    try:
        doc = json.loads((root / PULL_MARKER).read_text())
    except (OSError, json.JSONDecodeError):
        return None
    return doc.get("manifest_sha256") if isinstance(doc, dict) else None


def prepare_target(root: Path, entries: list[FileEntry], raw: bytes, src: str, force: bool) -> str | None:
    """Refuse (or with ``force`` move aside) a target that holds anything but this dataset.

    Returns where the old folder was moved, or ``None``. Nothing in ``root`` is written or
    removed when the pull is refused.
    """
    if not root.exists():
        return None
    if not root.is_dir():
        raise DatasetError(f"cannot pull {src} into {root}: it is a file, not a folder")
    problems = _target_problems(root, entries, raw)
    if not problems:
        return None
    if force:
        return str(_move_aside(root))
    raise DatasetError(
        f"cannot pull {src} into {root}: {root} holds a different dataset ({_describe_local(root)}); "
        f"{'; '.join(problems)}. Nothing was changed. Pull into an empty folder, or pass --force to "
        f"move {root} aside to {root.name}.replaced-<time> first"
    )


def _target_problems(root: Path, entries: list[FileEntry], raw: bytes) -> list[str]:
    """Why ``root`` is not (a complete or interrupted pull of) the manifest ``raw``; empty if it is."""

    present = [
        p.relative_to(root).as_posix()
        for p in sorted(root.rglob("*"))
        if (p.is_file() or p.is_symlink()) and p.name != LOCK_NAME
    ]
    if not present:
        return []
    digest = _manifest_digest(raw)
    local_manifest = root / MANIFEST
    if _marker_digest(root) == digest or (local_manifest.is_file() and local_manifest.read_bytes() == raw):
        return []  # an interrupted or completed pull of exactly this manifest: resume / re-verify
    by_path = {e.path: e for e in entries}
    foreign, differing = [], []
    for rel in present:
        if rel in (MANIFEST, PULL_MARKER):
            differing.append(rel)  # a pull of another manifest (another dataset or version)
        elif rel.endswith(".part") and rel[: -len(".part")] in by_path:
            continue  # a download in progress: continued or fetched again, always verified
        elif rel not in by_path:
            foreign.append(rel)
        elif not is_intact(root / rel, by_path[rel]):
            differing.append(rel)
    out = []
    if differing:
        out.append(f"{len(differing)} file(s) differ from the source's manifest ({_shown(differing)})")
    if foreign:
        out.append(f"{len(foreign)} file(s) are not in the manifest ({_shown(foreign)})")
    return out


def _shown(paths: list[str], n: int = 5) -> str:
    return ", ".join(paths[:n]) + (f" and {len(paths) - n} more" if len(paths) > n else "")


def _describe_local(root: Path) -> str:
    """A short description of what ``root`` holds, for the refusal message."""
    info = root / INFO
    if not info.is_file():
        info = root / (INFO + ".part")
    try:
        doc = json.loads(info.read_text())
    except (OSError, json.JSONDecodeError):
        n = sum(1 for p in root.rglob("*") if p.is_file())
        return f"{n} file(s), no readable {INFO}"
    return (
        f"LeRobot {doc.get('codebase_version', '?')}, {doc.get('total_episodes', '?')} episode(s), "
        f"{doc.get('total_frames', '?')} frame(s), robot {doc.get('robot_type') or 'none'}"
    )


def _move_aside(root: Path) -> Path:
    """Rename ``root`` to a fresh ``<name>.replaced-<time>[-k]`` sibling while holding its lock."""

    stamp = time.strftime("%Y%m%d-%H%M%S")
    aside = root.with_name(f"{root.name}.replaced-{stamp}")
    k = 1
    while aside.exists():
        aside, k = root.with_name(f"{root.name}.replaced-{stamp}-{k}"), k + 1
    with DatasetLock(root, "moving aside before a pull"):  # refuse if a recorder is writing it
        os.replace(root, aside)
    return aside
