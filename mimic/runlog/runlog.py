"""The run-log object every mimic command uses: one call logs to rerun (``run.rrd``) and MCAP (``run.mcap``).

A :class:`RunLog` owns one run folder ``$MIMIC_RECORDINGS/<YYYYmmdd-HHMMSS>-<command>/`` with

- ``run.rrd``: a rerun recording (its own ``rr.RecordingStream``, never the global one) with the
  timelines ``frame`` (sequence), ``sim_time`` (duration, s) and ``wall_time`` (timestamp);
- ``run.mcap``: the same data as protobuf MCAP channels in the Foxglove schemas (one channel per
  logged path; :mod:`mimic.runlog.schemas`), which rerun's MCAP loader and Foxglove decode;
- ``run.json``: the manifest (:mod:`mimic.runlog.manifest`).

Both recordings are flushed every ``flush_interval_s`` (default 1 s) by a background thread, so a
``kill -9`` loses at most about that much. Paths are rerun entity paths (``"world/robot"``); in
MCAP they are topics with a leading ``/``. Positions are metres in the frame of the path's parent
(``world`` is the world frame), quaternions ``(x, y, z, w)``, joint values rad (or m for prismatic).
"""

from __future__ import annotations

import atexit
import hashlib
import os
import sys
import time
import uuid
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
import rerun as rr

from mimic.runlog import schemas as msgs
from mimic.runlog.blueprints import default_blueprint
from mimic.runlog.columns import ColumnBuffer
from mimic.runlog.manifest import (
    git_state,
    host_info,
    now_iso,
    package_versions,
    to_jsonable,
    write_atomic,
)
from mimic.runlog.mcap_sink import McapSink, PeriodicFlusher

ENV_VAR = "MIMIC_RECORDINGS"


def recordings_root() -> Path:
    """Where run folders go: ``$MIMIC_RECORDINGS`` or ``./recordings`` (absolute)."""
    return Path(os.environ.get(ENV_VAR) or "recordings").expanduser().absolute()


def _make_run_dir(root: Path, command: str) -> Path:
    """Create ``root/<YYYYmmdd-HHMMSS>-<command>[-N]/`` atomically (``mkdir`` fails if it exists)."""
    safe = "".join(c if c.isalnum() or c in "-_." else "-" for c in command) or "run"
    base = f"{time.strftime('%Y%m%d-%H%M%S')}-{safe}"
    root.mkdir(parents=True, exist_ok=True)
    for n in range(1, 10_000):
        path = root / (base if n == 1 else f"{base}-{n}")
        try:
            path.mkdir()
        except FileExistsError:
            continue
        return path
    raise FileExistsError(f"{root}: no free run folder name for {base!r}")


def _topic(path: str) -> str:
    return "/" + path.strip("/")


