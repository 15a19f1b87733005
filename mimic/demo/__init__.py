"""The end-to-end demo: one step per system, each adding a section to the demo report."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

from mimic.errors import MimicError


@dataclass
class DemoContext:
    """Where a demo step writes, and how big it should be."""

    out_dir: Path  # the demo's working folder (datasets/, policies/, report assets)
    seed: int = 0  # base seed; each step derives its own
    quick: bool = True  # the few-minutes version (False: larger, closer to the paper)


@dataclass
class DemoSection:
    """A step's contribution to ``report.md``: markdown, figures (paths relative to out_dir), a summary line."""

    title: str
    markdown: str
    figures: list[Path] = field(default_factory=list)
    summary: str = ""


def run_mimic(*args: str, ok_codes: Iterable[int] = (0,)) -> str:
    """Run ``mimic ARGS`` in a child process, as a user would type it; return its stdout.

    An exit status outside ``ok_codes`` raises :class:`MimicError` with the last lines of output.
    """
    cmd = [sys.executable, "-m", "mimic.cli", *args]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=os.environ.copy(), check=False)
    if proc.returncode not in tuple(ok_codes):
        tail = (proc.stderr or proc.stdout).strip().splitlines()[-5:]
        raise MimicError(f"`mimic {' '.join(args)}` exited {proc.returncode}: " + " | ".join(tail))
    return proc.stdout
