"""The run log: every mimic command logs to rerun (.rrd) and MCAP together, plus a JSON manifest.

``RunLog`` writes; ``read_mcap`` reads an MCAP back (also one cut short by ``kill -9``);
``run_status`` reads a run folder's status (``crashed`` for a killed run); ``blueprints`` holds the
default rerun views. Importing this package is cheap: rerun is imported on first use.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from mimic.runlog.manifest import read_manifest, run_status

if TYPE_CHECKING:
    from mimic.runlog.reader import McapContents, read_mcap
    from mimic.runlog.runlog import RunLog, recordings_root

__all__ = ["McapContents", "RunLog", "read_manifest", "read_mcap", "recordings_root", "run_status"]

_LAZY = {
    "RunLog": "mimic.runlog.runlog",
    "recordings_root": "mimic.runlog.runlog",
    "read_mcap": "mimic.runlog.reader",
    "McapContents": "mimic.runlog.reader",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'mimic.runlog' has no attribute {name!r}")
