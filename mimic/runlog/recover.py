"""Turn a killed run's files into ones that stock readers open.

A run killed with ``kill -9`` leaves ``run.mcap`` without its summary section and footer (stock
readers such as ``mcap.reader.make_reader`` raise ``RecordLengthLimitExceeded`` and rerun says the
summary is missing or corrupt) and ``run.rrd`` without its footer. :func:`recover_run` rewrites
both from what is provably intact (every complete, CRC-checked MCAP chunk; every complete rerun
chunk), writes the complete files in their place atomically and keeps the originals beside them
as ``run.killed.mcap`` / ``run.killed.rrd``. Nothing is lost that a reader could have read.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

from mcap.records import Chunk, Message
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import CompressionType, Writer

from mimic.errors import MimicError
from mimic.runlog.manifest import now_iso, read_manifest, run_status, write_atomic
from mimic.runlog.reader import DECODE_ERRORS, read_mcap
from mimic.runlog.rrd import has_footer, recover_rrd, verify_rrd


@dataclass
class Recovered:
    """What :func:`recover_run` did for one run folder."""

    run_dir: Path
    mcap_messages: int | None  # messages in the rewritten run.mcap (None: it was complete already)
    skipped_chunks: int  # torn or CRC-failing MCAP chunks left out
    rrd: bool  # run.rrd was rewritten


def rewrite_mcap(src: Path, dst: Path) -> tuple[int, int]:
    """Write every intact message of ``src`` into a complete MCAP ``dst``; ``(messages, skipped chunks)``."""
    contents = read_mcap(src)
    with open(src, "rb") as f:
        raw = _raw_messages(f)
    with open(dst, "wb") as f:
        writer = Writer(f, compression=CompressionType.ZSTD, enable_crcs=True)
        writer.start(profile="", library="mimic (recovered)")
        schema_ids = {
            sid: writer.register_schema(s.name, s.encoding, s.data) for sid, s in contents.schemas.items()
        }
        channel_ids = {
            cid: writer.register_channel(
                c.topic, c.message_encoding, schema_ids.get(c.schema_id, 0), c.metadata
            )
            for cid, c in contents.channels.items()
        }
        n = 0
        for channel_id, log_time, publish_time, sequence, data in raw:
            if channel_id in channel_ids:
                writer.add_message(channel_ids[channel_id], log_time, data, publish_time, sequence)
                n += 1
        writer.finish()
        f.flush()
        os.fsync(f.fileno())
    return n, contents.skipped_chunks


def _raw_messages(f: BinaryIO) -> list[tuple[int, int, int, int, bytes]]:
    """``(channel id, log time, publish time, sequence, data)`` of every intact message, in order."""
    out = []
    records = StreamReader(f, emit_chunks=True).records
    while True:
        try:
            record = next(records)
        except StopIteration:
            break
        except DECODE_ERRORS:
            break  # the torn tail
        inner = [record]
        if isinstance(record, Chunk):
            try:
                inner = breakup_chunk(record, validate_crc=True)
            except DECODE_ERRORS:
                continue
        out += [
            (r.channel_id, r.log_time, r.publish_time, r.sequence, r.data)
            for r in inner
            if isinstance(r, Message)
        ]
    return out


def recover_run(run_dir: Path | str) -> Recovered:
    """Make ``run_dir``'s ``run.mcap`` and ``run.rrd`` complete files (no-op for a closed run).

    Refuses a run whose process is still writing (status ``running``).
    """
    run_dir = Path(run_dir)
    try:
        status = run_status(run_dir, update=True)
    except (OSError, ValueError) as e:
        raise MimicError(f"{run_dir}: not a mimic run folder ({e})") from None
    if status == "running":
        raise MimicError(
            f"{run_dir}: the run is still running (pid {read_manifest(run_dir).get('pid')}); recover it after it ends"
        )
    mcap, rrd = run_dir / "run.mcap", run_dir / "run.rrd"
    messages, skipped = None, 0
    if mcap.is_file() and not read_mcap(mcap).complete:
        tmp = run_dir / ".run.mcap.recovering"
        messages, skipped = rewrite_mcap(mcap, tmp)
        os.replace(mcap, run_dir / "run.killed.mcap")
        os.replace(tmp, mcap)
    rewrote_rrd = False
    if rrd.is_file() and not has_footer(rrd):
        tmp = run_dir / ".run.rrd.recovering.rrd"
        recover_rrd(rrd, tmp)
        ok, out = verify_rrd(tmp)
        if not ok:
            tmp.unlink(missing_ok=True)
            raise MimicError(f"{rrd}: the recovered recording does not verify: {out[-500:]}")
        os.replace(rrd, run_dir / "run.killed.rrd")
        os.replace(tmp, rrd)
        rewrote_rrd = True
    if messages is not None or rewrote_rrd:
        doc = read_manifest(run_dir)
        doc["recovered"] = {
            "at": now_iso(),
            "mcap_messages": messages,
            "mcap_skipped_chunks": skipped,
            "rrd": rewrote_rrd,
            "originals": [p for p in ("run.killed.mcap", "run.killed.rrd") if (run_dir / p).exists()],
        }
        write_atomic(run_dir / "run.json", doc)
    return Recovered(run_dir, messages, skipped, rewrote_rrd)
