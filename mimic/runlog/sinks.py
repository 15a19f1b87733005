"""What the run log's writer thread does with each queued call: rerun (``run.rrd``) and MCAP (``run.mcap``).

:class:`Sinks` holds the run's ``rr.RecordingStream`` (its file sink writes ``run.rrd``), the
column buffer of per-step series and the MCAP sink, and applies the items that
:class:`mimic.runlog.writer.LogWriter` drains, all on the writer thread: protobuf messages are
built and serialised there, JPEGs encoded there, rerun's row-wise logs made there (with the item's
own times). A failed write of either file becomes a :class:`mimic.errors.WriteFailedError` naming
it: an ``OSError`` of the MCAP file, and for ``run.rrd`` rerun's own report that its file writer
stopped (it writes on its own thread and tells only at the next flush) or a closed file without
the RRD footer.
"""

from __future__ import annotations

import contextlib
import os
import resource
import shutil
import threading
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr
import rerun_bindings

from mimic.errors import WriteFailedError
from mimic.runlog import plots
from mimic.runlog import schemas as msgs
from mimic.runlog.columns import ColumnBuffer
from mimic.runlog.mcap_sink import McapSink
from mimic.runlog.writer import Item

ABORT_WAIT_S = 1.0  # how long a failed run log waits for rerun to close its file (s)

# Recordings of aborted run logs, kept until the process ends: see Sinks.abort
_ABORTED: list[rr.RecordingStream] = []

_XYZW = np.array([1, 2, 3, 0])  # wxyz -> xyzw

_PLOT_SCHEMA = (plots.SCHEMA_NAME, plots.SCHEMA_ENCODING, plots.SCHEMA_TEXT)


def _topic(path: str) -> str:
    return "/" + path.strip("/")


