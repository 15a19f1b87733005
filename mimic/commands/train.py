"""`mimic train`: train a policy or model; the second word picks the plug-in (see `mimic.plugins.TRAINERS`).

One trainer per ``--out`` folder: the command holds the folder's lock (:class:`mimic.data.lock.DatasetLock`,
``OUT/.mimic.lock``) while the plug-in runs, so a second trainer into the same folder is refused
with a message naming the first one's pid instead of overwriting its checkpoint. A run that fails
before it saved anything removes the folder it created.
"""

from __future__ import annotations

import argparse
import contextlib
import shutil
from collections.abc import Sequence
from pathlib import Path

from mimic.commands.plugins import add_plugin_subparsers, run_plugin
from mimic.data.lock import LOCK_NAME, DatasetLock
from mimic.plugins import TRAINERS


def add_arguments(parser: argparse.ArgumentParser, argv: Sequence[str]) -> None:
    add_plugin_subparsers(parser, TRAINERS, "policy", argv)


def run(args: argparse.Namespace) -> int:
    out = getattr(args, "out", None)
    if not isinstance(out, Path):
        return run_plugin(args)
    made = not out.exists()
    try:
        with DatasetLock(out, f"training {args.policy}", what="checkpoint"):
            return run_plugin(args)
    finally:
        if made:
            _remove_if_only_lock(out)


def _remove_if_only_lock(out: Path) -> None:
    """Remove ``out`` (created by this run) when the run left nothing in it but the lock file."""
    with contextlib.suppress(OSError):
        if [p.name for p in out.iterdir()] == [LOCK_NAME]:
            shutil.rmtree(out)
