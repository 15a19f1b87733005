"""Small, generic report helpers shared by every chapter's evaluation: markdown tables, figures, report.md.

* :func:`markdown_table` — a GitHub-markdown table from a header and rows (floats formatted);
* :func:`new_figure` / :func:`save_figure` — a matplotlib ``Figure`` on the Agg canvas (no pyplot
  global state, no display needed) and saving it as PNG;
* :func:`write_report` — ``report.md`` from a title and ``(heading, markdown)`` sections.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any


def _cell(value: Any, floatfmt: str) -> str:
    if isinstance(value, float):
        return format(value, floatfmt) if value == value else "n/a"  # NaN → n/a
    return str(value)


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[Any]], floatfmt: str = ".4f") -> str:
    """``| a | b |`` table; floats use ``floatfmt``, NaN prints as ``n/a``; first column left-aligned."""
    lines = [
        "| " + " | ".join(str(h) for h in header) + " |",
        "|" + "|".join([":---"] + ["---:"] * (len(header) - 1)) + "|",
    ]
    for row in rows:
        if len(row) != len(header):
            raise ValueError(
                f"markdown_table: row {list(row)!r} has {len(row)} cells, header has {len(header)}"
            )
        lines.append("| " + " | ".join(_cell(v, floatfmt) for v in row) + " |")
    return "\n".join(lines)


def new_figure(
    nrows: int = 1, ncols: int = 1, size_in: tuple[float, float] = (8.0, 5.0), **kwargs: Any
) -> tuple[Any, Any]:
    """``(fig, axes)`` on a non-interactive Agg canvas (safe in tests and headless runs)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size_in, layout="constrained")
    FigureCanvasAgg(fig)
    return fig, fig.subplots(nrows, ncols, squeeze=False, **kwargs)


def save_figure(fig: Any, path: str | Path, dpi: int = 110) -> Path:
    """Save ``fig`` as PNG at ``path`` (parent folders created)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    return path


def write_report(
    out_dir: str | Path, title: str, sections: Sequence[tuple[str, str]], name: str = "report.md"
) -> Path:
    """Write ``out_dir/name``: ``# title`` then ``## heading`` + markdown per section."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    body = [f"# {title}", ""]
    for heading, md in sections:
        body += [f"## {heading}", "", md.rstrip(), ""]
    path = out / name
    path.write_text("\n".join(body))
    return path
