"""Buffered columnar logging to rerun: the cheap path for per-step scalars, joints and transforms.

A row-wise ``rec.log`` costs ~0.1 ms per entity here (2 shared cores), so 14 joints + 20 links
logged at 100 Hz would take most of the loop. Instead each step appends its values to a per-entity
buffer (a few µs) and :meth:`ColumnBuffer.send` ships every buffer with one ``rec.send_columns``
per entity (time columns ``frame``/``sim_time``/``wall_time`` + component columns). The run log
sends at every flush (every 0.5 s) and at close, so a ``kill -9`` loses the same (under 1 s) in
``run.rrd`` as in ``run.mcap``.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np
import rerun as rr

#: (frame, sim_time s, wall_time ns) of one row; frame/sim_time may be unset (None)
Times = tuple[int | None, float | None, int]


@dataclass
class _Rows:
    frames: list[int | None] = field(default_factory=list)
    sims: list[float | None] = field(default_factory=list)
    walls: list[int] = field(default_factory=list)
    values: list[tuple[np.ndarray, ...]] = field(default_factory=list)


def _segments(rows: _Rows) -> Iterator[tuple[slice, bool, bool]]:
    """Maximal runs of rows that have the same set of timelines (a column needs a value per row)."""
    start = 0
    n = len(rows.walls)
    for i in range(1, n + 1):
        if (
            i == n
            or (rows.frames[i] is None) != (rows.frames[start] is None)
            or ((rows.sims[i] is None) != (rows.sims[start] is None))
        ):
            yield slice(start, i), rows.frames[start] is not None, rows.sims[start] is not None
            start = i


class ColumnBuffer:
    """Rows per ``(path, kind, names)`` waiting for :meth:`send`; one row per logging call.

    - ``scalars``: one array (n, k): ``k`` series on each of the entities ``path/names[i]``
      (``names == ("",)`` means the entity ``path`` itself);
    - ``transforms``: ``(translation_m (n, 3), quat_xyzw (n, 4))`` of the entities ``path/names[i]``.

    Thread-safe: :meth:`add` and :meth:`send` may run on different threads.
    """

    def __init__(self, rec: rr.RecordingStream) -> None:
        self._rec = rec
        self._rows: dict[tuple[str, str, tuple[str, ...]], _Rows] = {}
        self._lock = threading.Lock()

    def add(self, path: str, kind: str, names: tuple[str, ...], times: Times, *values: np.ndarray) -> None:
        with self._lock:
            rows = self._rows.get((path, kind, names))
            if rows is None:
                rows = self._rows[(path, kind, names)] = _Rows()
            rows.frames.append(times[0])
            rows.sims.append(times[1])
            rows.walls.append(times[2])
            rows.values.append(values)

    def send(self) -> int:
        """Send everything buffered; returns the number of rows sent."""
        with self._lock:
            pending, self._rows = self._rows, {}
        sent = 0
        for (path, kind, names), rows in pending.items():
            for seg, has_frame, has_sim in _segments(rows):
                indexes = [
                    rr.TimeColumn("wall_time", timestamp=np.asarray(rows.walls[seg], dtype="datetime64[ns]"))
                ]
                if has_frame:
                    indexes.append(
                        rr.TimeColumn("frame", sequence=np.asarray(rows.frames[seg], dtype=np.int64))
                    )
                if has_sim:
                    indexes.append(
                        rr.TimeColumn("sim_time", duration=np.asarray(rows.sims[seg], dtype=np.float64))
                    )
                stacked = [
                    np.stack([v[j] for v in rows.values[seg]]) for j in range(len(rows.values[seg][0]))
                ]
                for i, name in enumerate(names):
                    entity = f"{path}/{name}" if name else path
                    self._rec.send_columns(entity, indexes=indexes, columns=self._columns(kind, stacked, i))
                sent += seg.stop - seg.start
        return sent

    @staticmethod
    def _columns(kind: str, stacked: list[np.ndarray], i: int) -> list[rr.ComponentColumn]:
        """Component columns of entity ``i`` from arrays stacked over rows (N, n, ...).

        Built from the component batches directly (what ``Scalars.columns`` /
        ``Transform3D.columns`` build, at a third of their Python overhead).
        """
        if kind == "scalars":
            v = stacked[0][:, i, :]
            batch = rr.components.ScalarBatch(np.ascontiguousarray(v, dtype=np.float64).reshape(-1))
            return [
                rr.ComponentColumn(
                    rr.Scalars.descriptor_scalars(), batch, lengths=np.full(len(v), v.shape[1])
                )
            ]
        if kind == "transforms":
            t = rr.components.Translation3DBatch(np.ascontiguousarray(stacked[0][:, i, :], dtype=np.float32))
            q = rr.components.RotationQuatBatch(np.ascontiguousarray(stacked[1][:, i, :], dtype=np.float32))
            return [
                rr.ComponentColumn(rr.Transform3D.descriptor_translation(), t),
                rr.ComponentColumn(rr.Transform3D.descriptor_quaternion(), q),
            ]
        raise ValueError(f"unknown column kind {kind!r}")
