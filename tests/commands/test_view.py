"""`mimic view`: bad paths, crashed runs, the web viewer over HTTP and in headless Chromium."""

from __future__ import annotations

import asyncio
import json
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import psutil
import pytest

from mimic.cli import main
from mimic.runlog import RunLog, read_mcap
from mimic.runlog.blueprints import replay_blueprint
from mimic.runlog.rrd import has_footer
from mimic.runlog.viewer import free_port

MIMIC = Path(sys.executable).parent / "mimic"


def _log_frames(log: RunLog, n: int = 30) -> None:
    log.send_blueprint(replay_blueprint(cameras=["camera/front"], joint_groups=["robot/joints"]))
    for i in range(n):
        log.set_time(frame=i, sim_time=0.05 * i)
        log.transforms("world/robot", {"hand": ([0.3, 0.0, 0.01 * i], [0, 0, 0, 1])})
        log.joints("robot/joints", ["s0", "s1"], commanded=[0.01 * i, 0.0], achieved=[0.01 * i, 0.1])
        log.image("camera/front", np.full((32, 32, 3), 8 * i, np.uint8))


@pytest.fixture(scope="module")
def saved_run(tmp_path_factory) -> Path:
    """A finished run: 30 frames of a link pose, joints and a camera, with a replay blueprint."""
    with RunLog("viewtest", root=tmp_path_factory.mktemp("rec")) as log:
        _log_frames(log)
    return log.dir


