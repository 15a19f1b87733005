"""kill -9 of `mimic record` at any point loses only the episode in progress; repair restores the rest.

Recordings run in forked child processes (a real process running ``mimic.cli.main(["record",
...])`` that the test kills with SIGKILL); forking skips the ~15 s lerobot import a fresh
interpreter pays on these machines. Kills land (a) at 10/50/90 % of a recording, with and
without a camera, and (b) at named points inside ``save_episode``: the recorder's own
(``MIMIC_TEST_CRASH_AT``) and lerobot's (its ``write_info``/``write_stats`` made to SIGKILL).
"""

from __future__ import annotations

import json
import os
import random
import signal
import time

import numpy as np
import pytest
from fake_kind import FakeConfig, child_main, expected_episode, registry_with_fake

import mimic.plugins
from mimic.data.io import episode_frames, load_dataset
from mimic.data.repair import plan_repair, repair
from mimic.data.validate import check_dataset
from mimic.errors import DatasetError


@pytest.fixture(scope="module", autouse=True)
def _imported():
    """Import what a recording needs before forking, so that children do not pay for it."""
    import lerobot.datasets.lerobot_dataset  # noqa: F401

    import mimic.runlog.runlog  # noqa: F401


@pytest.fixture(autouse=True)
def _fake_kind(monkeypatch):
    monkeypatch.setattr(mimic.plugins, "RECORD_KINDS", registry_with_fake(mimic.plugins.RECORD_KINDS))


def _argv(root, episodes, frames, camera, progress=None, sleep=0.0, resume=False):
    argv = ["record", "fake", "--root", str(root), "--episodes", str(episodes), "--frames", str(frames)]
    argv += ["--camera"] * camera + ["--resume"] * resume
    argv += ["--progress", str(progress), "--sleep", str(sleep)] if progress else []
    return argv


def _fork(argv, env=None, kill_on=None):
    pid = os.fork()
    if pid == 0:  # pragma: no cover (child)
        os.environ.update(env or {})
        if kill_on:
            _kill_on_call(*kill_on)
        child_main(argv)
    return pid


def _kill_on_call(module_name, name, nth):
    """Make ``module.name`` SIGKILL the process on its ``nth`` call (inside lerobot's save)."""
    import importlib

    module = importlib.import_module(module_name)
    original, calls = getattr(module, name), [0]

    def wrapper(*args, **kwargs):
        calls[0] += 1
        if calls[0] == nth:
            os.kill(os.getpid(), signal.SIGKILL)
        return original(*args, **kwargs)

    setattr(module, name, wrapper)


def _wait(pid):
    _, status = os.waitpid(pid, 0)
    return -os.WTERMSIG(status) if os.WIFSIGNALED(status) else os.WEXITSTATUS(status)


def _check_kept(root, kept, cfg):
    """After repair: validates, LeRobotDataset loads ``kept`` episodes holding exactly the source's data."""
    report = check_dataset(root)
    assert report.problems == [] and report.episodes == kept
    ds = load_dataset(root)
    assert (ds.num_episodes, len(ds)) == (kept, kept * cfg.frames)
    for i in range(kept):
        want = expected_episode(cfg, np.random.default_rng([0, i]))
        np.testing.assert_array_equal(episode_frames(ds, i)["action"], want["action"])
    assert plan_repair(root).actions == []  # idempotent: nothing left to do


def _quarantined(root):
    return sorted(
        p.relative_to(root).as_posix() for p in (root / ".mimic-quarantine").rglob("*") if p.is_file()
    )


@pytest.mark.parametrize(
    ("crash", "kept"),
    [
        ({"env": {"MIMIC_TEST_CRASH_AT": "before-save:1"}}, 1),
        ({"env": {"MIMIC_TEST_CRASH_AT": "after-save:1"}}, 1),  # parquet written, writers open
        ({"env": {"MIMIC_TEST_CRASH_AT": "after-finalize:1"}}, 2),  # complete, checkpoint not yet
        ({"kill_on": ("lerobot.datasets.dataset_metadata", "write_info", 3)}, 1),  # data+video, no info
        ({"kill_on": ("lerobot.datasets.dataset_metadata", "write_stats", 2)}, 1),  # info ahead of files
    ],
    ids=["before-save", "after-save", "after-finalize", "in-write_info", "in-write_stats"],
)
def test_kill_inside_save_episode(tmp_path, crash, kept):
    root, cfg = tmp_path / "ds", FakeConfig(frames=5, camera=True)
    assert _wait(_fork(_argv(root, 3, 5, camera=True), **crash)) == -signal.SIGKILL
    before = check_dataset(root, load=False).problems
    assert (before == []) == (kept == 2), before
    plan = repair(root)
    _check_kept(root, kept, cfg)
    moved = [a.path for a in plan.actions if a.kind == "move"]
    assert all((plan.quarantine / p).exists() for p in moved)  # moved aside, not deleted
    # the repaired dataset resumes: the next episode gets the next index and the same data as unbroken
    assert _wait(_fork(_argv(root, 1, 5, camera=True, resume=True))) == 0
    _check_kept(root, kept + 1, cfg)


FRACTIONS = [0.1, 0.5, 0.9]


CASES = (
    [(f, False) for f in FRACTIONS]
    + [(0.1, True)]
    + [pytest.param(f, True, marks=pytest.mark.slow) for f in FRACTIONS[1:]]
)