class Sinks:
    """The writer thread's side of a run log (see the module doc)."""

    def __init__(self, rec: rr.RecordingStream, rrd_path: Path, mcap_path: Path) -> None:
        self.rec, self.rrd_path = rec, rrd_path
        self.cols = ColumnBuffer(rec)
        self.mcap = McapSink(mcap_path)
        self.rrd_failed = False
        self._static: set[Any] = set()
        self._tf_msgs: dict[tuple[str, tuple[str, ...]], msgs.FrameTransformsMessage] = {}
        self._apply: dict[str, Callable[[str, Any, Any], None]] = {
            "scalars": self._scalars,
            "joints": self._joints,
            "transforms": self._transforms,
            "image": self._image,
            "points": self._points,
            "line_strip": self._line_strip,
            "text": self._text,
            "blueprint": self._blueprint,
        }

    def apply(self, item: Item) -> None:
        kind, path, times, payload, _ = item
        self._apply[kind](path, times, payload)

    # ----------------------------------------------------------------------------- items
    def _once(self, key: Any, path: str, make: Callable[[], Any]) -> None:
        if key not in self._static:
            self._static.add(key)
            self.rec.log(path, make(), static=True)

    def _set_time(self, times: Any) -> None:
        frame, sim, ns = times
        if frame is not None:
            self.rec.set_time("frame", sequence=frame)
        if sim is not None:
            self.rec.set_time("sim_time", duration=sim)
        self.rec.set_time("wall_time", timestamp=np.datetime64(ns, "ns"))

    def _scalars(self, path: str, times: Any, payload: Any) -> None:
        names, vals = payload  # names ("",): a lone float logged at ``path`` itself
        self.cols.add(path, "scalars", names, times, np.fromiter(vals.values(), float).reshape(-1, 1))
        self.mcap.write(_topic(path), msgs.scalars(times[2], times[0], times[1], vals), times[2])
        self._plot(f"{_topic(path)}/plot", times[2], tuple(vals), tuple(vals.values()))

    def _joints(self, path: str, times: Any, payload: Any) -> None:
        names, labels, cols = payload
        key = f"{path}|{','.join(labels)}"
        if key not in self._static:
            for name in names:
                self._once(f"{key}|{name}", f"{path}/{name}", lambda: rr.SeriesLines(names=list(labels)))
            self._static.add(key)
        self.cols.add(path, "scalars", names, times, np.stack(cols, axis=1))
        series = dict(zip(labels, cols, strict=True))
        msg = msgs.joint_state(
            times[2], times[0], times[1], names, series.get("commanded"), series.get("achieved")
        )
        self.mcap.write(_topic(path), msg, times[2])
        for label, values in series.items():
            self._plot(f"{_topic(path)}/{label}", times[2], names, values.tolist())

    def _plot(self, topic: str, ns: int, names: Sequence[str], values: Sequence[float]) -> None:
        """The same series on a ``sensor_msgs/msg/JointState`` channel, which rerun plots (:mod:`mimic.runlog.plots`)."""
        data = plots.joint_state_cdr(ns, names, values)
        self.mcap.write_encoded(topic, _PLOT_SCHEMA, plots.MESSAGE_ENCODING, data, ns)

    def _transforms(self, path: str, times: Any, payload: Any) -> None:
        names, pos, quat, axis_length, wxyz = payload
        if wxyz:
            quat = quat.take(_XYZW, axis=1)
        if (path, names) not in self._static:
            for name in names:
                self._once(f"{path}/{name}", f"{path}/{name}", lambda: rr.TransformAxes3D(axis_length))
            self._static.add((path, names))
        self.cols.add(path, "transforms", names, times, pos, quat)
        make = self._tf_msgs.get((path, names))
        if make is None:
            make = self._tf_msgs[(path, names)] = msgs.FrameTransformsMessage(path, names)
        self.mcap.write(_topic(path), make(times[2], pos, quat), times[2])

    def _image(self, path: str, times: Any, payload: Any) -> None:
        import cv2

        arr, quality = payload
        bgr = arr if arr.ndim == 2 else cv2.cvtColor(arr, cv2.COLOR_RGB2BGR)
        ok, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
        if not ok:
            raise ValueError(f"run log {path!r}: OpenCV could not JPEG-encode an image of shape {arr.shape}")
        jpeg = buf.tobytes()
        self._set_time(times)
        self.rec.log(path, rr.EncodedImage(contents=jpeg, media_type="image/jpeg"))
        self.mcap.write(_topic(path), msgs.compressed_image(times[2], path, jpeg), times[2])

    def _points(self, path: str, times: Any, payload: Any) -> None:
        xyz, colors, radii = payload
        self._set_time(times)
        self.rec.log(path, rr.Points3D(xyz, colors=colors, radii=radii))
        frame_id = path.rpartition("/")[0] or path
        self.mcap.write(
            _topic(path), msgs.scene_points(times[2], frame_id, path, xyz, colors, radii), times[2]
        )

    def _line_strip(self, path: str, times: Any, payload: Any) -> None:
        xyz, color, width = payload
        self._set_time(times)
        self.rec.log(path, rr.LineStrips3D([xyz], colors=color, radii=width / 2))
        frame_id = path.rpartition("/")[0] or path
        msg = msgs.scene_line_strip(times[2], frame_id, path, xyz, color, width)
        self.mcap.write(_topic(path), msg, times[2])

    def _text(self, path: str, times: Any, payload: Any) -> None:
        command, message, level = payload
        self._set_time(times)
        self.rec.log(path, rr.TextLog(message, level=level.upper()))
        self.mcap.write(_topic(path), msgs.log_message(times[2], command, message, level), times[2])

    def _blueprint(self, path: str, times: Any, blueprint: Any) -> None:
        self.rec.send_blueprint(blueprint, make_active=True, make_default=True)

    # ----------------------------------------------------------------------------- files
    def _rrd_stopped(self) -> str | None:
        """Why rerun's file writer cannot go on, seen from outside (it reports a failed write only in
        its own log, and a flush may then block): the file at the process's size limit, or no room left."""
        soft, _ = resource.getrlimit(resource.RLIMIT_FSIZE)
        try:
            size = os.path.getsize(self.rrd_path)
            free = shutil.disk_usage(self.rrd_path.parent).free
        except OSError as e:
            return e.strerror or str(e)
        if soft != resource.RLIM_INFINITY and size >= soft:
            return "File too large"
        if free == 0:
            return "No space left on device"
        return None

    def _check_rrd(self, *, blocking_s: float) -> None:
        """Start rerun's flush (wait at most ``blocking_s``); a stopped file writer raises :class:`WriteFailedError`."""
        why = self._rrd_stopped()
        if why is None:
            try:
                self.rec.flush(timeout_sec=blocking_s)
            except RuntimeError as e:  # "File-writer thread shut down prematurely", or "Flush timed out"
                why = self._rrd_stopped() or (None if "timed out" in str(e).lower() else str(e))
        if why is not None:
            self.rrd_failed = True
            raise WriteFailedError(self.rrd_path, f"{why} (rerun's file writer stopped)")

    def flush(self) -> None:
        """The buffered rerun columns and rerun's file sink first (waited for at most 2 s, and only
        when it can still write: see :meth:`_rrd_stopped`), then MCAP (a closed chunk). In this
        order a kill between the two leaves ``run.rrd`` ahead of ``run.mcap``, never behind."""
        self.cols.send()
        self._check_rrd(blocking_s=2.0)
        self.mcap.flush()

    def finish(self) -> None:
        """The last columns, the MCAP summary and footer, the RRD footer; check that it was written.

        A file writer that stopped is never waited for (its flush or disconnect could block for good).
        """
        self.cols.send()
        self.mcap.close()
        self._check_rrd(blocking_s=30.0)
        self.rec.disconnect()  # drops the file sink, which writes the RRD footer
        try:
            footer = bool(rerun_bindings.check_for_rrd_footer(str(self.rrd_path)))
        except (OSError, RuntimeError, ValueError):  # a torn tail
            footer = False
        if not footer:
            raise WriteFailedError(
                self.rrd_path, self._rrd_stopped() or "rerun could not finish the file (no RRD footer)"
            )

    def abort(self) -> None:
        """After a failed write: close what can still be closed without waiting on a stopped writer."""
        with contextlib.suppress(Exception):
            self.mcap.close()
        closed = False
        if not self.rrd_failed and self._rrd_stopped() is None:
            # rerun's writer may have failed a moment ago without saying so yet: then its disconnect
            # blocks for good. Try it on a daemon thread and wait a bounded time, never for good.
            closer = threading.Thread(target=self._close_rrd_quietly, name="mimic-rrd-close", daemon=True)
            closer.start()
            closer.join(timeout=ABORT_WAIT_S)
            closed = not closer.is_alive()
        if not closed:
            # A file writer that stopped (or a close that is stuck) is never waited for, and rerun's
            # at-exit shutdown would wait on it for good: the process could not exit.
            rr.unregister_shutdown()
        # The same holds for the RecordingStream's __del__: it sweeps rerun's orphaned recordings,
        # and that sweep waits on a file writer that failed after the close, at interpreter exit
        # (seen on a full disk under load). The stream is kept alive and its sweep is a no-op.
        self.rec._disconnect_orphaned_recordings = lambda: None
        _ABORTED.append(self.rec)

    def _close_rrd_quietly(self) -> None:
        with contextlib.suppress(Exception):
            self.cols.send()
            self.rec.disconnect()
