"""Recorder, lock and readers: episodes round-trip, resume only on a matching spec, one writer."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys

import numpy as np
import pytest
from fake_kind import FakeConfig, FakeSource, expected_episode

from mimic.data.checkpoint import CHECKPOINT
from mimic.data.io import episode_frames, episode_video_frames, load_dataset
from mimic.data.lock import DatasetLock
from mimic.data.recorder import Recorder
from mimic.data.spec import DatasetSpec, read_episode_meta, vector
from mimic.errors import DatasetError, EpisodeIndexError, LockError


def record(root, n, cfg=None, seed=0, resume=False):
    src = FakeSource(cfg or FakeConfig())
    with Recorder(root, src.spec(), resume=resume) as rec:
        for i in range(rec.num_episodes, rec.num_episodes + n):
            for frame in src.episode(i, np.random.default_rng([seed, i])):
                rec.add_frame(frame)
            rec.save_episode(src.episode_meta())
    return src


def test_episodes_round_trip_and_resume(tmp_path):
    root = tmp_path / "ds"
    cfg = FakeConfig(frames=7)
    record(root, 2, cfg)
    record(root, 1, cfg, resume=True)
    ds = load_dataset(root)
    assert (ds.num_episodes, len(ds)) == (3, 21)
    for i in range(3):
        want = expected_episode(cfg, np.random.default_rng([0, i]))
        got = episode_frames(root, i)
        np.testing.assert_array_equal(got["action"], want["action"])
        np.testing.assert_array_equal(got["observation.state"], want["observation.state"])
        np.testing.assert_array_equal(got["frame_index"], np.arange(7))
        np.testing.assert_allclose(got["timestamp"], np.arange(7) / cfg.fps, atol=1e-6)
        assert set(got["episode_index"]) == {i}
    meta = read_episode_meta(root)
    assert [m["episode_index"] for m in meta] == [0, 1, 2]
    assert meta[2]["initial_q"] == pytest.approx(
        expected_episode(cfg, np.random.default_rng([0, 2]))["observation.state"][0, :2].tolist()
    )
    checkpoint = json.loads((root / CHECKPOINT).read_text())
    assert checkpoint["info"]["total_episodes"] == 3 and checkpoint["tasks"] == ["wave both joints"]
    with pytest.raises(
        EpisodeIndexError, match=rf"episode 3 is out of range for {root}: valid episodes are 0\.\.2"
    ):
        episode_frames(root, 3)


def test_video_frames_decode_what_was_recorded(tmp_path):
    root = tmp_path / "cam"
    cfg = FakeConfig(frames=6, camera=True)
    record(root, 2, cfg)
    frames = episode_video_frames(root, 1, "observation.images.cam")
    assert frames.shape == (6, 32, 32, 3) and frames.dtype == np.uint8
    bright_column = frames.mean(axis=(1, 3)).argmax(axis=1)  # the bar drawn at column 2t
    np.testing.assert_array_equal(bright_column, 2 * np.arange(6))
    with pytest.raises(
        DatasetError,
        match=re.escape(
            "has no video feature 'observation.images.nope'; video features: observation.images.cam"
        ),
    ):
        episode_video_frames(root, 0, "observation.images.nope")


@pytest.mark.parametrize("cut", [0.5, 0.0])
def test_a_truncated_video_is_a_dataset_error_naming_the_file(tmp_path, cut):
    """D4: `replay --camera` on a truncated mp4 ended in a decoder traceback."""
    root = tmp_path / "cam"
    record(root, 1, FakeConfig(frames=6, camera=True))
    (video,) = (root / "videos").rglob("*.mp4")
    video.write_bytes(video.read_bytes()[: int(video.stat().st_size * cut)])
    with pytest.raises(
        DatasetError, match=rf"^{re.escape(str(video))}: cannot decode 'observation.images.cam' of episode 0"
    ) as e:
        episode_video_frames(root, 0, "observation.images.cam")
    assert "truncated or corrupt" in str(e.value)


def test_resume_refuses_other_spec_listing_every_difference(tmp_path):
    root = tmp_path / "ds"
    src = record(root, 1)
    spec = src.spec()
    other = DatasetSpec(
        spec.kind, 20, {**spec.features, "action": vector(["a", "b", "c"])}, robot="other-arm", meta=spec.meta
    )
    with pytest.raises(DatasetError) as e:
        Recorder(root, other, resume=True)
    assert str(e.value) == (
        f"cannot resume {root}: it does not match this recording:\n"
        "  - fps: dataset has 10, recording has 20\n"
        "  - robot: dataset has 'fake-arm', recording has 'other-arm'\n"
        "  - feature 'action': dataset has float32[2], recording has float32[3] (names differ)"
    )
    with pytest.raises(DatasetError, match="already exists and is not empty; use --resume to append to it"):
        Recorder(root, spec)
    assert DatasetLock(root).acquire().held  # refused recorders released the lock


def test_second_recorder_is_locked_out_naming_the_holder(tmp_path):
    root = tmp_path / "ds"
    src = FakeSource(FakeConfig())
    with Recorder(root, src.spec()):
        with pytest.raises(LockError) as e:
            Recorder(root, src.spec(), resume=True)
        assert f"is locked by another mimic process (pid {os.getpid()}, recording fake since" in str(e.value)
    # a holder in another process
    code = "import sys,time; from mimic.data.lock import DatasetLock; l=DatasetLock(sys.argv[1],'test').acquire(); print('held', flush=True); time.sleep(30)"
    proc = subprocess.Popen([sys.executable, "-c", code, str(root)], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "held"
        with pytest.raises(LockError, match=rf"pid {proc.pid}, test since"):
            DatasetLock(root).acquire()
    finally:
        proc.kill()
        proc.wait()
    lock = DatasetLock(root).acquire()  # the dead holder's lock is taken over
    assert lock.took_over == proc.pid
    lock.release()


def test_non_finite_and_malformed_frames_are_refused(tmp_path):
    src = FakeSource(FakeConfig())
    with Recorder(tmp_path / "ds", src.spec()) as rec:
        frame = next(src.episode(0, np.random.default_rng(0)))
        bad = {**frame, "action": np.array([np.nan, 0.1], np.float32)}
        with pytest.raises(
            DatasetError,
            match=r"episode 0, frame 0: 'action' is not finite \(q1=nan\); expected finite values",
        ):
            rec.add_frame(bad)
        with pytest.raises(DatasetError, match=r"episode 0, frame 0: .*action"):
            rec.add_frame({**frame, "action": np.zeros(3, np.float32)})
        with pytest.raises(DatasetError, match="save_episode called with no frames added"):
            rec.save_episode()


def test_load_dataset_errors_name_path_and_problem(tmp_path):
    with pytest.raises(DatasetError, match=f"dataset folder {tmp_path / 'nope'} does not exist"):
        load_dataset(tmp_path / "nope")
    (tmp_path / "empty").mkdir()
    with pytest.raises(
        DatasetError, match=f"is not a LeRobot dataset: {tmp_path / 'empty' / 'meta/info.json'} is missing"
    ):
        load_dataset(tmp_path / "empty")
    src = FakeSource(FakeConfig())
    Recorder(tmp_path / "new", src.spec()).finalize()
    with pytest.raises(DatasetError, match=r"has no saved episodes \(info.json total_episodes = 0\)"):
        load_dataset(tmp_path / "new")


def test_ctrl_c_during_save_waits_for_the_save(tmp_path, monkeypatch):
    """SIGINT arriving inside save_episode is held until the episode is on disk, then raised."""
    import signal

    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    original = LeRobotDataset.save_episode

    def interrupted_save(self, *args, **kwargs):
        os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C in the middle of the save
        return original(self, *args, **kwargs)

    monkeypatch.setattr(LeRobotDataset, "save_episode", interrupted_save)
    root = tmp_path / "ds"
    with pytest.raises(KeyboardInterrupt):
        record(root, 2)
    assert load_dataset(root).num_episodes == 1  # the first save completed, the second never began
    assert [m["episode_index"] for m in read_episode_meta(root)] == [0]


def test_batched_image_embedding_equals_lerobots_row_by_row_one():
    """The recorder's embed_images shim gives lerobot's table, and skips image-free episodes."""
    import datasets
    from lerobot.datasets.io_utils import embed_images

    from mimic.data.recorder import _embed_images_batched

    feats = datasets.Features({"img": datasets.Image(), "x": datasets.Value("float32")})
    rng = np.random.default_rng(0)
    imgs = [rng.integers(0, 255, (8, 8, 3), dtype=np.uint8) for _ in range(7)]
    ds = datasets.Dataset.from_dict({"img": imgs, "x": [float(i) for i in range(7)]}, features=feats)
    expected = embed_images(ds).with_format("arrow")[:]
    assert _embed_images_batched(ds).with_format("arrow")[:].equals(expected)
    no_images = datasets.Dataset.from_dict({"x": [1.0, 2.0]})
    assert _embed_images_batched(no_images) is no_images


def test_sampled_video_stats_agree_with_every_frame_stats():
    """The streaming encoder's video stats from strided frames and pixels vs LeRobot's every-frame ones."""
    from lerobot.datasets.compute_stats import RunningQuantileStats

    from mimic.data.recorder import VIDEO_STATS_FRAMES, _SampledFrameStats

    rng = np.random.default_rng(0)
    full, sampled = RunningQuantileStats(), _SampledFrameStats(RunningQuantileStats)
    n, rows = 450, 128 * 128
    for t in range(n):  # brightness drifts over the episode, texture is random
        level = 60 + 120 * t / n
        frame = np.clip(rng.normal(level, 30, (rows, 3)), 0, 255).astype(np.uint8)
        full.update(frame)
        sampled.update(frame)
    assert VIDEO_STATS_FRAMES <= len(sampled._kept) <= 2 * VIDEO_STATS_FRAMES
    want, got = full.get_statistics(), sampled.get_statistics()
    assert got["count"] == want["count"] == n * rows
    np.testing.assert_allclose(got["mean"], want["mean"], atol=1.0)  # of 0..255
    np.testing.assert_allclose(got["std"], want["std"], rtol=0.02)
    for q in ("q10", "q50", "q90"):
        np.testing.assert_allclose(got[q], want[q], atol=3.0)