@pytest.fixture(scope="module")
def crashed_run(tmp_path_factory) -> Path:
    """What ``kill -9`` leaves: the files as of the last flush (no rrd footer, no MCAP summary),
    ``run.json`` still ``running`` with the pid of a process that is gone."""
    with RunLog("viewtest", root=tmp_path_factory.mktemp("rec")) as log:
        _log_frames(log)
        log.flush()
        dest = tmp_path_factory.mktemp("crashed") / log.dir.name
        shutil.copytree(log.dir, dest)
    assert not has_footer(dest / "run.rrd") and not read_mcap(dest / "run.mcap").complete
    dead = subprocess.Popen(["true"])
    dead.wait()
    doc = json.loads((dest / "run.json").read_text())
    assert doc["status"] == "running"
    doc["pid"] = dead.pid
    (dest / "run.json").write_text(json.dumps(doc))
    return dest


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda p: p / "missing", "does not exist (expected a run folder with run.rrd, or a .rrd file)"),
        (lambda p: (p / "empty").mkdir() or p / "empty", "has no run.rrd, so it is not a mimic run folder"),
        (lambda p: (p / "x.txt").write_text("hi") and p / "x.txt", "is not a .rrd file or a run folder"),
    ],
)
def test_bad_paths_are_refused(tmp_path, capsys, make, message):
    path = make(tmp_path)
    assert main(["view", str(path), "--web"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("mimic: error: ") and str(path) in err and message in err


def test_latest_without_runs_is_refused(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("MIMIC_RECORDINGS", str(tmp_path / "none"))
    assert main(["view", "latest", "--web"]) == 2
    assert "no run folders with a run.rrd under" in capsys.readouterr().err


def test_native_viewer_needs_a_display(saved_run, capsys, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    if not sys.platform.startswith("linux"):
        pytest.skip("the display check applies to Linux")
    assert main(["view", str(saved_run)]) == 2
    assert "use `mimic view PATH --web`" in capsys.readouterr().err


def default_sigint() -> None:
    """``preexec_fn`` of a child the test stops with SIGINT: a child started from a background job
    inherits SIGINT as ignored (POSIX shells ignore it in asynchronous commands), and Python then
    installs no KeyboardInterrupt handler, so the Ctrl-C the test sends would be lost."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


class WebViewer:
    """``mimic view PATH --web`` as a real process; stopped with SIGINT like a user's Ctrl-C."""

    def __init__(self, path: Path, env: dict | None = None) -> None:
        self.port = free_port()
        cmd = [str(MIMIC), "view", str(path), "--web", "--port", str(self.port), "--no-browser"]
        self.proc = subprocess.Popen(
            cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env,
            preexec_fn=default_sigint,
        )  # fmt: skip
        self.lines: list[str] = []
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline:
            line = self.proc.stdout.readline()
            if not line:
                raise AssertionError(f"mimic view exited early: {''.join(self.lines)}")
            self.lines.append(line)
            if line.startswith("view: serving"):
                self.url = line.split(" at ", 1)[1].split(" (Ctrl-C", 1)[0]
                return
        raise AssertionError(f"mimic view did not start serving: {''.join(self.lines)}")

    def stop(self) -> str:
        self.proc.send_signal(signal.SIGINT)
        out, _ = self.proc.communicate(timeout=30)
        assert self.proc.returncode == 0, out
        return "".join(self.lines) + out


def _get(url: str) -> tuple[int, bytes]:
    with urllib.request.urlopen(url, timeout=30) as r:
        return r.status, r.read()


def test_web_viewer_serves_the_page_and_the_recording(crashed_run):
    crashed = crashed_run
    viewer = WebViewer(crashed)
    try:
        assert "crashed (its process ended without closing the run log)" in viewer.lines[0]
        assert json.loads((crashed / "run.json").read_text())["status"] == "crashed"
        status, page = _get(f"http://127.0.0.1:{viewer.port}/")
        assert status == 200 and b"re_viewer.js" in page and b"_handle" in page
        status, wasm = _get(f"http://127.0.0.1:{viewer.port}/re_viewer_bg.wasm")
        assert status == 200 and wasm[:4] == b"\0asm"
        grpc = int(viewer.url.rsplit("%3A", 1)[1].split("%2F")[0])
        with urllib.request.urlopen(f"http://127.0.0.1:{grpc}/", timeout=10) as r:  # the gRPC proxy answers
            assert r.status < 500
    except urllib.error.HTTPError as e:  # grpc servers answer plain GETs with an HTTP error: still up
        assert e.code < 500
    finally:
        out = viewer.stop()
    assert "view: served" in out


# ---------------------------------------------------------------------------------------------
# headless Chromium: the page must load the recording (checked through the viewer's own state)

_STATE_JS = """(() => { const h = window._handle; if (!h) return "";
  try { return new TextDecoder().decode(h.viewer_state()); } catch (e) { return ""; } })()"""


async def _viewer_state_in_chromium(url: str, need: list[str], timeout_s: float, shot: Path) -> str:
    """Open ``url`` in headless Chromium (DevTools protocol); poll the viewer's state until it mentions ``need``."""
    import aiohttp

    profile = tempfile.mkdtemp(prefix="mimic-chromium-")
    flags = ["--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--use-angle=swiftshader",
             "--enable-unsafe-swiftshader", "--window-size=1280,800", "--js-flags=--liftoff --no-wasm-tier-up",
             f"--user-data-dir={profile}", "--remote-debugging-port=0", "about:blank"]  # fmt: skip
    browser = subprocess.Popen(
        [shutil.which("chromium"), *flags], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    state = ""
    try:
        port_file = Path(profile) / "DevToolsActivePort"
        for _ in range(300):
            if port_file.exists() and port_file.read_text().strip():
                break
            await asyncio.sleep(0.1)
        port = int(port_file.read_text().split()[0])
        async with aiohttp.ClientSession() as session:
            targets = await (await session.get(f"http://127.0.0.1:{port}/json/list")).json()
            page = next(t for t in targets if t["type"] == "page")
            async with session.ws_connect(page["webSocketDebuggerUrl"], max_msg_size=0) as ws:
                ids = iter(range(1, 1 << 30))

                async def call(method: str, **params) -> dict:
                    n = next(ids)
                    await ws.send_json({"id": n, "method": method, "params": params})
                    while True:
                        msg = await ws.receive_json()
                        if msg.get("id") == n:
                            return msg.get("result", {})

                await call("Page.navigate", url=url)
                deadline = time.monotonic() + timeout_s
                while time.monotonic() < deadline and not all(s in state for s in need):
                    await asyncio.sleep(1.0)
                    res = await call("Runtime.evaluate", expression=_STATE_JS, returnByValue=True)
                    state = res.get("result", {}).get("value") or ""
                import base64

                png = await call("Page.captureScreenshot", format="png")
                shot.write_bytes(base64.b64decode(png.get("data", "")))
    finally:
        browser.terminate()
        browser.wait(timeout=30)
        shutil.rmtree(profile, ignore_errors=True)
    return state


@pytest.mark.skipif(
    shutil.which("chromium") is None, reason="needs Debian's chromium (apt-get install -y chromium)"
)
def test_web_viewer_loads_a_crashed_recording_in_headless_chromium(crashed_run, tmp_path):
    """The killed run's footer-less run.rrd: the page must hold that recording with its timelines."""
    pytest.importorskip("aiohttp")
    doc = json.loads((crashed_run / "run.json").read_text())
    need = ["app_id=mimic-viewtest", f"recording_id={doc['recording_id']}", "frame", "sim_time", "wall_time"]
    viewer = WebViewer(crashed_run)
    try:
        state = asyncio.run(_viewer_state_in_chromium(viewer.url, need, 150.0, tmp_path / "viewer.png"))
    finally:
        viewer.stop()
    missing = [s for s in need if s not in state]
    assert not missing, f"the web viewer's state lacks {missing} (screenshot: {tmp_path / 'viewer.png'})"
    assert (tmp_path / "viewer.png").stat().st_size > 10_000  # a rendered page, not a blank one


def test_a_port_in_use_is_refused(saved_run, capsys):
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        assert main(["view", str(saved_run), "--web", "--port", str(port), "--no-browser"]) == 2
    err = capsys.readouterr().err
    assert f"--port {port}: the port is in use on 127.0.0.1 (pass --port 0 for a free one)" in err


def _rerun_child(proc: subprocess.Popen) -> psutil.Process:
    (child,) = psutil.Process(proc.pid).children()
    assert "rerun" in child.name()
    return child


def _listening(port: int) -> bool:
    with socket.socket() as s:
        return s.connect_ex(("127.0.0.1", port)) == 0


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP, signal.SIGKILL])
def test_a_stopped_web_viewer_takes_rerun_with_it(saved_run, sig):
    """D2: SIGTERM (or SIGHUP, or kill -9) of `mimic view --web` left the rerun server listening."""
    viewer = WebViewer(saved_run)
    child = _rerun_child(viewer.proc)
    assert _listening(viewer.port)
    viewer.proc.send_signal(sig)
    out, _ = viewer.proc.communicate(timeout=30)
    assert viewer.proc.returncode == (-sig if sig == signal.SIGKILL else 128 + sig), out
    try:
        child.wait(timeout=15)
    except psutil.TimeoutExpired:
        child.kill()
        raise AssertionError(f"rerun (pid {child.pid}) outlived mimic view stopped by {sig!r}") from None
    assert not _listening(viewer.port)
    if sig != signal.SIGKILL:
        assert f"view: stopped by signal {int(sig)}" in out