@pytest.mark.parametrize(
    ("fraction", "camera"),
    CASES,
    ids=[
        f"{round(100 * f)}%-{c}"
        for f, c in [(f, "state") for f in FRACTIONS] + [(f, "camera") for f in FRACTIONS]
    ],
)
def test_kill_9_at_a_fraction_of_a_recording(tmp_path, fraction, camera):
    episodes, frames = 10, 4
    root, progress = tmp_path / "ds", tmp_path / "progress.txt"
    cfg = FakeConfig(frames=frames, camera=camera)
    target = round(fraction * episodes * frames) + 1  # a frame in the middle of an episode
    pid = _fork(_argv(root, episodes, frames, camera, progress=progress, sleep=0.01))
    last = (0, 0)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        lines = progress.read_text().split("\n")[:-1] if progress.exists() else []
        if lines:
            last = tuple(map(int, lines[-1].split()))
            if last[0] * frames + last[1] >= target:
                break
        time.sleep(0.002)
    os.kill(pid, signal.SIGKILL)
    assert _wait(pid) == -signal.SIGKILL
    lines = progress.read_text().split("\n")[:-1]
    episode, frame = map(int, lines[-1].split())
    if frame < frames - 1:  # killed between frames, not in a save: D9, the dataset validates as it is
        assert check_dataset(root, load=False).problems == []
        assert not list(root.glob("tmp*"))
    repair(root)
    kept = check_dataset(root, load=False).episodes
    # everything before the episode in progress survives; that one only if it was complete
    assert kept == episode or (kept == episode + 1 and frame == frames - 1), (kept, episode, frame)
    _check_kept(root, kept, cfg)


def test_repair_never_deletes_and_refuses_holes(tmp_path):
    root, cfg = tmp_path / "ds", FakeConfig(frames=5)
    assert _wait(_fork(_argv(root, 3, 5, camera=False))) == 0
    (root / "images" / "observation.images.cam").mkdir(parents=True)
    (root / "images" / "observation.images.cam" / "frame-000000.png").write_bytes(b"png")
    with open(root / "meta/mimic_episodes.jsonl", "a") as f:
        f.write('{"episode_index": 3, "se')  # torn
    info = json.loads((root / "meta/info.json").read_text())
    info["total_episodes"], info["total_frames"] = 4, 20
    (root / "meta/info.json").write_text(json.dumps(info))
    plan = repair(root)
    assert [a.reason_line() for a in plan.actions] == [
        "images: leftover PNG staging of an interrupted episode",
        "meta/info.json: totals follow the saved episodes (total_episodes 4 -> 3, total_frames 20 -> 15)",
        "meta/mimic_episodes.jsonl: 1 torn or stale line(s) of unsaved episodes moved aside",
    ]
    q = plan.quarantine.relative_to(root).as_posix()
    assert _quarantined(root) == [
        f"{q}/REPAIR.txt",
        f"{q}/images/observation.images.cam/frame-000000.png",
        f"{q}/meta/mimic_episodes.removed.jsonl",
    ]
    assert (plan.quarantine / "meta/mimic_episodes.removed.jsonl").read_text() == '{"episode_index": 3, "se\n'
    _check_kept(root, 3, cfg)
    # a missing file in the middle is not a crash tail: refused, nothing moved
    (root / "data/chunk-000/file-001.parquet").rename(tmp_path / "aside.parquet")
    with pytest.raises(
        DatasetError,
        match=r"episode 2 is complete but earlier ones are broken \(episode 1: its data file data/chunk-000/file-001.parquet is missing\)",
    ):
        repair(root)


@pytest.mark.slow
def test_kill_9_at_random_moments(tmp_path):
    """Many kills at random times, each followed by repair and resume: the prefix always survives."""
    rnd = random.Random(0)
    root, cfg = tmp_path / "ds", FakeConfig(frames=4, camera=True)
    kept = 0
    for _ in range(12):
        pid = _fork(_argv(root, 3, 4, camera=True, resume=kept > 0 or root.exists()))
        time.sleep(rnd.uniform(0.0, 2.5))
        os.kill(pid, signal.SIGKILL)
        _wait(pid)
        if (root / "meta/info.json").exists() or (root / "meta/mimic_checkpoint.json").exists():
            repair(root)
            now = check_dataset(root, load=False).episodes
            assert now >= kept
            kept = now
            if kept:
                _check_kept(root, kept, cfg)


def test_torn_metadata_is_restored_from_the_checkpoint(tmp_path):
    """A kill inside lerobot's (non-atomic) JSON/parquet writes leaves torn files; repair restores them."""
    root, cfg = tmp_path / "ds", FakeConfig(frames=5)
    assert _wait(_fork(_argv(root, 2, 5, camera=False))) == 0
    info_text = (root / "meta/info.json").read_text()
    (root / "meta/info.json").write_text(info_text[: len(info_text) // 2])
    (root / "meta/stats.json").write_text("{")
    tasks = root / "meta/tasks.parquet"
    tasks.write_bytes(tasks.read_bytes()[:-10])
    plan = repair(root)
    assert [a.kind + " " + a.path for a in plan.actions] == [
        "move meta/info.json",
        "rewrite meta/info.json",
        "move meta/tasks.parquet",
        "rewrite meta/tasks.parquet",
        "move meta/stats.json",
        "rewrite meta/stats.json",
    ]
    assert json.loads((root / "meta/info.json").read_text()) == json.loads(info_text)
    _check_kept(root, 2, cfg)
