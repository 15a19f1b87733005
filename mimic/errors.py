"""One exception hierarchy for mimic.

Every error a user can cause (bad path, bad key, bad value) is a :class:`MimicError`; the CLI
prints its message and exits with :attr:`MimicError.exit_code` instead of a traceback. Messages
name the file, key, episode or value and say what was expected.
"""

from __future__ import annotations

import contextlib
import errno
import resource
import shutil
from collections.abc import Iterable
from pathlib import Path


class MimicError(Exception):
    """Base class of every error mimic raises on purpose."""

    exit_code: int = 2


class UnknownNameError(MimicError, KeyError):
    """A name (kind, robot, policy, camera, ...) that is not registered."""

    def __init__(self, what: str, name: str, known: Iterable[str]) -> None:
        self.what, self.name, self.known = what, name, sorted(known)
        super().__init__(f"unknown {what} {name!r}; known: {', '.join(self.known) or '(none)'}")

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


class ConfigError(MimicError, ValueError):
    """A TOML recipe or config value that is unknown, ill-typed or out of range."""


class DatasetError(MimicError):
    """A dataset folder that is missing, malformed or inconsistent."""


class ValidationError(DatasetError):
    """Every problem found in one record/dataset, reported together."""

    def __init__(self, subject: str, problems: list[str]) -> None:
        self.subject, self.problems = subject, list(problems)
        lines = "\n".join(f"  - {p}" for p in self.problems)
        super().__init__(f"{subject}: {len(self.problems)} problem(s)\n{lines}")


class EpisodeIndexError(MimicError, IndexError):
    """An episode index outside the dataset."""

    def __init__(self, index: int, n_episodes: int, path: object) -> None:
        valid = f"0..{n_episodes - 1}" if n_episodes else "none (the dataset is empty)"
        super().__init__(f"episode {index} is out of range for {path}: valid episodes are {valid}")


class CheckpointError(MimicError):
    """A policy checkpoint with missing, extra or mis-shaped tensors, or a bad config."""


class ObservationError(MimicError, KeyError):
    """An observation handed to a policy that lacks a feature key or has the wrong shape."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


class SimulationError(MimicError):
    """A simulator failure that a caller may recover from (unstable physics, bad state size)."""


class SolverError(MimicError, ArithmeticError):
    """A numerical solver failure (non-PD matrix, diverging dual); the message carries the numbers."""


class LockError(MimicError):
    """Another process holds the lock of a dataset."""


#: errno values of a write that failed for want of room: no space left, file too large, quota
DISK_FULL_ERRNOS = (errno.ENOSPC, errno.EFBIG, errno.EDQUOT)
_DISK_FULL_TEXT = ("no space left on device", "file too large", "disk quota exceeded")


def disk_full_cause(exc: BaseException | None) -> OSError | None:
    """The ``OSError`` (ENOSPC, EFBIG or EDQUOT) behind ``exc`` (itself, a cause or a context), if any.

    Libraries that wrap the error (pyarrow, safetensors, rerun) often keep only its text ("File too
    large (os error 27)"), which is matched too and returned as an ``OSError`` with that text.
    """
    seen: set[int] = set()
    while exc is not None and id(exc) not in seen:
        seen.add(id(exc))
        if isinstance(exc, OSError) and exc.errno in DISK_FULL_ERRNOS:
            return exc
        text = str(exc).lower()
        for code, phrase in zip(DISK_FULL_ERRNOS, _DISK_FULL_TEXT, strict=True):
            if phrase in text or f"os error {code})" in text:
                return OSError(code, str(exc))
        exc = exc.__cause__ or exc.__context__
    return None


def room_left(path: object) -> str:
    """What limits writing under ``path``: the free space of its file system and the process's file-size limit."""
    where = Path(str(path))
    while not where.exists() and where != where.parent:
        where = where.parent
    parts = []
    with contextlib.suppress(OSError):
        parts.append(f"{shutil.disk_usage(where).free:,} bytes free on its file system")
    soft, _ = resource.getrlimit(resource.RLIMIT_FSIZE)
    if soft != resource.RLIM_INFINITY:
        parts.append(f"the process's file-size limit is {soft:,} bytes")
    return "; ".join(parts)


class WriteFailedError(MimicError):
    """A write that failed for want of room (disk full, file-size limit, quota), naming the file.

    The command stops: what it had written before is left as it was (datasets keep their complete
    episodes, checkpoints their last whole save), and its ``run.json`` says ``failed``.
    """

    exit_code = 1

    def __init__(self, path: object, reason: str) -> None:
        self.path, self.reason = path, reason
        room = room_left(path) if path is not None else ""
        where = f"cannot write {path}" if path is not None else "a write failed"
        super().__init__(f"{where}: {reason}" + (f" ({room})" if room else ""))

    @classmethod
    def from_os_error(cls, e: OSError, path: object = None) -> WriteFailedError:
        """From an ``OSError`` (its ``filename`` when it has one, else ``path``)."""
        reason = e.strerror or str(e)
        return cls(e.filename if e.filename is not None else path, reason)
