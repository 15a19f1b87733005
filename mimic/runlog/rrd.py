"""The ``rerun`` CLI shipped in rerun-sdk, for checking and recovering ``.rrd`` files.

A finished ``run.rrd`` ends with an RRD footer (a manifest of every chunk). A run killed with
``kill -9`` leaves the chunks written up to the last flush but no footer: ``rerun rrd verify
--check-footers false`` accepts it and the viewer opens it; :func:`recover_rrd` rewrites it into a
complete file (``rerun rrd merge --continue-on-error``), which ``rerun rrd verify`` accepts as is.
"""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
from pathlib import Path

from mimic.runlog import children

_CHUNK = re.compile(r"^Chunk\(\S+\) with (\d[\d,_]*) rows .*? - (\S+) - data columns")


def rerun_cli() -> Path:
    """Path of the ``rerun`` binary (``$RERUN_CLI_PATH``, else the one inside the rerun-sdk wheel)."""
    if os.environ.get("RERUN_CLI_PATH"):
        return Path(os.environ["RERUN_CLI_PATH"])
    spec = importlib.util.find_spec("rerun_cli")
    if spec is None or spec.origin is None:
        raise FileNotFoundError("the rerun CLI is not installed (it ships with the rerun-sdk package)")
    exe = Path(spec.origin).parent / "rerun"
    if not exe.exists():
        raise FileNotFoundError(f"the rerun CLI is missing from the rerun-sdk installation: {exe}")
    return exe


def _run(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess[str]:
    return children.run(
        [str(rerun_cli()), *args], capture_output=True, text=True, timeout=timeout, check=False
    )


def verify_rrd(path: Path | str, *, footers: bool = True) -> tuple[bool, str]:
    """``rerun rrd verify`` on ``path``: ``(passed, output)``; ``footers=False`` accepts a killed run's file."""
    res = _run("rrd", "verify", "--check-footers", "true" if footers else "false", str(path))
    return res.returncode == 0, (res.stdout + res.stderr).strip()


def has_footer(path: Path | str) -> bool:
    """Whether ``path`` ends with an RRD footer (the writer closed it)."""
    import rerun_bindings

    return bool(rerun_bindings.check_for_rrd_footer(str(path)))


def recover_rrd(src: Path | str, dst: Path | str) -> Path:
    """Rewrite the readable part of ``src`` (e.g. a killed run's ``run.rrd``) as a complete ``dst``.

    Raises ``RuntimeError`` with the CLI's output when nothing could be recovered.
    """
    res = _run("rrd", "merge", "--continue-on-error", str(src), "-o", str(dst))
    if res.returncode != 0 or not Path(dst).exists():
        raise RuntimeError(f"rerun rrd merge could not recover {src}: {(res.stdout + res.stderr).strip()}")
    return Path(dst)


def rrd_row_counts(path: Path | str) -> dict[str, int]:
    """Rows per entity path in ``path`` (from ``rerun rrd print``), static rows included."""
    res = _run("rrd", "print", "--continue-on-error", "true", str(path))
    if res.returncode != 0:
        raise RuntimeError(f"rerun rrd print failed on {path}: {(res.stdout + res.stderr).strip()}")
    counts: dict[str, int] = {}
    for line in res.stdout.splitlines():
        m = _CHUNK.match(line)
        if m:
            counts[m[2]] = counts.get(m[2], 0) + int(m[1].replace(",", "").replace("_", ""))
    return counts


_VIEW = re.compile(
    r"┆ \[(3D|2D|TimeSeries|TextLog|BarChart|Tensor|TextDocument|Graph|Map)\]\s+┆ \[([^\]]*)\]\s+┆ \[([^\]]*)\]"
)


def rrd_blueprint_views(path: Path | str) -> list[tuple[str, str, str]]:
    """The blueprint views stored in ``path`` as ``(class, display name, origin)``, e.g. ``("3D", "world", "world")``."""
    res = _run("rrd", "print", "-vvv", "--continue-on-error", "true", str(path))
    return [(m[1], m[2], m[3]) for m in _VIEW.finditer(res.stdout)]
