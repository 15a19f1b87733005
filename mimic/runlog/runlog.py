"""The run-log object every mimic command uses: one call logs to rerun (``run.rrd``) and MCAP (``run.mcap``).

A :class:`RunLog` owns one run folder ``$MIMIC_RECORDINGS/<YYYYmmdd-HHMMSS>-<command>/`` with

- ``run.rrd``: a rerun recording (its own ``rr.RecordingStream``, never the global one) with the
  timelines ``frame`` (sequence), ``sim_time`` (duration, s) and ``wall_time`` (timestamp);
- ``run.mcap``: the same data as protobuf MCAP channels in the Foxglove schemas (one channel per
  logged path; :mod:`mimic.runlog.schemas`), which rerun's MCAP loader and Foxglove decode;
- ``run.json``: the manifest (:mod:`mimic.runlog.manifest`).

Logging calls only snapshot their values and queue them; a writer thread serialises and writes
both files and flushes them every ``flush_interval_s`` (default 0.5 s), so a ``kill -9`` loses at
most about the last second (:mod:`mimic.runlog.writer`: the queue, its drop policy, failed writes). Paths are rerun entity paths (``"world/robot"``); in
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

from mimic.errors import WriteFailedError, disk_full_cause
from mimic.runlog.blueprints import default_blueprint
from mimic.runlog.manifest import (
    git_state,
    host_info,
    now_iso,
    package_versions,
    to_jsonable,
    write_manifest,
)
from mimic.runlog.sinks import Sinks
from mimic.runlog.writer import LogWriter

ENV_VAR = "MIMIC_RECORDINGS"


_COMMANDED_ACHIEVED = ("commanded", "achieved")


_F64 = np.dtype(np.float64)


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


STATUSES_AT_CLOSE = ("ok", "error", "interrupted", "failed")


class RunLog:
    """Log a run to rerun + MCAP + ``run.json``; use as a context manager.

    Leaving the ``with`` block normally marks the run ``"ok"``, by ``KeyboardInterrupt``
    ``"interrupted"``, by a failed write (disk full, file-size limit, quota) ``"failed"``, by any
    other exception ``"error"`` (message stored; the exception propagates). A run whose own files
    could not be written is ``"failed"`` too, and leaving the block then raises the
    :class:`mimic.errors.WriteFailedError` naming the file. Logging calls only queue (see
    :mod:`mimic.runlog.writer`); after :meth:`close` they are ignored.
    """

    def __init__(
        self,
        command: str,
        *,
        config: Any = None,
        seed: int | None = None,
        argv: Sequence[str] | None = None,
        root: Path | str | None = None,
        flush_interval_s: float = 0.5,
        max_queue: int = 20_000,
    ) -> None:
        self.command = command
        self.dir = _make_run_dir(Path(root) if root is not None else recordings_root(), command)
        self.rrd_path, self.mcap_path, self.json_path = (
            self.dir / n for n in ("run.rrd", "run.mcap", "run.json")
        )
        self._frame: int | None = None
        self._sim_time: float | None = None
        self._wall_ns: int | None = None
        self._stamp: tuple[int | None, float | None, int] | None = (
            None  # (frame, sim_time, wall ns) of set_time
        )
        self._kinds: dict[str, str] = {}  # path -> "3d" | "scalar" | "joints" | "image" | "text"
        self._pose_paths: set[str] = set()
        self._blueprint_sent = False
        self._closed = False
        self.rec = rr.RecordingStream(f"mimic-{command}", recording_id=uuid.uuid4())
        self.rec.save(self.rrd_path)
        self.rec.send_recording_name(self.dir.name)
        # pyarrow imports pandas on its first numpy conversion (seconds without cached bytecode);
        # pay that here, not inside the first flush, where it would delay crash-safe writes
        rr.Scalars.columns(scalars=np.zeros((1, 1)))
        self._sinks = Sinks(self.rec, self.rrd_path, self.mcap_path)
        self.mcap = self._sinks.mcap
        self._manifest = self._new_manifest(command, config, seed, argv)
        self._t0 = time.monotonic()
        write_manifest(self.json_path, self._manifest)
        self._writer = LogWriter(
            self._sinks.apply,
            self._sinks.flush,
            self._sinks.finish,
            self._sinks.abort,
            flush_interval_s=flush_interval_s,
            max_items=max_queue,
        )
        atexit.register(self._at_exit)

    def _new_manifest(
        self, command: str, config: Any, seed: int | None, argv: Sequence[str] | None
    ) -> dict[str, Any]:
        """run.json as the run starts: what ran, where, with what; status ``running``."""
        return {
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
        self._stamp = (self._frame, self._sim_time, self._wall_ns)

    def _times(self) -> tuple[int | None, float | None, int]:
        """The stamp of what is logged now: the last :meth:`set_time`, or the wall clock if never set."""
        return self._stamp or (self._frame, self._sim_time, time.time_ns())

    def _put(self, kind: str, path: str, payload: Any, nbytes: int = 0, *, always: bool = False) -> None:
        """Queue one call for the writer thread; a failed writer raises its error here."""
        w = self._writer
        if w.error is not None:
            raise self._failure()
        item = (kind, path, self._stamp or self._times(), payload, nbytes)
        if nbytes or always or w.stopping or len(w.queue) >= w.max_items:
            w.put(item, always=always)  # the bounds, the byte count and the drop count
        else:
            w.queue.append(item)  # the common case, inline: what LogWriter.put does for it

    def _failure(self) -> WriteFailedError:
        err = self._writer.error
        if isinstance(err, WriteFailedError):
            return err
        return WriteFailedError(self.dir, f"the run log's writer stopped ({type(err).__name__}: {err})")

    # ----------------------------------------------------------------------------- logging
    def scalars(self, path: str, values: float | Mapping[str, float]) -> None:
        """Scalar time series: a float at ``path``, or each ``values[name]`` at ``path/name``."""
        if self._closed:
            return
        if isinstance(values, Mapping):
            vals = {str(k): float(v) for k, v in values.items()}
            self._put("scalars", path, (tuple(vals), vals))
        else:
            self._put("scalars", path, (("",), {"value": float(values)}))
        self._kinds.setdefault(path, "scalar")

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
        names = names if isinstance(names, tuple) else tuple(names)
        labels: tuple[str, ...]
        arrs: tuple[Any, ...]
        if commanded is not None and achieved is not None:
            labels, arrs = _COMMANDED_ACHIEVED, (commanded, achieved)
        elif commanded is not None:
            labels, arrs = ("commanded",), (commanded,)
        elif achieved is not None:
            labels, arrs = ("achieved",), (achieved,)
        else:
            return
        n = len(names)
        series = []  # a copy of each (the caller may change its arrays); stacked on the writer thread
        for arr in arrs:
            a = arr.copy() if type(arr) is np.ndarray and arr.dtype is _F64 else np.array(arr, dtype=float)
            if a.size != n:
                sizes = " and ".join(
                    f"{lab} has {np.size(x)} values" for lab, x in zip(labels, arrs, strict=True)
                )
                raise ValueError(
                    f"run log {path!r}: {sizes} for {n} joint names (expected one value per joint)"
                )
            series.append(a if a.ndim == 1 else a.reshape(n))
        self._put("joints", path, (names, labels, series))
        self._kinds.setdefault(path, "joints")

    def transforms(
        self, path: str, poses: Mapping[str, tuple[Any, Any]], *, axis_length: float = 0.1
    ) -> None:
        """Link poses: ``poses[name] = (pos_m (3,), quat_xyzw (4,))`` relative to ``path``, logged at ``path/name``.

        :meth:`poses` takes the same in array form and is what a per-step loop should call (a dict of
        small arrays costs tens of µs to build and to read back)."""
        if self._closed:
            return
        values = poses.values()
        pos = np.array([p for p, _ in values], dtype=float).reshape(-1, 3)
        quat = np.array([q for _, q in values], dtype=float).reshape(-1, 4)
        self.poses(path, tuple(poses), pos, quat, axis_length=axis_length)

    def poses(
        self,
        path: str,
        names: Sequence[str],
        positions: np.ndarray,
        quats: np.ndarray,
        *,
        quat_order: str = "xyzw",
        axis_length: float = 0.1,
    ) -> None:
        """Link poses in array form: ``positions`` (n, 3) m and unit quaternions ``quats`` (n, 4) of
        ``names`` (n) relative to ``path``, logged at ``path/<name>``. ``quat_order="wxyz"`` takes
        MuJoCo's layout as it is (reordered on the writer thread, not here). Both arrays are copied
        (the caller may reuse them)."""
        if self._closed:
            return
        if quat_order != "xyzw" and quat_order != "wxyz":
            raise ValueError(f"run log {path!r}: quat_order {quat_order!r} is not 'xyzw' or 'wxyz'")
        # the snapshots inline: a per-step call, and on a cold cache each Python frame costs µs
        if type(positions) is np.ndarray and positions.dtype is _F64:
            pos = positions.copy()
        else:
            pos = np.array(positions, dtype=float)
        quat = (
            quats.copy()
            if type(quats) is np.ndarray and quats.dtype is _F64
            else np.array(quats, dtype=float)
        )
        if pos.ndim != 2 or pos.shape[1] != 3:
            pos = pos.reshape(-1, 3)
        if quat.ndim != 2 or quat.shape[1] != 4:
            quat = quat.reshape(-1, 4)
        if type(names) is not tuple:
            names = tuple(names)
        if len(names) != len(pos) or len(pos) != len(quat):
            raise ValueError(
                f"run log {path!r}: {len(names)} names, {len(pos)} positions and {len(quat)} "
                "quaternions (expected one of each per link)"
            )
        self._put("transforms", path, (names, pos, quat, axis_length, quat_order == "wxyz"))
        if path not in self._pose_paths:  # the root's kind, once per path
            self._pose_paths.add(path)
            self._kinds.setdefault(path.split("/")[0], "3d")

    def image(self, path: str, rgb: np.ndarray, *, quality: int = 90) -> None:
        """A camera image, RGB uint8 (H, W, 3) (or gray (H, W)); JPEG-encoded once (on the writer thread) for both recordings."""
        if self._closed:
            return
        arr = np.asarray(rgb)
        if arr.dtype != np.uint8 or arr.ndim not in (2, 3):
            raise ValueError(
                f"run log {path!r}: expected uint8 (H, W[, 3]) image, got {arr.dtype} {arr.shape}"
            )
        copy = np.array(arr, order="C")
        self._put("image", path, (copy, quality), copy.nbytes)
        self._kinds.setdefault(path, "image")

    def points(self, path: str, positions: Any, colors: Any = None, radii: Any = None) -> None:
        """3-D points (N, 3) m; ``colors`` (N, 3|4) or (3|4,) RGB(A) 0..255 or 0..1, ``radii`` (N,) or scalar, m."""
        if self._closed:
            return
        xyz = np.array(positions, dtype=float).reshape(-1, 3)
        snap = [None if v is None else np.array(v) for v in (colors, radii)]
        self._put("points", path, (xyz, *snap))
        self._kinds.setdefault(path.split("/")[0], "3d")

    def line_strip(self, path: str, points: Any, *, color: Any = None, width: float = 0.005) -> None:
        """A 3-D polyline through ``points`` (N, 3) m, ``width`` m."""
        if self._closed:
            return
        xyz = np.array(points, dtype=float).reshape(-1, 3)
        self._put("line_strip", path, (xyz, None if color is None else np.array(color), float(width)))
        self._kinds.setdefault(path.split("/")[0], "3d")

    def text(self, path: str, message: str, *, level: str = "INFO") -> None:
        """A log line (``level`` one of DEBUG, INFO, WARN, ERROR, CRITICAL)."""
        if self._closed:
            return
        self._put("text", path, (self.command, str(message), level))
        self._kinds.setdefault(path, "text")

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
        write_manifest(self.json_path, self._manifest)

    def summary(self, **values: Any) -> None:
        """Add key/values to ``run.json`` ``summary`` (the run's headline numbers)."""
        self._manifest["summary"].update(to_jsonable(values))

    def send_blueprint(self, blueprint: Any) -> None:
        """Send a ``rerun.blueprint.Blueprint`` (active and default for this command's app id)."""
        if self._closed:
            return
        self._put("blueprint", "", blueprint, always=True)
        self._blueprint_sent = True

    @property
    def dropped(self) -> int:
        """Logging calls dropped so far because the writer's queue was full (see :mod:`mimic.runlog.writer`)."""
        return sum(self._writer.dropped.values())

    @property
    def logged_paths(self) -> dict[str, str]:
        """Top-level paths logged so far and their kind (``3d``, ``scalar``, ``joints``, ``image``, ``text``)."""
        return dict(self._kinds)

    # ----------------------------------------------------------------------------- lifecycle
    def flush(self, timeout_s: float = 30.0) -> None:
        """Write everything logged so far to both files now (waits for the writer thread, at most ``timeout_s``)."""
        if self._closed:
            return
        self._writer.flush(timeout_s)
        if self._writer.error is not None:
            raise self._failure()

    def close(self, status: str = "ok", error: str | None = None, *, raise_on_failure: bool = True) -> None:
        """End the run: default blueprint if none was sent, finish both files, final ``run.json``. Idempotent.

        When the run's files could not be written the status is ``failed``, and a close meant as
        ``ok`` raises the :class:`mimic.errors.WriteFailedError`.
        """
        if self._closed:
            return
        if status not in STATUSES_AT_CLOSE:
            raise ValueError(f"run status must be one of {', '.join(STATUSES_AT_CLOSE)}, got {status!r}")
        atexit.unregister(self._at_exit)
        if not self._blueprint_sent and self._writer.error is None:
            timeline = (
                "sim_time"
                if self._sim_time is not None
                else "frame"
                if self._frame is not None
                else "wall_time"
            )
            self.send_blueprint(default_blueprint(self._kinds, timeline))
        self._closed = True
        finished = self._writer.stop(timeout_s=_STOP_TIMEOUT_S)
        failure: WriteFailedError | None = None
        if self._writer.error is not None:
            failure = self._failure()
        elif not finished:
            failure = WriteFailedError(
                self.dir, f"the run log's writer did not finish in {_STOP_TIMEOUT_S:.0f} s"
            )
        raise_it = failure is not None and status == "ok" and raise_on_failure
        if failure is not None:
            if status == "ok" or not error:
                error = str(failure)
            elif str(failure) not in error:
                error = f"{error}; then {failure}"
            status = "failed"
        self._manifest.update(
            status=status,
            error=error,
            end_time=now_iso(),
            duration_s=round(time.monotonic() - self._t0, 6),
            mcap_messages=dict(self.mcap.counts),
            runlog=self._writer_stats(),
        )
        write_manifest(self.json_path, self._manifest)
        if raise_it and failure is not None:
            raise failure

    def _writer_stats(self) -> dict[str, Any]:
        w = self._writer
        return {
            "dropped": dict(w.dropped),
            "dropped_total": sum(w.dropped.values()),
            "rejected": dict(w.rejected),
            "flushes": w.flushes,
            "max_flush_gap_s": round(w.max_flush_gap_s, 3),
            "drop_policy": "a logging call that finds the queue full drops its own item (the newest)",
        }

    def __enter__(self) -> RunLog:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if exc_type is None or (exc_type is SystemExit and not getattr(exc, "code", 0)):
            self.close("ok")
            return
        if issubclass(exc_type, KeyboardInterrupt):
            self.close("interrupted", "KeyboardInterrupt")  # (the exception in flight is the one to report)
        elif isinstance(exc, WriteFailedError) or disk_full_cause(exc) is not None:
            self.close("failed", f"{exc_type.__name__}: {exc}")
        else:
            self.close("error", f"{exc_type.__name__}: {exc}")


_STOP_TIMEOUT_S = 60.0
