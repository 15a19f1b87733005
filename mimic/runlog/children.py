"""Child processes that never outlive the mimic command that started them.

Two ways a child could be left behind: the parent is stopped by a signal whose default action ends
it at once (SIGTERM, SIGHUP: no ``finally`` runs, so nothing stops the child), or the parent dies by
``kill -9``. :func:`stop_children_on_signals` turns SIGTERM and SIGHUP into a :class:`Terminated`
exception in the main thread, so the code that started a child stops it on the way out; and every
child started through :func:`popen` / :func:`run` asks the kernel (Linux ``PR_SET_DEATHSIG``) for a
SIGTERM when its parent dies, which covers ``kill -9``.
"""

from __future__ import annotations

import ctypes
import signal
import subprocess
import sys
import threading
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import Any

PR_SET_DEATHSIG = 1  # <linux/prctl.h>
STOP_SIGNALS = (signal.SIGTERM, signal.SIGHUP)


class Terminated(SystemExit):
    """The command was asked to stop by SIGTERM/SIGHUP; exits with status 128 + signal number."""

    def __init__(self, signum: int) -> None:
        self.signum = signum
        super().__init__(128 + signum)


def _die_with_parent() -> None:
    """``preexec_fn`` of every child: SIGTERM to the child when this process dies (Linux)."""
    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(PR_SET_DEATHSIG, int(signal.SIGTERM), 0, 0, 0)


def _preexec() -> dict[str, Any]:
    return {"preexec_fn": _die_with_parent} if sys.platform.startswith("linux") else {}


def popen(cmd: Sequence[str], **kwargs: Any) -> subprocess.Popen:
    """``subprocess.Popen(cmd, **kwargs)`` for a child that dies with this process."""
    return subprocess.Popen(list(cmd), **_preexec(), **kwargs)


def run(cmd: Sequence[str], **kwargs: Any) -> subprocess.CompletedProcess:
    """``subprocess.run(cmd, **kwargs)`` for a child that dies with this process (killed if we are stopped)."""
    return subprocess.run(list(cmd), **_preexec(), **kwargs)


def stop(proc: subprocess.Popen, timeout_s: float = 10.0) -> None:
    """Terminate ``proc`` (SIGTERM, then SIGKILL after ``timeout_s``) and reap it."""
    if proc.poll() is not None:
        return
    proc.terminate()
    try:
        proc.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def _raise_terminated(signum: int, frame: object) -> None:
    raise Terminated(signum)


@contextmanager
def stop_children_on_signals() -> Iterator[None]:
    """Inside the block SIGTERM and SIGHUP raise :class:`Terminated` (main thread only; elsewhere a no-op)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.signal(s, _raise_terminated) for s in STOP_SIGNALS}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
