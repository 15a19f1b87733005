"""The recorder's scratch folders for episode videos being encoded, and the removal of stale ones.

A recorder encodes the videos of the episode in progress into ``$TMPDIR/mimic-encoder-<pid>-*/``
(outside the dataset, so a killed recording leaves the dataset whole) and removes the folder when
it closes. A recording killed with ``kill -9`` cannot remove its own: the next recorder to start
removes every such folder whose process is gone (on this host, by the pid in the name).
"""

from __future__ import annotations

import os
import re
import shutil
import tempfile
from pathlib import Path

from mimic.runlog.manifest import pid_alive

PREFIX = "mimic-encoder-"
_NAME = re.compile(rf"^{PREFIX}(\d+)-")


def remove_stale_scratch(where: Path | None = None) -> list[Path]:
    """Remove the scratch folders under ``where`` (default the temp folder) of processes no longer running."""
    base = Path(where or tempfile.gettempdir())
    removed: list[Path] = []
    try:
        entries = list(base.iterdir())
    except OSError:
        return removed
    for entry in entries:
        m = _NAME.match(entry.name)
        if m is None or not entry.is_dir() or entry.is_symlink():
            continue
        pid = int(m[1])
        if pid == os.getpid() or pid_alive(pid):
            continue
        shutil.rmtree(entry, ignore_errors=True)
        if not entry.exists():
            removed.append(entry)
    return removed


def new_scratch_dir() -> Path:
    """A fresh scratch folder of this process (after removing those of processes that are gone)."""
    remove_stale_scratch()
    return Path(tempfile.mkdtemp(prefix=f"{PREFIX}{os.getpid()}-"))
