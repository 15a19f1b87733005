"""The MCAP half of the run log: protobuf channels, one per logged path, flushed in chunks.

The file is written with ``mcap.writer.Writer`` (zstd-compressed chunks with CRCs, message
indexes, statistics and a summary section at :meth:`McapSink.close`). For crash safety the chunk
in progress is closed and written to disk every ``flush_interval_s`` (a chunk per flush): after a
``kill -9`` everything up to the last flush is in complete, CRC-checked chunks, and
:func:`mimic.runlog.reader.read_mcap` reads it back although the summary and footer are missing.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable
from pathlib import Path

from google.protobuf.message import Message
from mcap.writer import CompressionType, Writer

from mimic.runlog.schemas import file_descriptor_set


class McapSink:
    """Protobuf-encoded MCAP channels keyed by topic; thread-safe (one lock around the writer).

    ``write(topic, msg, log_time_ns)`` registers the message's schema (by its full name, as a
    ``FileDescriptorSet``) and the channel on first use. ``flush()`` ends the current chunk and writes it to disk (with ``fsync``
    when ``fsync=True``); ``close()`` writes the summary section and footer.
    """

    def __init__(self, path: Path, *, chunk_size: int = 1 << 20, fsync: bool = False) -> None:
        self.path = Path(path)
        self._file = open(self.path, "wb")  # noqa: SIM115  (closed in close())
        self._writer = Writer(
            self._file, chunk_size=chunk_size, compression=CompressionType.ZSTD, enable_crcs=True
        )
        self._writer.start(profile="", library="mimic")
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._lock = threading.Lock()
        self._fsync = fsync
        self._dirty = False
        self._closed = False
        self.counts: dict[str, int] = {}

    def write(self, topic: str, msg: Message, log_time_ns: int) -> None:
        """Append the protobuf message ``msg`` to channel ``topic``."""
        data = msg.SerializeToString()
        with self._lock:
            if self._closed:
                return
            cid = self._channels.get(topic)
            if cid is None:
                cid = self._register(topic, msg)
            self._writer.add_message(cid, log_time=log_time_ns, data=data, publish_time=log_time_ns)
            self.counts[topic] = self.counts.get(topic, 0) + 1
            self._dirty = True

    def _register(self, topic: str, msg: Message) -> int:
        name = msg.DESCRIPTOR.full_name
        sid = self._schemas.get(name)
        if sid is None:
            sid = self._writer.register_schema(name=name, encoding="protobuf", data=file_descriptor_set(msg))
            self._schemas[name] = sid
        cid = self._writer.register_channel(topic=topic, message_encoding="protobuf", schema_id=sid)
        self._channels[topic] = cid
        return cid

    def flush(self) -> None:
        """Close the chunk in progress and push it to the OS (and to disk with ``fsync``)."""
        with self._lock:
            if self._closed or not self._dirty:
                return
            self._writer.flush()
            if self._fsync:
                os.fsync(self._file.fileno())
            self._dirty = False

    def close(self) -> None:
        """Write the last chunk, the summary section (schemas, channels, statistics, indexes), the footer."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            self._writer.finish()
            self._file.close()


class PeriodicFlusher:
    """A daemon thread calling ``flush()`` every ``interval_s`` until :meth:`stop`.

    An ``OSError`` in a flush (disk full, file removed) stops the thread and is kept in
    :attr:`error` for the owner to report; ``last_flush_s`` is the duration of the last flush.
    """

    def __init__(self, flush: Callable[[], None], interval_s: float) -> None:
        self._flush, self._interval = flush, interval_s
        self.error: OSError | None = None
        self.last_flush_s = 0.0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="mimic-runlog-flush", daemon=True)
        self._thread.start()

    def _loop(self) -> None:
        while not self._stop.wait(self._interval):
            t0 = time.monotonic()
            try:
                self._flush()
            except OSError as e:
                self.error = e
                return
            self.last_flush_s = time.monotonic() - t0

    def stop(self) -> None:
        """Stop the thread (waits for a flush in progress)."""
        self._stop.set()
        self._thread.join(timeout=5.0)
