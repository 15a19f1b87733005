"""``run.json``: what ran, with what, where, and how it ended; and reading it back.

The manifest is written when the run starts (``status: "running"``, with the process id) and
rewritten atomically (temporary file + ``os.replace``) when it ends with ``"ok"``, ``"error"``,
``"interrupted"`` or ``"failed"`` (a write failed for want of room: disk full, file-size limit,
quota; ``error`` names the file). On a disk too full for the temporary file the manifest is
rewritten in place instead (:func:`write_manifest`). A manifest still saying ``"running"`` whose process is gone belongs to a run that
was killed: :func:`run_status` reports it as ``"crashed"``.
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import errno
import json
import os
import platform
import socket
import subprocess
import sys
from importlib import metadata
from pathlib import Path
from typing import Any

STATUSES = ("running", "ok", "error", "interrupted", "failed", "crashed")

#: distributions whose versions every run records (absent ones are recorded as null)
PACKAGES = (
    "mimic",
    "rerun-sdk",
    "mcap",
    "lerobot",
    "robosuite",
    "mujoco",
    "pin",
    "torch",
    "torchrl",
    "numpy",
    "opencv-python-headless",
    "scikit-learn",
)


def package_versions(names: tuple[str, ...] = PACKAGES) -> dict[str, str | None]:
    """Installed versions by distribution name (no imports: read from the package metadata)."""
    out: dict[str, str | None] = {}
    for name in names:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def git_state(where: Path | None = None) -> dict[str, Any]:
    """``{"commit": sha | None, "dirty": bool | None}`` of the git checkout holding mimic's source."""
    where = where or Path(__file__).resolve().parents[2]
    try:
        sha = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=where, capture_output=True, text=True, timeout=5, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            # no optional locks: never take .git/index.lock (other processes may be committing)
            ["git", "--no-optional-locks", "status", "--porcelain", "--untracked-files=no"],
            cwd=where,
            capture_output=True,
            text=True,
            timeout=5,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}
    return {"commit": sha, "dirty": bool(dirty)}


def host_info() -> dict[str, Any]:
    """Host name, OS, Python and CPU count of the machine the run is on."""
    return {
        "hostname": socket.gethostname(),
        "platform": platform.platform(),
        "python": sys.version.split()[0],
        "cpu_count": os.cpu_count(),
    }


def now_iso() -> str:
    """The current UTC time as ISO 8601 with microseconds."""
    return dt.datetime.now(dt.UTC).isoformat(timespec="microseconds")


def to_jsonable(value: Any) -> Any:
    """Configs and summaries as JSON: dataclasses as dicts, paths and unknown objects as strings."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return to_jsonable(dataclasses.asdict(value))
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if hasattr(value, "tolist"):  # numpy scalars / arrays
        return value.tolist()
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    return str(value)


def write_atomic(path: Path, doc: dict[str, Any]) -> None:
    """Write ``doc`` as JSON to ``path`` so that a reader sees the old or the new file, never half."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "w") as f:
            json.dump(doc, f, indent=2, allow_nan=True)
            f.write("\n")
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_manifest(path: Path, doc: dict[str, Any]) -> None:
    """:func:`write_atomic`, and where the disk has no room for the temporary copy, ``doc`` written
    over the existing file in place (compact JSON: the blocks it holds are reused)."""
    try:
        write_atomic(path, doc)
    except OSError as e:
        if e.errno not in (errno.ENOSPC, errno.EFBIG, errno.EDQUOT) or not path.exists():
            raise
        data = json.dumps(doc, separators=(",", ":"), allow_nan=True).encode() + b"\n"
        with open(path, "r+b") as f:
            f.write(data)
            f.truncate(len(data))
            f.flush()
            os.fsync(f.fileno())


def pid_alive(pid: int | None, host: str | None = None) -> bool:
    """Whether process ``pid`` exists on this host (a run from another host counts as alive)."""
    if host is not None and host != socket.gethostname():
        return True
    if not pid:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:  # a zombie (killed, not yet reaped by its parent) is gone for our purposes
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        return state != "Z"
    except (OSError, IndexError):
        return True


def read_manifest(run_dir: Path) -> dict[str, Any]:
    """The parsed ``run.json`` of ``run_dir``; a missing or malformed file raises ``FileNotFoundError``/``ValueError``."""
    path = Path(run_dir) / "run.json"
    with open(path) as f:
        doc = json.load(f)
    if not isinstance(doc, dict) or "status" not in doc:
        raise ValueError(f"{path}: not a mimic run manifest (no 'status' key)")
    return doc


def run_status(run_dir: Path, *, update: bool = False) -> str:
    """The run's status: ``ok``/``error``/``interrupted``, ``running`` if its process lives, else ``crashed``.

    With ``update=True`` a crashed run's ``run.json`` is rewritten with ``status: "crashed"`` (and
    ``crash_detected_at``), so that later readers need not check the process again.
    """
    doc = read_manifest(run_dir)
    status = doc["status"]
    if status == "running" and not pid_alive(doc.get("pid"), doc.get("host", {}).get("hostname")):
        status = "crashed"
        if update:
            doc.update(
                status="crashed",
                crash_detected_at=now_iso(),
                error="process ended without closing the run log",
            )
            write_atomic(Path(run_dir) / "run.json", doc)
    return status
