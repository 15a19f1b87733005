"""Read a run log's MCAP back, including one cut short by ``kill -9``.

A finished ``run.mcap`` has a summary section and footer; :func:`read_mcap` reads it with CRC
checks. A killed run's file ends somewhere inside a record (the writer flushes whole chunks every
~1 s, but the kill can land in the middle of a write). The reader walks the records in order,
decodes every complete chunk whose CRC matches, skips a torn or corrupt chunk (counting it) and
stops at the truncation, so everything up to the last flush is recovered.
"""

from __future__ import annotations

import json
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import zstandard
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from google.protobuf.message import DecodeError
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Footer, Message, Schema
from mcap.stream_reader import CRCValidationError, StreamReader, breakup_chunk
from mcap.summary import Summary
from mcap_ros2.decoder import DecoderFactory

from mimic.runlog.schemas import to_dict

DECODE_ERRORS = (McapError, CRCValidationError, zstandard.ZstdError, struct.error, ValueError, EOFError)


@dataclass
class McapContents:
    """What an MCAP file holds: schemas and channels by id, messages in file order.

    ``messages`` are ``(topic, log_time_ns, decoded)`` with ``decoded`` a dict: a protobuf message
    decoded with the schema stored in the file (:func:`mimic.runlog.schemas.to_dict`), a ROS 2 CDR
    message of a plot channel decoded with its ``ros2msg`` schema, or parsed JSON (raw bytes for any
    other encoding). ``complete`` is True when the footer was read (the writer
    closed the file); ``skipped_chunks`` counts torn or CRC-failing chunks left out.
    """

    path: Path
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    messages: list[tuple[str, int, Any]] = field(default_factory=list)
    complete: bool = False
    skipped_chunks: int = 0
    summary: Summary | None = None
    _classes: dict[int, Any] = field(default_factory=dict, repr=False)  # schema id -> message class
    _ros2: dict[int, Any] = field(default_factory=dict, repr=False)  # schema id -> CDR decoder

    def message_class(self, schema_id: int) -> Any:
        """The protobuf message class of schema ``schema_id`` (built from its FileDescriptorSet)."""
        if schema_id not in self._classes:
            schema = self.schemas[schema_id]
            pool = descriptor_pool.DescriptorPool()
            files = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
            for fd in files.file:
                pool.Add(fd)
            self._classes[schema_id] = message_factory.GetMessageClass(
                pool.FindMessageTypeByName(schema.name)
            )
        return self._classes[schema_id]

    def decode_cdr(self, schema_id: int, data: bytes) -> Any:
        """A ROS 2 CDR message (a plot channel) as a dict of its fields, by ``mcap_ros2``'s decoder."""
        if schema_id not in self._ros2:
            self._ros2[schema_id] = DecoderFactory().decoder_for("cdr", self.schemas[schema_id])
        decode = self._ros2[schema_id]
        try:
            return _plain(decode(data)) if decode is not None else data
        except (McapError, struct.error, ValueError, IndexError, UnicodeDecodeError):
            return data

    def counts(self) -> dict[str, int]:
        """Message count per topic."""
        out: dict[str, int] = {}
        for topic, _, _ in self.messages:
            out[topic] = out.get(topic, 0) + 1
        return out

    def on(self, topic: str) -> list[Any]:
        """The decoded messages of ``topic`` in order."""
        return [m for t, _, m in self.messages if t == topic]

    def schema_of(self, topic: str) -> str | None:
        """The schema name of ``topic``'s channel."""
        for ch in self.channels.values():
            if ch.topic == topic:
                s = self.schemas.get(ch.schema_id)
                return s.name if s else None
        return None


def _plain(value: Any) -> Any:
    """A decoded ROS 2 message (``SimpleNamespace``-like, nested) as dicts and lists."""
    slots = getattr(value, "__slots__", None) or (vars(value) if hasattr(value, "__dict__") else None)
    if slots is not None and not isinstance(value, (str, bytes)):
        names = slots if not isinstance(slots, dict) else list(slots)
        return {n: _plain(getattr(value, n)) for n in names if not n.startswith("_")}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def _take(out: McapContents, record: Any) -> None:
    if isinstance(record, Schema):
        out.schemas[record.id] = record
    elif isinstance(record, Channel):
        out.channels[record.id] = record
    elif isinstance(record, Message):
        ch = out.channels.get(record.channel_id)
        topic = ch.topic if ch else f"<channel {record.channel_id}>"
        data: Any = record.data
        if ch is not None and ch.message_encoding == "protobuf" and ch.schema_id in out.schemas:
            try:
                data = to_dict(out.message_class(ch.schema_id).FromString(record.data))
            except DecodeError:
                data = record.data
        elif ch is not None and ch.message_encoding == "cdr" and ch.schema_id in out.schemas:
            data = out.decode_cdr(ch.schema_id, record.data)  # a plot channel (mimic.runlog.plots)
        elif ch is None or ch.message_encoding == "json":  # a channel lost with a torn chunk: try JSON
            try:
                data = json.loads(record.data)
            except ValueError:
                data = record.data
        out.messages.append((topic, record.log_time, data))


def read_mcap(path: Path | str) -> McapContents:
    """Every message of ``path`` that can be proven intact (chunk CRCs checked), in file order.

    Raises ``FileNotFoundError`` for a missing file and ``McapError`` when the file does not start
    with the MCAP magic.
    """
    path = Path(path)
    out = McapContents(path=path)
    with open(path, "rb") as f:
        records = StreamReader(f, emit_chunks=True).records
        while True:
            try:
                record = next(records)
            except StopIteration:
                break
            except DECODE_ERRORS as e:
                if isinstance(e, McapError) and "invalid magic" in str(e) and not out.schemas:
                    raise
                break  # truncated: the rest of the file is a torn record
            if isinstance(record, Chunk):
                try:
                    inner = breakup_chunk(record, validate_crc=True)
                except DECODE_ERRORS:
                    out.skipped_chunks += 1
                    continue
                for r in inner:
                    _take(out, r)
            elif isinstance(record, Footer):
                out.complete = True
            else:
                _take(out, record)
    if out.complete:
        with open(path, "rb") as f:
            out.summary = make_reader(f).get_summary()
    return out
