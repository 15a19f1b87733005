"""The run-log overhead bench: what it logs, and that its figures are consistent."""

from __future__ import annotations

import math

from mimic.runlog import read_mcap
from mimic.runlog.bench import measure_runlog_overhead


def test_overhead_bench_logs_every_step_and_reports_consistent_figures(tmp_path):
    r = measure_runlog_overhead(steps=120, rate_hz=100.0, image_every=10, repeats=1, root=tmp_path)
    assert (r.joints, r.links, r.steps, r.period_us) == (14, 25, 120, 10_000.0)
    assert r.logged_step_us > r.bare_step_us > 0  # logging 14 joints + 25 poses costs something
    added = r.logged_step_us - r.bare_step_us
    assert math.isclose(r.pct_of_period, 100 * added / r.period_us)
    assert math.isclose(r.pct_of_bare, 100 * added / r.bare_step_us)
    (run_dir,) = tmp_path.iterdir()
    contents = read_mcap(run_dir / "run.mcap")
    assert contents.counts() == {"/robot/joints": 120, "/world/robot": 120, "/camera/front": 12}
    tf = contents.on("/world/robot")[-1]["transforms"]
    assert len(tf) == 25 and all(abs(sum(v**2 for v in t["rotation"].values()) - 1) < 1e-9 for t in tf)
