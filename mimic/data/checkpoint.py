"""The last consistent state of a dataset's metadata: ``meta/mimic_checkpoint.json``.

The recorder writes it after every saved episode (all LeRobot writers closed), and
:mod:`mimic.data.repair` restores a crashed dataset to it; both, and the metadata rebuild after a
stock ``lerobot-edit-dataset``, write files through :func:`atomic_write_text`.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from mimic.data.checksums import CHECKSUMS, checksums_text, updated_checksums

CHECKPOINT = "meta/mimic_checkpoint.json"


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` so that a crash leaves either the old or the new file."""
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def write_checkpoint(root: Path) -> None:
    """Record the current (consistent) metadata of ``root`` in ``meta/mimic_checkpoint.json``, and the
    SHA-256 of parquet files saved since the last checkpoint in ``meta/mimic_checksums.json``."""
    import pandas as pd

    meta = root / "meta"
    stats_path = meta / "stats.json"
    tasks_path = meta / "tasks.parquet"
    tasks = pd.read_parquet(tasks_path) if tasks_path.is_file() else None
    checkpoint = {
        "info": json.loads((meta / "info.json").read_text()),
        "stats": json.loads(stats_path.read_text()) if stats_path.is_file() else None,
        "tasks": [] if tasks is None else [str(t) for t in tasks.sort_values("task_index").index],
    }
    atomic_write_text(root / CHECKPOINT, json.dumps(checkpoint))
    atomic_write_text(root / CHECKSUMS, checksums_text(updated_checksums(root)))
