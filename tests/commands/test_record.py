"""`mimic record KIND`: the generic command with a test-only kind, bad input, Ctrl-C, baxter-motion."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

DATA_TESTS = Path(__file__).resolve().parents[1] / "data"
sys.path.insert(0, str(DATA_TESTS))
from fake_kind import FakeConfig, expected_episode, registry_with_fake  # noqa: E402

import mimic.plugins  # noqa: E402
from mimic.cli import main  # noqa: E402
from mimic.data.io import episode_frames, load_dataset  # noqa: E402
from mimic.data.validate import check_dataset  # noqa: E402

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture
def fake(monkeypatch):
    monkeypatch.setattr(mimic.plugins, "RECORD_KINDS", registry_with_fake(mimic.plugins.RECORD_KINDS))


def test_record_then_resume_continues_the_seeded_sequence(fake, tmp_path, capsys):
    root = tmp_path / "ds"
    assert (
        main(["record", "fake", "--root", str(root), "--episodes", "2", "--frames", "5", "--seed", "3"]) == 0
    )
    out = capsys.readouterr().out.strip().splitlines()[-1]
    assert out.startswith("recorded 2 episode(s), 10 frames in ")
    assert f" -> {root} (2 episodes in all); run log " in out
    assert (
        main(
            [
                "record",
                "fake",
                "--root",
                str(root),
                "--episodes",
                "1",
                "--frames",
                "5",
                "--seed",
                "3",
                "--resume",
            ]
        )
        == 0
    )
    assert capsys.readouterr().out.strip().splitlines()[-1].startswith("recorded 1 episode(s), 5 frames in ")
    ds = load_dataset(root)
    assert (ds.num_episodes, len(ds)) == (3, 15)
    for i in range(3):  # episode i always draws from rng [seed, i], resumed or not
        want = expected_episode(FakeConfig(frames=5), np.random.default_rng([3, i]))
        np.testing.assert_array_equal(episode_frames(ds, i)["action"], want["action"])
    manifests = [
        json.loads((r / "run.json").read_text()) for r in (tmp_path / "recordings").glob("*-record*")
    ]
    (manifest,) = [m for m in manifests if m["config"]["resume"]]
    assert manifest["status"] == "ok" and manifest["summary"]["frames"] == 5
    assert manifest["summary"]["total_episodes"] == 3 and manifest["seed"] == 3


def test_resume_with_another_spec_lists_the_differences(fake, tmp_path, capsys):
    root = tmp_path / "ds"
    assert main(["record", "fake", "--root", str(root), "--frames", "3"]) == 0
    capsys.readouterr()
    assert main(["record", "fake", "--root", str(root), "--frames", "3", "--camera", "--resume"]) == 2
    assert capsys.readouterr().err == (
        f"mimic: error: cannot resume {root}: it does not match this recording:\n"
        "  - feature 'observation.images.cam': only in the recording\n"
    )
    assert main(["record", "fake", "--root", str(root), "--frames", "3"]) == 2
    assert "already exists and is not empty; use --resume to append to it" in capsys.readouterr().err


def test_unknown_kind_lists_the_known_ones(fake, capsys):
    assert main(["record", "nope", "--episodes", "1"]) == 2
    known = ", ".join(sorted([*mimic.plugins.RECORD_KINDS.names()]))
    assert capsys.readouterr().err == f"mimic: error: unknown dataset kind 'nope'; known: {known}\n"


def test_help_lists_kinds(fake, capsys):
    with pytest.raises(SystemExit) as e:
        main(["record", "--help"])
    assert e.value.code == 0
    assert "baxter-motion" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("recipe", "message"),
    [
        (
            "[fake]\nframes = 3\nfps_typo = 2\n",
            "{path}: unknown key 'fps_typo' (known: amplitude, camera, fps, frames)",
        ),
        ("[fake]\nframes = 'three'\n", "{path}: key 'frames' must be int, got 'three'"),
        ("[fake]\namplitude = 2.0\n", "{path}: amplitude must be in (0, 1), got 2.0"),
        ("frames = 3\n", "{path}: unknown key(s) 'frames'; a fake recipe holds one [fake] table"),
        ("[other]\nframes = 3\n", "{path}: unknown key(s) 'other'; a fake recipe holds one [fake] table"),
        (
            "[fake\n",
            "{path}: not valid TOML: Expected ']' at the end of a table declaration (at line 1, column 6)",
        ),
    ],
    ids=["unknown-key", "ill-typed-key", "out-of-range", "top-level-key", "other-table", "not-toml"],
)
def test_bad_recipe_is_named(fake, tmp_path, capsys, recipe, message):
    path = tmp_path / "recipe.toml"
    path.write_text(recipe)
    assert main(["record", "fake", "--root", str(tmp_path / "ds"), "--config", str(path)]) == 2
    assert capsys.readouterr().err == f"mimic: error: {message.format(path=path)}\n"
    assert not (tmp_path / "ds").exists()


def test_recipe_values_are_used(fake, tmp_path):
    path = tmp_path / "recipe.toml"
    path.write_text("[fake]\nframes = 4\namplitude = 0.25\n")
    assert main(["record", "fake", "--root", str(tmp_path / "ds"), "--config", str(path)]) == 0
    got = episode_frames(tmp_path / "ds", 0)["action"]
    want = expected_episode(FakeConfig(frames=4, amplitude=0.25), np.random.default_rng([0, 0]))["action"]
    np.testing.assert_array_equal(got, want)


def default_sigint() -> None:
    """``preexec_fn`` of a child the test stops with SIGINT: a child started from a background job
    inherits SIGINT as ignored (POSIX shells ignore it in asynchronous commands), and Python then
    installs no KeyboardInterrupt handler, so the Ctrl-C the test sends would be lost."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def test_ctrl_c_mid_episode_keeps_the_completed_episodes(tmp_path):
    """A real `mimic record` process gets SIGINT in episode 2: episodes 0 and 1 load, nothing to repair."""
    root, progress = tmp_path / "ds", tmp_path / "progress.txt"
    code = (
        f"import sys; sys.path.insert(0, {str(DATA_TESTS)!r}); import fake_kind; fake_kind.register(); "
        "from mimic.cli import main; sys.exit(main(sys.argv[1:]))"
    )
    argv = ["record", "fake", "--root", str(root), "--episodes", "5", "--frames", "6"]
    argv += ["--sleep", "0.05", "--progress", str(progress)]
    env = {**os.environ, "MIMIC_RECORDINGS": str(tmp_path / "recordings")}
    proc = subprocess.Popen(
        [sys.executable, "-c", code, *argv],
        cwd=REPO,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=default_sigint,
    )
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and not (progress.exists() and "2 2\n" in progress.read_text()):
        time.sleep(0.01)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert f"interrupted; kept 2 complete episode(s) in {root}" in out
    assert err.rstrip().endswith("mimic: interrupted")
    report = check_dataset(root)
    assert report.problems == [] and report.episodes == 2 and report.frames == 12
    runs = list((tmp_path / "recordings").glob("*-record"))
    assert json.loads((runs[0] / "run.json").read_text())["status"] == "interrupted"


