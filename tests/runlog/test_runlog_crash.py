"""Crash safety: a run killed with SIGKILL leaves readable run.mcap / run.rrd and is reported crashed;
the MCAP reader recovers truncated and corrupted files."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader

from mimic.runlog import RunLog, read_mcap, run_status
from mimic.runlog.rrd import has_footer, recover_rrd, rrd_row_counts, verify_rrd
from mimic.runlog.schemas import to_dict

CHILD = textwrap.dedent(
    """
    import sys, time
    import numpy as np
    from mimic.runlog import RunLog
    log = RunLog("killme", root=sys.argv[1])
    print("DIR", log.dir, flush=True)
    i = 0
    while True:
        log.set_time(frame=i, sim_time=0.01 * i)
        log.joints("robot/joints", ["a", "b"], commanded=[i, 0.0], achieved=[i, 1.0])
        log.transforms("world/robot", {"hand": ([0.0, 0.0, 0.001 * i], [0.0, 0.0, 0.0, 1.0])})
        log.scalars("step", float(i))
        if i % 10 == 0:
            log.image("camera/front", np.full((16, 16, 3), i % 255, np.uint8))
        print("FRAME", i, time.time(), flush=True)
        i += 1
        time.sleep(0.01)
    """
)


def _kill_mid_run(tmp_path, run_for_s: float = 3.0):
    """Start the child, let it log for ``run_for_s`` after its first frame, SIGKILL it.

    Returns ``(run_dir, {frame: wall time printed after logging it})``.
    """
    script = tmp_path / "child.py"
    script.write_text(CHILD)
    proc = subprocess.Popen(
        [sys.executable, str(script), str(tmp_path / "rec")], stdout=subprocess.PIPE, text=True
    )
    frames: dict[int, float] = {}
    run_dir = None
    t_first = None
    deadline = time.time() + 120
    for line in proc.stdout:
        if line.startswith("DIR"):
            run_dir = line.split(maxsplit=1)[1].strip()
        elif line.startswith("FRAME"):
            _, i, t = line.split()
            frames[int(i)] = float(t)
            t_first = t_first or time.time()
            if time.time() - t_first > run_for_s:
                break
        if time.time() > deadline:
            break
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    proc.stdout.close()
    assert proc.returncode == -signal.SIGKILL
    return Path(run_dir), frames


def test_kill_9_leaves_readable_logs_and_a_crashed_status(tmp_path):
    run_dir, frames = _kill_mid_run(tmp_path)
    last_printed = max(frames)
    assert last_printed > 100, "the child logged too little to test anything"

    # run.json: written at start, never finished -> crashed (and persisted as such on request)
    assert json.loads((run_dir / "run.json").read_text())["status"] == "running"
    assert run_status(run_dir) == "crashed"
    assert run_status(run_dir, update=True) == "crashed"
    assert json.loads((run_dir / "run.json").read_text())["status"] == "crashed"

    # run.mcap: no summary/footer, but every flushed frame is there, in order, up to ~1 s before the kill
    contents = read_mcap(run_dir / "run.mcap")
    assert not contents.complete and contents.skipped_chunks <= 1
    steps = [int(m["values"]["value"]) for m in contents.on("/step")]
    assert steps == list(range(len(steps)))
    last_saved = steps[-1]
    lost_s = frames[last_printed] - frames[last_saved]
    print(
        f"kill -9 after {last_printed + 1} frames: {last_saved + 1} recovered, {lost_s:.2f} s of logging lost"
    )
    # the writer thread flushes every 0.5 s: a killed run keeps all but (at most) its last second
    assert lost_s < 1.0, f"lost {lost_s:.2f} s of logging (flush interval 0.5 s)"
    assert [m["frame"] for m in contents.on("/robot/joints")] == list(range(len(steps)))

    # run.rrd: no footer; verifies without the footer check; the recovered copy verifies fully
    rrd = run_dir / "run.rrd"
    assert not has_footer(rrd)
    assert not verify_rrd(rrd)[0]
    ok, out = verify_rrd(rrd, footers=False)
    assert ok, out
    rows = rrd_row_counts(rrd)
    assert rows["/step"] >= len(steps) - 1  # the rerun half flushes right after the MCAP half
    fixed = recover_rrd(rrd, tmp_path / "recovered.rrd")
    ok, out = verify_rrd(fixed)
    assert ok, out
    assert has_footer(fixed) and rrd_row_counts(fixed)["/step"] == rows["/step"]


@pytest.fixture(scope="module")
def finished_mcap(tmp_path_factory):
    """A complete run.mcap with 300 frames flushed in many chunks (one flush every 20 frames)."""
    with RunLog("chunks", root=tmp_path_factory.mktemp("rec"), flush_interval_s=3600) as log:
        for i in range(300):
            log.set_time(frame=i)
            log.scalars("step", float(i))
            log.joints("j", ["a"], achieved=[float(i)])
            if i % 20 == 19:
                log.flush()
    return log.mcap_path


def test_reader_matches_the_mcap_reader_on_a_complete_file(finished_mcap):
    ours = read_mcap(finished_mcap)
    with open(finished_mcap, "rb") as f:
        theirs = [
            (
                ch.topic,
                m.log_time,
                ours.decode_cdr(s.id, m.data)
                if ch.message_encoding == "cdr"
                else to_dict(ours.message_class(s.id).FromString(m.data)),
            )
            for s, ch, m in make_reader(f).iter_messages(log_time_order=False)
        ]
    assert ours.complete and ours.summary is not None
    assert ours.messages == theirs and len(theirs) == 1200  # /step, /j and their plot channels


@pytest.mark.parametrize("fraction", [0.15, 0.5, 0.85, 0.999])
def test_reader_recovers_a_truncated_file(finished_mcap, tmp_path, fraction):
    data = finished_mcap.read_bytes()
    n_cut = int(len(data) * fraction)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[:n_cut])
    with open(finished_mcap, "rb") as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    whole = sum(ci.chunk_start_offset + ci.chunk_length <= n_cut for ci in chunks)
    full = read_mcap(finished_mcap).on("/step")
    got = read_mcap(cut)
    assert not got.complete
    steps = got.on("/step")
    assert len(steps) == 20 * whole  # exactly the chunks that end before the cut (20 frames each)
    assert steps == full[: len(steps)]


def test_reader_skips_a_corrupt_chunk(finished_mcap, tmp_path):
    data = bytearray(finished_mcap.read_bytes())
    with open(finished_mcap, "rb") as f:
        idx = make_reader(f).get_summary().chunk_indexes[5]
    mid = idx.chunk_start_offset + idx.chunk_length // 2
    data[mid] ^= 0xFF
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    got = read_mcap(bad)
    assert got.skipped_chunks == 1
    steps = [int(m["values"]["value"]) for m in got.on("/step")]
    assert len(steps) == 280 and 100 not in steps and 0 in steps and 299 in steps


def test_reader_refuses_a_non_mcap_file(tmp_path):
    p = tmp_path / "x.mcap"
    p.write_bytes(b"not an mcap file at all")
    from mcap.exceptions import McapError

    with pytest.raises(McapError):
        read_mcap(p)


def test_a_run_left_open_is_closed_as_an_error_at_exit(tmp_path):
    script = "import sys\nfrom mimic.runlog import RunLog\nlog = RunLog('leftopen', root=sys.argv[1])\nlog.scalars('x', 1.0)\n"
    subprocess.run([sys.executable, "-c", script, str(tmp_path)], check=True, timeout=120)
    (run_dir,) = tmp_path.iterdir()
    doc = json.loads((run_dir / "run.json").read_text())
    assert doc["status"] == "error" and doc["error"] == "the process exited without closing the run log"
    assert read_mcap(run_dir / "run.mcap").complete and verify_rrd(run_dir / "run.rrd")[0]


@pytest.mark.parametrize("stopped", [True, False])
def test_a_stopped_rrd_writer_is_not_waited_for_at_exit(tmp_path, monkeypatch, stopped):
    """After a failed write, rerun's at-exit shutdown must not wait on a file writer that stopped
    (it would wait for good: the process could not exit); a writer that can still close is closed.
    Either way the stream's own __del__ sweep of orphaned recordings, which would wait on a writer
    that failed after the close, never runs: the stream is kept, its sweep a no-op."""
    from mimic.runlog import sinks

    calls: list[str] = []
    monkeypatch.setattr(sinks.rr, "unregister_shutdown", lambda: calls.append("unregistered"))
    log = RunLog("abort", root=tmp_path)
    log.scalars("x", 1.0)
    log.flush()
    log._sinks.rrd_failed = stopped  # as the flush check leaves it when the file writer stopped
    swept: list[str] = []
    log._sinks.rec._disconnect_orphaned_recordings = lambda: swept.append("swept")
    log._sinks.abort()
    assert calls == (["unregistered"] if stopped else [])
    assert log._sinks.rec in sinks._ABORTED
    log._sinks.rec._disconnect_orphaned_recordings()
    assert swept == []
    if not stopped:  # closed: the footer was written
        assert has_footer(log.rrd_path)
    log.close("failed", "test", raise_on_failure=False)