class RunLog:
    """Log a run to rerun + MCAP + ``run.json``; use as a context manager.

    Leaving the ``with`` block normally marks the run ``"ok"``, by ``KeyboardInterrupt``
    ``"interrupted"``, by any other exception ``"error"`` (message stored; the exception propagates).
    Methods are cheap enough for a 100 Hz loop (see :mod:`mimic.runlog.bench`). After :meth:`close`
    logging calls are ignored.
    """

    def __init__(
        self,
        command: str,
        *,
        config: Any = None,
        seed: int | None = None,
        argv: Sequence[str] | None = None,
        root: Path | str | None = None,
        flush_interval_s: float = 1.0,
    ) -> None:
        self.command = command
        self.dir = _make_run_dir(Path(root) if root is not None else recordings_root(), command)
        self.rrd_path, self.mcap_path, self.json_path = (
            self.dir / n for n in ("run.rrd", "run.mcap", "run.json")
        )
        self._frame: int | None = None
        self._sim_time: float | None = None
        self._wall_ns: int | None = None
        self._static: set[Any] = set()
        self._tf_msgs: dict[tuple[str, tuple[str, ...]], msgs.FrameTransformsMessage] = {}
        self._kinds: dict[str, str] = {}  # path -> "3d" | "scalar" | "joints" | "image" | "text"
        self._blueprint_sent = False
        self._closed = False
        self._rr_time_stale = True
        self.rec = rr.RecordingStream(f"mimic-{command}", recording_id=uuid.uuid4())
        self.rec.save(self.rrd_path)
        self.rec.send_recording_name(self.dir.name)
        # pyarrow imports pandas on its first numpy conversion (seconds without cached bytecode);
        # pay that here, not inside the first periodic flush, where it would delay crash-safe writes
        rr.Scalars.columns(scalars=np.zeros((1, 1)))
        self._cols = ColumnBuffer(self.rec)
        self.mcap = McapSink(self.mcap_path)
        self._manifest: dict[str, Any] = {
            "run_id": self.dir.name,
            "recording_id": self.rec.get_recording_id(),  # the rerun recording's id (shown by the viewer)
            "command": command,
            "argv": list(sys.argv if argv is None else argv),
            "cwd": str(Path.cwd()),
            "config": to_jsonable(config),
            "seed": seed,
            "git": git_state(),
            "packages": package_versions(),
            "host": host_info(),
            "pid": os.getpid(),
            "start_time": now_iso(),
            "end_time": None,
            "duration_s": None,
            "status": "running",
            "error": None,
            "files": {"rrd": self.rrd_path.name, "mcap": self.mcap_path.name},
            "inputs": [],
            "outputs": [],
            "summary": {},
        }
        self._t0 = time.monotonic()
        write_atomic(self.json_path, self._manifest)
        self._flusher = PeriodicFlusher(self.flush, flush_interval_s)
        atexit.register(self._at_exit)

    def _at_exit(self) -> None:
        """A run never closed when the interpreter exits normally: close it as an error."""
        self.close("error", "the process exited without closing the run log")

    # ----------------------------------------------------------------------------- time
    def set_time(
        self, *, frame: int | None = None, sim_time: float | None = None, wall_time: float | None = None
    ) -> None:
        """Set the time of what is logged next: ``frame`` index, ``sim_time`` s, ``wall_time`` s since the epoch (default now)."""
        if frame is not None:
            self._frame = int(frame)
        if sim_time is not None:
            self._sim_time = float(sim_time)
        self._wall_ns = time.time_ns() if wall_time is None else int(wall_time * 1e9)
        self._rr_time_stale = True

    def _ns(self) -> int:
        return self._wall_ns if self._wall_ns is not None else time.time_ns()

    def _times(self) -> tuple[int | None, float | None, int]:
        return self._frame, self._sim_time, self._ns()

    def _rr_time(self) -> None:
        """Push the current time to the stream before a row-wise ``rec.log`` (lazily: it costs ~10 µs)."""
        if not self._rr_time_stale:
            return
        if self._frame is not None:
            self.rec.set_time("frame", sequence=self._frame)
        if self._sim_time is not None:
            self.rec.set_time("sim_time", duration=self._sim_time)
        self.rec.set_time("wall_time", timestamp=np.datetime64(self._ns(), "ns"))
        self._rr_time_stale = self._wall_ns is None

    def _once(self, key: str, path: str, make: Any) -> None:
        """Log the static archetype ``make()`` (series names, axes) the first time ``key`` is seen."""
        if key not in self._static:
            self._static.add(key)
            self.rec.log(path, make(), static=True)

    # ----------------------------------------------------------------------------- logging
    def scalars(self, path: str, values: float | Mapping[str, float]) -> None:
        """Scalar time series: a float at ``path``, or each ``values[name]`` at ``path/name``."""
        if self._closed:
            return
        times = self._times()
        if isinstance(values, Mapping):
            vals = {str(k): float(v) for k, v in values.items()}
            self._cols.add(
                path, "scalars", tuple(vals), times, np.fromiter(vals.values(), float).reshape(-1, 1)
            )
        else:
            vals = {"value": float(values)}
            self._cols.add(path, "scalars", ("",), times, np.array([[vals["value"]]]))
        self._kinds.setdefault(path, "scalar")
        ns = times[2]
        self.mcap.write(_topic(path), msgs.scalars(ns, self._frame, self._sim_time, vals), ns)

    def joints(
        self,
        path: str,
        names: Sequence[str],
        *,
        commanded: Sequence[float] | np.ndarray | None = None,
        achieved: Sequence[float] | np.ndarray | None = None,
    ) -> None:
        """Joint plots: ``path/<name>`` holds ``[commanded, achieved]`` (rad or m), each (len(names),)."""
        if self._closed:
            return
        names = list(names)
        cols, labels = [], []
        for label, arr in (("commanded", commanded), ("achieved", achieved)):
            if arr is not None:
                a = np.asarray(arr, dtype=float).reshape(-1)
                if a.shape[0] != len(names):
                    raise ValueError(
                        f"run log {path!r}: {label} has {a.shape[0]} values for {len(names)} joint names"
                    )
                cols.append(a)
                labels.append(label)
        if not cols:
            return
        table = np.stack(cols, axis=1)  # (n_joints, n_series)
        key = f"{path}|{','.join(labels)}"
        times = self._times()
        if key not in self._static:
            for name in names:
                self._once(f"{key}|{name}", f"{path}/{name}", lambda: rr.SeriesLines(names=labels))
            self._static.add(key)
        self._cols.add(path, "scalars", tuple(names), times, table)
        self._kinds.setdefault(path, "joints")
        ns = times[2]
        series = dict(zip(labels, cols, strict=True))
        msg = msgs.joint_state(
            ns, self._frame, self._sim_time, names, series.get("commanded"), series.get("achieved")
        )
        self.mcap.write(_topic(path), msg, ns)

    def transforms(
        self, path: str, poses: Mapping[str, tuple[Any, Any]], *, axis_length: float = 0.1
    ) -> None:
        """Link poses: ``poses[name] = (pos_m (3,), quat_xyzw (4,))`` relative to ``path``, logged at ``path/name``."""
        if self._closed:
            return
        times = self._times()
        names = tuple(poses)
        pos = np.array([p for p, _ in poses.values()], dtype=float).reshape(-1, 3)
        quat = np.array([q for _, q in poses.values()], dtype=float).reshape(-1, 4)
        if (path, names) not in self._static:
            for name in names:
                self._once(f"{path}/{name}", f"{path}/{name}", lambda: rr.TransformAxes3D(axis_length))
            self._static.add((path, names))
        self._cols.add(path, "transforms", names, times, pos, quat)
        self._kinds.setdefault(path.split("/")[0], "3d")
        ns = times[2]
        make = self._tf_msgs.get((path, names))
        if make is None:
            make = self._tf_msgs[(path, names)] = msgs.FrameTransformsMessage(path, names)
        self.mcap.write(_topic(path), make(ns, pos, quat), ns)

    def image(self, path: str, rgb: np.ndarray, *, quality: int = 90) -> None:
        """A camera image, RGB uint8 (H, W, 3) (or gray (H, W)); JPEG-encoded once for both recordings."""
        if self._closed:
            return
        import cv2

        arr = np.asarray(rgb)
        if arr.dtype != np.uint8 or arr.ndim not in (2, 3):
            raise ValueError(
                f"run log {path!r}: expected uint8 (H, W[, 3]) image, got {arr.dtype} {arr.shape}"
            )
        bgr = arr if arr.ndim == 2 else cv2.cvtColor(arr, cv2.COLOR_RGB2BGR)
        ok, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
        if not ok:
            raise ValueError(f"run log {path!r}: OpenCV could not JPEG-encode an image of shape {arr.shape}")
        jpeg = buf.tobytes()
        self._rr_time()
        self.rec.log(path, rr.EncodedImage(contents=jpeg, media_type="image/jpeg"))
        self._kinds.setdefault(path, "image")
        ns = self._ns()
        self.mcap.write(_topic(path), msgs.compressed_image(ns, path, jpeg), ns)

    def points(self, path: str, positions: Any, colors: Any = None, radii: Any = None) -> None:
        """3-D points (N, 3) m; ``colors`` (N, 3|4) or (3|4,) RGB(A) 0..255 or 0..1, ``radii`` (N,) or scalar, m."""
        if self._closed:
            return
        xyz = np.asarray(positions, dtype=float).reshape(-1, 3)
        self._rr_time()
        self.rec.log(path, rr.Points3D(xyz, colors=colors, radii=radii))
        self._kinds.setdefault(path.split("/")[0], "3d")
        ns = self._ns()
        frame_id = path.rpartition("/")[0]
        self.mcap.write(_topic(path), msgs.scene_points(ns, frame_id or path, path, xyz, colors, radii), ns)

    def line_strip(self, path: str, points: Any, *, color: Any = None, width: float = 0.005) -> None:
        """A 3-D polyline through ``points`` (N, 3) m, ``width`` m."""
        if self._closed:
            return
        xyz = np.asarray(points, dtype=float).reshape(-1, 3)
        self._rr_time()
        self.rec.log(path, rr.LineStrips3D([xyz], colors=color, radii=width / 2))
        self._kinds.setdefault(path.split("/")[0], "3d")
        ns = self._ns()
        frame_id = path.rpartition("/")[0] or path
        self.mcap.write(_topic(path), msgs.scene_line_strip(ns, frame_id, path, xyz, color, width), ns)

    def text(self, path: str, message: str, *, level: str = "INFO") -> None:
        """A log line (``level`` one of DEBUG, INFO, WARN, ERROR, CRITICAL)."""
        if self._closed:
            return
        self._rr_time()
        self.rec.log(path, rr.TextLog(message, level=level.upper()))
        self._kinds.setdefault(path, "text")
        ns = self._ns()
        self.mcap.write(_topic(path), msgs.log_message(ns, self.command, message, level), ns)

    # ----------------------------------------------------------------------------- manifest
    def add_output(self, path: Path | str, description: str) -> None:
        """List a file the run wrote in ``run.json`` ``outputs`` (absolute path)."""
        self._manifest["outputs"].append({"path": str(Path(path).absolute()), "description": description})

    def add_input(self, path: Path | str, description: str) -> None:
        """List a file the run read (a recipe, a robot description) in ``run.json`` ``inputs``, with its SHA-256."""
        p = Path(path)
        digest = hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else None
        self._manifest["inputs"].append(
            {"path": str(p.absolute()), "description": description, "sha256": digest}
        )
        write_atomic(self.json_path, self._manifest)

    def summary(self, **values: Any) -> None:
        """Add key/values to ``run.json`` ``summary`` (the run's headline numbers)."""
        self._manifest["summary"].update(to_jsonable(values))

    def send_blueprint(self, blueprint: Any) -> None:
        """Send a ``rerun.blueprint.Blueprint`` (active and default for this command's app id)."""
        self.rec.send_blueprint(blueprint, make_active=True, make_default=True)
        self._blueprint_sent = True

    @property
    def logged_paths(self) -> dict[str, str]:
        """Top-level paths logged so far and their kind (``3d``, ``scalar``, ``joints``, ``image``, ``text``)."""
        return dict(self._kinds)

    # ----------------------------------------------------------------------------- lifecycle
    def flush(self) -> None:
        """Write everything logged so far to ``run.mcap`` (a closed chunk) and ``run.rrd``."""
        self.mcap.flush()  # first: the rerun half may stall on a first-use import
        if not self._closed:
            self._cols.send()
            self.rec.flush(timeout_sec=5.0)

    def close(self, status: str = "ok", error: str | None = None) -> None:
        """End the run: default blueprint if none was sent, finish both files, final ``run.json``. Idempotent."""
        if self._closed:
            return
        if status not in ("ok", "error", "interrupted"):
            raise ValueError(f"run status must be ok, error or interrupted, got {status!r}")
        atexit.unregister(self._at_exit)
        self._flusher.stop()
        if not self._blueprint_sent:
            timeline = (
                "sim_time"
                if self._sim_time is not None
                else "frame"
                if self._frame is not None
                else "wall_time"
            )
            self.send_blueprint(default_blueprint(self._kinds, timeline))
        self._closed = True
        self._cols.send()
        self.rec.flush(timeout_sec=30.0)
        self.rec.disconnect()  # drops the file sink, which writes the rrd footer
        self.mcap.close()
        self._manifest.update(
            status=status,
            error=error,
            end_time=now_iso(),
            duration_s=round(time.monotonic() - self._t0, 6),
            mcap_messages=dict(self.mcap.counts),
            flush_error=None if self._flusher.error is None else str(self._flusher.error),
        )
        write_atomic(self.json_path, self._manifest)

    def __enter__(self) -> RunLog:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if exc_type is None or (exc_type is SystemExit and not getattr(exc, "code", 0)):
            self.close("ok")
        elif issubclass(exc_type, KeyboardInterrupt):
            self.close("interrupted", "KeyboardInterrupt")
        else:
            self.close("error", f"{exc_type.__name__}: {exc}")
