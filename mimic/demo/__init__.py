"""The end-to-end demo: one step per system, each adding a section to the demo report."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path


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
