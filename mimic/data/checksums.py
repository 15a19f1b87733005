"""SHA-256 of every data, episodes-meta and video file of a dataset, recorded at save, verified on demand.

A parquet file whose bytes change after it was written (a disk error, a stray write, an edit by
hand) can still have a valid footer and decode to plausible numbers, and a damaged MP4 can still
have every packet header: only a checksum tells. The
recorder (and repair) call :func:`record_checksums` after every checkpoint: files not yet listed
in ``meta/mimic_checksums.json`` are hashed and added, files that no longer exist are dropped.
Files of a saved episode never change afterwards (the recorder reopens LeRobot's writer for every
episode, so every episode gets new data, episodes-meta and video files), so the hash of each file
is taken once. ``mimic dataset validate --deep`` runs :func:`checksum_problems`. A dataset written
by something else (plain LeRobot, which appends episodes to the latest files) has no checksums.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

CHECKSUMS = "meta/mimic_checksums.json"
PATTERNS = ("data/*/*.parquet", "meta/episodes/*/*.parquet", "videos/*/*/*.mp4")
_BLOCK = 1 << 20


def sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while block := f.read(_BLOCK):
            h.update(block)
    return h.hexdigest()


def read_checksums(root: Path) -> dict[str, dict[str, int | str]]:
    """``{relative path: {"sha256": hex, "size": bytes}}`` as recorded (empty when none were)."""
    path = Path(root) / CHECKSUMS
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        return {}
    except (OSError, json.JSONDecodeError):
        return {}
    return data.get("files", {}) if isinstance(data, dict) else {}


def _saved_files(root: Path) -> list[str]:
    return sorted(p.relative_to(root).as_posix() for pattern in PATTERNS for p in root.glob(pattern))


def updated_checksums(root: str | Path) -> dict[str, dict[str, int | str]]:
    """The recorded checksums plus those of files not listed yet, less the files that are gone."""
    root = Path(root)
    old = read_checksums(root)
    files = _saved_files(root)
    return {
        rel: old[rel]
        if rel in old
        else {"sha256": sha256_file(root / rel), "size": (root / rel).stat().st_size}
        for rel in files
    }


def checksums_text(files: dict[str, dict[str, int | str]]) -> str:
    return json.dumps({"algorithm": "sha256", "files": files}, indent=1, sort_keys=True)


def checksum_problems(root: str | Path) -> tuple[list[str], int]:
    """Files whose bytes differ from what was recorded at save; also how many files were verified."""
    root = Path(root)
    out = []
    recorded = read_checksums(root)
    for rel, want in sorted(recorded.items()):
        path = root / rel
        if not path.is_file():
            continue  # a missing file is reported by the count checks
        size = path.stat().st_size
        if size != want.get("size"):
            out.append(
                f"{rel}: {size} bytes, {want.get('size')} when it was saved (changed after it was written)"
            )
            continue
        got = sha256_file(path)
        if got != want.get("sha256"):
            out.append(
                f"{rel}: SHA-256 {got[:16]}… differs from {str(want.get('sha256'))[:16]}… recorded when it "
                "was saved (its bytes changed after it was written: disk corruption or an outside edit)"
            )
    return out, len(recorded)