def test_baxter_motion_records_and_validates(tmp_path, capsys):
    """The first real kind through the generic command; validate checks its joint limits."""
    root = tmp_path / "bm"
    argv = ["record", "baxter-motion", "--root", str(root), "--episodes", "2", "--episode-seconds", "0.5"]
    assert main(argv) == 0
    assert capsys.readouterr().out.strip().splitlines()[-1].startswith("recorded 2 episode(s), 20 frames in ")
    report = check_dataset(root)
    assert report.problems == [] and (report.episodes, report.frames) == (2, 20)
    spec = json.loads((root / "meta/mimic.json").read_text())
    assert len(spec["meta"]["joint_limits"]["names"]) == 14


@pytest.mark.slow
def test_kill_9_of_the_real_command_with_a_camera(tmp_path):
    """`.venv/bin/mimic record baxter-motion --camera` killed after 3 of 8 episodes, then validate and repair by CLI."""
    mimic = [str(REPO / ".venv/bin/mimic")]
    root = tmp_path / "bm"
    env = {**os.environ, "MIMIC_RECORDINGS": str(tmp_path / "recordings")}
    # 8 episodes: on a fast machine the kill must still land before the last one is saved
    argv = ["record", "baxter-motion", "--root", str(root), "--episodes", "8", "--episode-seconds", "1.5"]
    proc = subprocess.Popen(
        [*mimic, *argv, "--camera", "frontview"], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    jsonl = root / "meta/mimic_episodes.jsonl"
    deadline = time.monotonic() + 400
    while time.monotonic() < deadline and not (jsonl.exists() and len(jsonl.read_text().splitlines()) >= 3):
        time.sleep(0.01)
    time.sleep(0.3)  # in the save of episode 2 or early in episode 3
    proc.kill()
    proc.wait()
    validate = subprocess.run(
        [*mimic, "dataset", "validate", str(root)], env=env, capture_output=True, text=True
    )
    repair = subprocess.run([*mimic, "dataset", "repair", str(root)], env=env, capture_output=True, text=True)
    assert repair.returncode == 0, repair.stderr
    kept = check_dataset(root)
    assert kept.problems == [] and 2 <= kept.episodes < 8, (validate.stderr, repair.stdout)
    assert (validate.returncode == 0) == ("nothing to repair" in repair.stdout)


def test_default_episode_count_is_the_sources_natural_size_less_what_exists(fake, tmp_path, monkeypatch):
    """Without --episodes a source's `default_episodes` is recorded; a resume records the rest."""
    import fake_kind

    from mimic.data.io import load_dataset

    monkeypatch.setattr(fake_kind.FakeSource, "default_episodes", 3, raising=False)
    root = tmp_path / "ds"
    assert main(["record", "fake", "--root", str(root), "--frames", "3", "--episodes", "2"]) == 0
    assert main(["record", "fake", "--root", str(root), "--frames", "3", "--resume"]) == 0
    assert load_dataset(root).num_episodes == 3
    monkeypatch.delattr(fake_kind.FakeSource, "default_episodes")
    assert main(["record", "fake", "--root", str(tmp_path / "ds2"), "--frames", "3"]) == 0
    assert load_dataset(tmp_path / "ds2").num_episodes == 1


@pytest.mark.parametrize(
    ("where", "message"),
    [
        ("file", "is a file, not a dataset folder; name a folder (new or existing)"),
        ("file/below", "cannot create the dataset folder"),
    ],
)
def test_root_that_is_a_file_is_refused(fake, tmp_path, capsys, where, message):
    """D3: `--root <a file>` ended in a FileExistsError traceback from the lock."""
    (tmp_path / "file").write_text("not a dataset")
    root = tmp_path / where
    assert main(["record", "fake", "--root", str(root), "--frames", "3"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"mimic: error: {message}" if where == "file/below" else f"mimic: error: {root}")
    assert message in err and "Traceback" not in err
    assert (tmp_path / "file").read_text() == "not a dataset"
