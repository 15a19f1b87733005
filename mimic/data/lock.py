"""One writer per dataset (or checkpoint folder): an ``fcntl`` lock on ``DIR/.mimic.lock``.

The lock is an exclusive, non-blocking ``flock`` on the file; the file holds the holder's pid, what
it is doing and since when (JSON), so that a second writer can say who is in the way. The kernel
drops a ``flock`` when its process dies (also on ``kill -9``), so a lock file left behind by a dead
process is simply taken over; :attr:`DatasetLock.took_over` then names the dead holder's pid.
The file itself is never deleted (deleting a lock file races with a process that has it open).
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import time
from pathlib import Path
from typing import Any

from mimic.errors import DatasetError, LockError

LOCK_NAME = ".mimic.lock"


def pid_alive(pid: int) -> bool:
    """Whether process ``pid`` exists (one owned by another user counts)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    return True


def _read_holder(fd: int) -> dict[str, Any]:
    os.lseek(fd, 0, os.SEEK_SET)
    raw = os.read(fd, 4096).decode(errors="replace")
    try:
        data = json.loads(raw)
    except json.JSONDecodeError:
        return {}
    return data if isinstance(data, dict) else {}


class DatasetLock:
    """Exclusive lock of one dataset folder; a context manager (``with DatasetLock(root, "record"):``)."""

    def __init__(self, root: str | Path, purpose: str = "writing", what: str = "dataset") -> None:
        self.root = Path(root)
        self.what = what  # "dataset", "checkpoint": what the folder holds, for the messages
        self.path = self.root / LOCK_NAME
        self.purpose = purpose  # shown to a second process that finds the lock taken
        self.took_over: int | None = None  # pid of a dead process whose lock file was taken over
        self._fd: int | None = None

    def acquire(self) -> DatasetLock:
        """Take the lock or raise :class:`LockError` naming the holder's pid."""
        if self._fd is not None:
            return self
        if self.root.exists() and not self.root.is_dir():
            raise DatasetError(
                f"{self.root} is a file, not a {self.what} folder; name a folder (new or existing)"
            )
        try:
            self.root.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise DatasetError(f"cannot create the {self.what} folder {self.root}: {e.strerror}") from None
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _read_holder(fd)
            os.close(fd)
            pid = holder.get("pid", "unknown")
            what = holder.get("purpose", "writing")
            since = holder.get("since", "an unknown time")
            raise LockError(
                f"{self.root} is locked by another mimic process (pid {pid}, {what} since {since}; "
                f"lock file {self.path}); wait for it to finish or stop it first"
            ) from None
        previous = _read_holder(fd).get("pid")
        if isinstance(previous, int) and previous != os.getpid() and not pid_alive(previous):
            self.took_over = previous
        record = {"pid": os.getpid(), "purpose": self.purpose, "since": time.strftime("%Y-%m-%d %H:%M:%S")}
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps(record).encode(), 0)
        self._fd = fd
        return self

    def release(self) -> None:
        """Give the lock up (idempotent); the file stays, emptied."""
        if self._fd is None:
            return
        with contextlib.suppress(OSError):
            os.ftruncate(self._fd, 0)
        fcntl.flock(self._fd, fcntl.LOCK_UN)
        os.close(self._fd)
        self._fd = None

    @property
    def held(self) -> bool:
        return self._fd is not None

    def __enter__(self) -> DatasetLock:
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()
