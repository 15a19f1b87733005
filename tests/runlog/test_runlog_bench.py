"""The run-log overhead bench: what it logs, and that its figures are consistent."""

from __future__ import annotations

import json
import math

from mimic.runlog import read_mcap
from mimic.runlog.bench import describe, measure_runlog_overhead


def test_overhead_bench_logs_every_step_and_reports_consistent_figures(tmp_path):
    r = measure_runlog_overhead(steps=120, rate_hz=100.0, image_every=10, repeats=1, root=tmp_path)
    assert (r.joints, r.links, r.steps, r.period_us, r.dropped) == (14, 25, 120, 10_000.0, 0)
    assert r.logged_step_us > 0 and r.bare_step_us > 0 and r.logged_cpu_us > 0
    assert math.isclose(r.pct_of_period, 100 * max(r.logged_step_us - r.bare_step_us, 0) / r.period_us)
    assert math.isclose(r.pct_cpu_of_period, 100 * max(r.logged_cpu_us - r.bare_cpu_us, 0) / r.period_us)
    assert r.load >= 0 and f"load average {r.load:.1f}" in describe(r)
    (run_dir,) = tmp_path.iterdir()
    contents = read_mcap(run_dir / "run.mcap")
    assert contents.counts() == {
        "/robot/joints": 120,
        "/robot/joints/commanded": 120,
        "/robot/joints/achieved": 120,
        "/world/robot": 120,
        "/camera/front": 12,
    }
    tf = contents.on("/world/robot")[-1]["transforms"]
    assert len(tf) == 25 and all(abs(sum(v**2 for v in t["rotation"].values()) - 1) < 1e-9 for t in tf)
    doc = json.loads((run_dir / "run.json").read_text())
    assert doc["runlog"]["dropped_total"] == 0 and doc["runlog"]["flushes"] >= 2  # 1.2 s at 0.5 s


def test_busy_processes_spin_beside_the_block_and_are_stopped_after_it():
    import os

    from mimic.runlog.bench import busy_processes

    with busy_processes(2) as procs:
        assert len(procs) == 2 and all(p.poll() is None for p in procs)  # running during the block
        pids = [p.pid for p in procs]
    assert all(p.returncode is not None for p in procs)  # stopped and reaped
    for pid in pids:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            continue
        raise AssertionError(f"busy process {pid} still exists after the block")


def test_overhead_bench_names_its_background_load(tmp_path):
    r = measure_runlog_overhead(steps=30, repeats=1, root=tmp_path, background=1)
    assert r.background == 1 and "+ 1 busy processes" in describe(r)
