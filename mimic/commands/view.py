"""`mimic view PATH [--web] [--port N]`: open a run log in rerun's viewer.

PATH is a run folder (``recordings/<YYYYmmdd-HHMMSS>-<command>/``), a ``.rrd`` file, or ``latest``
(the newest run under ``$MIMIC_RECORDINGS``). The native viewer opens in a window; ``--web`` serves
rerun's web viewer on http://127.0.0.1:PORT until Ctrl-C. A run that was killed is reported as
crashed (and marked so in its ``run.json``); the viewer shows what was flushed before the crash.
This command writes no run log of its own (it only reads one).
"""

from __future__ import annotations

import argparse
import time
import webbrowser
from collections.abc import Sequence
from pathlib import Path

from mimic.errors import MimicError
from mimic.runlog import viewer
from mimic.runlog.children import Terminated, stop, stop_children_on_signals
from mimic.runlog.runlog import recordings_root
from mimic.runlog.viewer import latest_run, resolve


def add_arguments(parser: argparse.ArgumentParser, argv: Sequence[str]) -> None:
    parser.add_argument(
        "path", help="a run folder, a .rrd file, or 'latest' (the newest run under $MIMIC_RECORDINGS)"
    )
    parser.add_argument(
        "--web", action="store_true", help="serve rerun's web viewer on localhost instead of a window"
    )
    parser.add_argument(
        "--port", type=int, default=9090, help="HTTP port of the web viewer (default 9090; 0 = any free)"
    )
    parser.add_argument(
        "--grpc-port", type=int, default=0, help="port that streams the recording to it (0 = any free)"
    )
    parser.add_argument(
        "--no-browser", action="store_true", help="with --web: print the URL, do not open a browser"
    )


RRD_MAGIC = b"RRF"  # the first bytes of every rerun recording ("RRF2" since rerun 0.10)


def _target(path_arg: str):

    path = latest_run(recordings_root()) if path_arg == "latest" else Path(path_arg)
    target = resolve(path)
    rrd = Path(target.rrd)
    if rrd.is_file():
        with open(rrd, "rb") as f:
            head = f.read(len(RRD_MAGIC))
        if head != RRD_MAGIC:
            raise MimicError(
                f"{rrd} is not a rerun recording (it does not start with {RRD_MAGIC.decode()}; "
                f"{'empty file' if not head else f'starts with {head!r}'})"
            )
    return target


def run(args: argparse.Namespace) -> int:
    """Open the viewer; SIGTERM/SIGHUP stop it like Ctrl-C does (the rerun child never outlives us)."""

    with stop_children_on_signals():
        return _run(args)


def _run(args: argparse.Namespace) -> int:

    target = _target(args.path)
    if target.status == "crashed":
        print(
            f"view: run {target.run_dir} crashed (its process ended without closing the run log); "
            "showing what was flushed before the crash"
        )
    elif target.status == "running":
        print(f"view: run {target.run_dir} is still running; showing what has been flushed so far")
    if not args.web:
        code = viewer.open_native(target.rrd)
        print(f"view: closed the viewer on {target.rrd} (exit {code})")
        return code
    web_port = args.port or viewer.free_port()
    grpc_port = args.grpc_port or viewer.free_port()
    if not 0 < web_port < 65536 or not 0 < grpc_port < 65536:
        raise MimicError(f"--port/--grpc-port must be in 1..65535, got {web_port}/{grpc_port}")
    for flag, port in (("--port", web_port), ("--grpc-port", grpc_port)):
        if viewer.port_in_use(port):
            raise MimicError(f"{flag} {port}: the port is in use on 127.0.0.1 (pass {flag} 0 for a free one)")
    proc = viewer.serve_web(target.rrd, web_port, grpc_port)
    t0 = time.monotonic()
    try:
        viewer.wait_serving(proc, web_port)
        url = viewer.web_url(web_port, grpc_port)
        print(f"view: serving {target.rrd} at {url} (Ctrl-C to stop)", flush=True)
        if not args.no_browser and viewer.has_display():  # no display: a browser would not open (or block)
            webbrowser.open(url)
        proc.wait()
    except KeyboardInterrupt:
        pass
    except Terminated as e:
        print(f"view: stopped by signal {e.signum}; served {target.rrd} for {time.monotonic() - t0:.0f} s")
        raise
    finally:
        stop(proc)
    print(f"view: served {target.rrd} for {time.monotonic() - t0:.0f} s")
    return 0
