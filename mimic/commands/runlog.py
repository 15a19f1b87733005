"""`mimic runlog recover RUN...`: make a killed run's run.mcap and run.rrd complete files.

RUN is a run folder or ``latest``. The killed files are kept beside the rewritten ones as
``run.killed.mcap`` / ``run.killed.rrd`` (see :mod:`mimic.runlog.recover`). This command writes
no run log of its own.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

from mimic.runlog.recover import recover_run
from mimic.runlog.runlog import recordings_root
from mimic.runlog.viewer import latest_run


def add_arguments(parser: argparse.ArgumentParser, argv: Sequence[str]) -> None:
    sub = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    p = sub.add_parser("recover", help="rewrite a killed run's run.mcap and run.rrd into complete files")
    p.add_argument("runs", nargs="+", metavar="RUN", help="run folder(s), or 'latest'")


def run(args: argparse.Namespace) -> int:

    for arg in args.runs:
        run_dir = latest_run(recordings_root()) if arg == "latest" else Path(arg)
        r = recover_run(run_dir)
        if r.mcap_messages is None and not r.rrd:
            print(f"{run_dir}: complete already (nothing to recover)")
            continue
        parts = []
        if r.mcap_messages is not None:
            lost = f", {r.skipped_chunks} torn chunk(s) left out" if r.skipped_chunks else ""
            parts.append(f"run.mcap rewritten with {r.mcap_messages} message(s){lost}")
        if r.rrd:
            parts.append("run.rrd rewritten (rerun rrd verify passes)")
        print(f"{run_dir}: " + "; ".join(parts) + "; originals kept as run.killed.*")
    return 0
