"""The MCAP half of the run log: protobuf channels, one per logged path, flushed in chunks.

The file is written with ``mcap.writer.Writer`` (zstd-compressed chunks with CRCs, message
indexes, statistics and a summary section at :meth:`McapSink.close`). For crash safety the chunk
in progress is closed and written to disk at every flush (a chunk per flush): after a ``kill -9``
everything up to the last flush is in complete, CRC-checked chunks, and
:func:`mimic.runlog.reader.read_mcap` reads it back although the summary and footer are missing.
A write that fails (disk full, file-size limit) raises :class:`mimic.errors.WriteFailedError`
naming the file; the sink then writes nothing more and :meth:`McapSink.close` only closes the file.
"""

from __future__ import annotations

import contextlib
import os
import threading
from pathlib import Path

from google.protobuf.message import Message
from mcap.writer import CompressionType, Writer

from mimic.errors import WriteFailedError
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
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._lock = threading.Lock()
        self._fsync = fsync
        self._dirty = False
        self._closed = False
        self.failed: WriteFailedError | None = None
        self.counts: dict[str, int] = {}
        with self._lock, self._writing():
            self._writer.start(profile="", library="mimic")

    def _writing(self) -> _Guard:
        return _Guard(self)

    def write(self, topic: str, msg: Message, log_time_ns: int) -> None:
        """Append the protobuf message ``msg`` to channel ``topic``."""
        data = msg.SerializeToString()
        with self._lock:
            if self._closed or self.failed is not None:
                return
            with self._writing():
                cid = self._channels.get(topic)
                if cid is None:
                    cid = self._register(topic, msg)
                self._writer.add_message(cid, log_time=log_time_ns, data=data, publish_time=log_time_ns)
            self.counts[topic] = self.counts.get(topic, 0) + 1
            self._dirty = True

    def write_encoded(
        self, topic: str, schema: tuple[str, str, bytes], message_encoding: str, data: bytes, log_time_ns: int
    ) -> None:
        """Append already-encoded ``data`` to channel ``topic``; ``schema`` is ``(name, encoding, data)``."""
        with self._lock:
            if self._closed or self.failed is not None:
                return
            with self._writing():
                cid = self._channels.get(topic)
                if cid is None:
                    sid = self._schemas.get(schema[0])
                    if sid is None:
                        sid = self._schemas[schema[0]] = self._writer.register_schema(*schema)
                    cid = self._writer.register_channel(
                        topic=topic, message_encoding=message_encoding, schema_id=sid
                    )
                    self._channels[topic] = cid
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
            if self._closed or self.failed is not None or not self._dirty:
                return
            with self._writing():
                self._writer.flush()
                self._file.flush()
                if self._fsync:
                    os.fsync(self._file.fileno())
            self._dirty = False

    def close(self) -> None:
        """Write the last chunk, the summary section (schemas, channels, statistics, indexes), the footer."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            try:
                if self.failed is None:
                    with self._writing():
                        self._writer.finish()
                        self._file.flush()
            finally:
                with contextlib.suppress(OSError):  # the buffered tail of a failed file: lost either way
                    self._file.close()


class _Guard:
    """Turns an ``OSError`` of the sink's file into a :class:`WriteFailedError` naming it (once)."""

    def __init__(self, sink: McapSink) -> None:
        self._sink = sink

    def __enter__(self) -> None:
        return None

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: object) -> None:
        if isinstance(exc, OSError):
            self._sink.failed = WriteFailedError(self._sink.path, exc.strerror or str(exc))
            raise self._sink.failed from exc
