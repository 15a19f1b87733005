"""Opening run logs in rerun's viewer: the native window, or the web viewer served on localhost.

Both go through the ``rerun`` CLI that ships in rerun-sdk (:func:`mimic.runlog.rrd.rerun_cli`):
``rerun FILE.rrd`` for the native viewer, ``rerun --serve-web FILE.rrd`` for the web viewer (an
HTTP server for the viewer's page and a gRPC server that streams the recording to it).
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.parse
import urllib.request
from dataclasses import dataclass
from pathlib import Path

from mimic.errors import MimicError
from mimic.runlog import children
from mimic.runlog.manifest import read_manifest, run_status
from mimic.runlog.rrd import rerun_cli


@dataclass(frozen=True)
class ViewTarget:
    """What to show: the ``.rrd`` file, its run folder (if any) and the run's status (if known)."""

    rrd: Path
    run_dir: Path | None
    status: str | None


def latest_run(root: Path) -> Path:
    """The newest run folder (by name, i.e. start time) under ``root`` that has a ``run.rrd``."""
    runs = sorted(p for p in root.glob("*/run.rrd")) if root.is_dir() else []
    if not runs:
        raise MimicError(f"no run folders with a run.rrd under {root} (set MIMIC_RECORDINGS or pass a path)")
    return max(runs, key=lambda p: p.parent.name).parent


def resolve(path: Path) -> ViewTarget:
    """The ``.rrd`` to open for ``path`` (a run folder or a ``.rrd`` file); clear errors otherwise.

    A run that is still marked running but whose process is gone is reported (and marked in its
    ``run.json``) as crashed.
    """
    if not path.exists():
        raise MimicError(f"{path} does not exist (expected a run folder with run.rrd, or a .rrd file)")
    run_dir: Path | None
    if path.is_dir():
        rrd = path / "run.rrd"
        if not rrd.is_file():
            present = ", ".join(sorted(p.name for p in path.iterdir())[:8]) or "nothing"
            raise MimicError(f"{path} has no run.rrd, so it is not a mimic run folder (it holds: {present})")
        run_dir = path
    elif path.suffix == ".rrd":
        rrd, run_dir = path, (path.parent if (path.parent / "run.json").is_file() else None)
    else:
        raise MimicError(f"{path} is not a .rrd file or a run folder")
    status = None
    if run_dir is not None:
        try:
            read_manifest(run_dir)
            status = run_status(run_dir, update=True)
        except (OSError, ValueError) as e:
            raise MimicError(f"{run_dir / 'run.json'} cannot be read: {e}") from e
    return ViewTarget(rrd=rrd, run_dir=run_dir, status=status)


def free_port() -> int:
    """A TCP port on 127.0.0.1 that is free right now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def port_in_use(port: int) -> bool:
    """Whether something already listens on (or holds) 127.0.0.1:``port``."""
    with socket.socket() as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return True
    return False


def web_url(web_port: int, grpc_port: int) -> str:
    """The page that opens the web viewer on the recording served at ``grpc_port``."""
    proxy = urllib.parse.quote(f"rerun+http://127.0.0.1:{grpc_port}/proxy", safe="")
    return f"http://127.0.0.1:{web_port}/?url={proxy}"


def serve_web(rrd: Path, web_port: int, grpc_port: int) -> subprocess.Popen:
    """Start ``rerun --serve-web`` for ``rrd`` on localhost; the caller stops it (``terminate``)."""
    cmd = [str(rerun_cli()), "--serve-web", str(rrd), "--bind", "127.0.0.1"]
    cmd += ["--web-viewer-port", str(web_port), "--port", str(grpc_port), "--hide-welcome-screen"]
    return children.popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def wait_serving(proc: subprocess.Popen, web_port: int, timeout_s: float = 30.0) -> None:
    """Block until the web viewer answers HTTP on ``web_port``; raise ``MimicError`` if rerun exits or times out."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            out = proc.stdout.read() if proc.stdout else ""
            raise MimicError(f"rerun --serve-web exited with code {proc.returncode}: {out.strip()[-2000:]}")
        try:
            with urllib.request.urlopen(f"http://127.0.0.1:{web_port}/", timeout=2) as r:
                if r.status == 200:
                    return
        except (urllib.error.URLError, ConnectionError, TimeoutError):
            pass
        time.sleep(0.2)
    raise MimicError(f"the rerun web viewer did not answer on port {web_port} within {timeout_s:.0f} s")


def has_display() -> bool:
    """Whether a native window can be opened (always on macOS/Windows; X11 or Wayland on Linux)."""
    if not sys.platform.startswith("linux"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def open_native(rrd: Path) -> int:
    """Run the native viewer on ``rrd`` until its window is closed; returns rerun's exit code."""
    if not has_display():
        raise MimicError(
            "no display (DISPLAY/WAYLAND_DISPLAY unset) for the native viewer; use `mimic view PATH --web`"
        )
    proc = children.popen([str(rerun_cli()), str(rrd)])
    try:
        return proc.wait()
    finally:
        children.stop(proc)
