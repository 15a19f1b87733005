"""The long-recording bench: its measurement helpers, and a tiny recording through the real Recorder."""

from __future__ import annotations

import numpy as np
import pytest

from mimic.bench import long


def test_drift_takes_medians_of_the_first_and_last_window():
    cost = np.arange(1, 1001, dtype=np.int64) * 1000  # 1 µs … 1000 µs, linear in the call index
    start, end = long.drift(cost, window=0.05)
    assert (start, end) == (25.5, 975.5)  # medians of 1..50 and 951..1000 µs
    cost[10] = 10**9  # a 1-s outlier (GC pause, checkpoint) moves the median one rank; a mean by 20,000 µs
    assert long.drift(cost)[0] == 26.5


def test_episode_lengths_cover_the_recording():
    assert long.Scenario("x", 3600, 300, 0).episode_lengths() == [12_000] * 12
    assert long.Scenario("x", 10, 4, 0).episode_lengths() == [160, 160, 80]
    assert sum(long.FULL[0].episode_lengths()) == 144_000


def test_motion_is_smooth_and_bounded():
    q = long.motion(4000, 7, np.random.default_rng(1))
    assert q.shape == (4000, 7) and q.dtype == np.float32 and np.abs(q).max() <= 1.0
    step = np.abs(np.diff(q, axis=0)).max()
    assert 0 < step < 0.05  # < 2 rad/s at 40 Hz: teleoperation speed, no jumps


@pytest.mark.parametrize("cameras", [0, 2])
def test_tiny_recording_rows(tmp_path, cameras):
    sc = long.Scenario(f"tiny {cameras}", 6, 2, cameras)  # 240 frames, 3 episodes
    r = long.record(sc, tmp_path / "ds", progress=False)
    from lerobot.datasets.dataset_metadata import LeRobotDatasetMetadata

    meta = LeRobotDatasetMetadata("local/ds", root=tmp_path / "ds")
    assert (meta.total_frames, meta.total_episodes) == (240, 3)
    assert len(meta.video_keys) == cameras
    rows = {row.name.split(": ", 1)[1]: row for row in long.rows_for(sc, r, meta.total_frames)}
    assert set(rows) == {
        "add_frame, last 5 %",
        "peak RSS",
        "RSS growth, 2nd half",
        "throughput incl. save_episode",
        "frames in the dataset",
        "reopen at episode start, last episode",
    }
    assert rows["frames in the dataset"].met is True
    assert rows["add_frame, last 5 %"].baseline > 0 and np.isfinite(rows["add_frame, last 5 %"].value)
    assert rows["peak RSS"].value >= rows["peak RSS"].baseline > 50  # MiB; python + torch is far above 50
    assert (r["cost_ns"] > 0).all() and len(r["saves"]) == 3
    reopen = rows["reopen at episode start, last episode"]
    assert reopen.value == r["cost_ns"][160] / 1e6 and reopen.baseline == r["cost_ns"][80] / 1e6


@pytest.mark.slow
def test_quick_suite_runs():
    rows = long.run(quick=True)
    assert len(rows) == 5 * len(long.QUICK) + 1 + 1  # + reopen row of the 3-episode recording
    assert all(r.met for r in rows if "frames in the dataset" in r.name)


def test_paced_recording_keeps_real_time(tmp_path):
    sc = long.Scenario("paced", 2, 2, 0, paced=True)  # 80 frames fed at 40 Hz wall-clock
    r = long.record(sc, tmp_path / "ds", progress=False)
    assert r["wall_s"] >= (sc.frames - 1) / long.FPS
