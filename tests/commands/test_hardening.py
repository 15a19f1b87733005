"""The defects D1-D14 of an independent test of the toolchain, each reproduced through the CLI.

Each test does what the report did and asserts the message (naming the file, key or value), the
exit status, and that nothing was left behind or lost. D5, D6 (a full disk) and D12 (the
encoder's scratch folder) are tested with the run log and the recorder's encoder.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from lerobot.scripts.lerobot_edit_dataset import (
    DeleteEpisodesConfig,
    EditDatasetConfig,
    handle_delete_episodes,
)

from mimic.cli import main
from mimic.data.checksums import sha256_file
from mimic.data.lock import DatasetLock
from mimic.data.recorder import Recorder
from mimic.data.spec import read_episode_meta
from mimic.policies.checkpoint import load_checkpoint, save_checkpoint

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "data"))
from fake_kind import FakeConfig, FakeSource

REPO = Path(__file__).resolve().parents[2]
DATA0 = "data/chunk-000/file-000.parquet"


def _files(root: Path) -> dict[str, str]:
    return {p.relative_to(root).as_posix(): sha256_file(p) for p in sorted(root.rglob("*")) if p.is_file()}


def _no_traceback(text: str) -> None:
    assert "Traceback" not in text, text


@pytest.fixture(scope="module")
def motion(tmp_path_factory):
    """A baxter-motion dataset of 3 episodes x 10 frames, recorded through the CLI."""
    base = tmp_path_factory.mktemp("motion")
    root = base / "ds"
    argv = ["record", "baxter-motion", "--root", str(root), "--episodes", "3", "--episode-seconds", "0.5"]
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("MIMIC_RECORDINGS", str(base / "recordings"))
        assert main(argv) == 0
    return root


@pytest.fixture
def copy(motion, tmp_path):
    import shutil

    root = tmp_path / "ds"
    shutil.copytree(motion, root)
    return root


def _rewrite_data(root: Path, change) -> None:
    path = root / DATA0
    table = pq.read_table(path)
    pq.write_table(change(table), path)


# -- D1: a parquet file damaged in the middle -------------------------------------------------------


def test_d1_damaged_parquet_is_named_by_validate_deep_and_repair(copy, capsys):
    path = copy / DATA0
    data = bytearray(path.read_bytes())
    mid = len(data) // 2
    data[mid : mid + 64] = b"\xff" * 64
    path.write_bytes(bytes(data))
    before = _files(copy)
    assert main(["dataset", "validate", str(copy)]) == 2
    err = capsys.readouterr().err
    _no_traceback(err)
    assert f"  - {DATA0}: " in err and "its bytes changed since" in err
    assert main(["dataset", "validate", "--deep", str(copy)]) == 2
    err = capsys.readouterr().err
    _no_traceback(err)
    assert f"  - {DATA0}: SHA-256 " in err and "recorded when it was saved" in err
    assert main(["dataset", "repair", str(copy)]) == 2
    err = capsys.readouterr().err
    _no_traceback(err)
    assert f"cannot repair {copy}: " in err and f"its data file {DATA0} is unreadable" in err
    assert _files(copy) == before  # nothing moved, nothing rewritten


def test_d1_damaged_rows_of_a_file_without_checksums_are_named(copy, capsys):
    """Without recorded checksums the damaged rows are still named, with the decoder's reason."""
    (copy / "meta/mimic_checksums.json").unlink()
    path = copy / DATA0
    data = bytearray(path.read_bytes())
    data[len(data) // 2 : len(data) // 2 + 64] = b"\xff" * 64
    path.write_bytes(bytes(data))
    assert main(["dataset", "validate", str(copy)]) == 2
    err = capsys.readouterr().err
    _no_traceback(err)
    assert f"  - {DATA0}: damaged parquet (" in err


# -- D2, D3: a bad recipe value or seed leaves no stub dataset -------------------------------------


def test_d2_infinite_episode_length_in_a_recipe(tmp_path, capsys):
    recipe = tmp_path / "r.toml"
    recipe.write_text("[baxter-motion]\nepisode_s = inf\n")
    root = tmp_path / "ds"
    assert main(["record", "baxter-motion", "--root", str(root), "--config", str(recipe)]) == 2
    err = capsys.readouterr().err
    _no_traceback(err)
    assert "key 'episode_s' must be a finite number, got inf" in err and str(recipe) in err
    assert not root.exists()


def test_d3_negative_seed(tmp_path, capsys):
    root = tmp_path / "ds"
    with pytest.raises(SystemExit) as e:
        main(["record", "baxter-motion", "--root", str(root), "--seed", "-5"])
    assert e.value.code == 2
    err = capsys.readouterr().err
    _no_traceback(err)
    assert "argument --seed: must be a non-negative integer, got -5" in err
    assert not root.exists()


def test_a_recording_that_fails_before_its_first_episode_leaves_no_dataset(tmp_path):
    src = FakeSource(FakeConfig(frames=3))
    root = tmp_path / "new"
    with pytest.raises(RuntimeError), Recorder(root, src.spec()):
        raise RuntimeError("source failed")
    assert not root.exists()
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(RuntimeError), Recorder(empty, src.spec()):
        raise RuntimeError("source failed")
    assert empty.is_dir() and list(empty.iterdir()) == []  # an existing empty folder stays, empty


# -- D4: NaN for a float option ---------------------------------------------------------------------


def test_d4_nan_max_seconds_of_teleop(tmp_path, capsys):
    assert main(["teleop", "pick-place", "--max-seconds", "nan"]) == 2
    err = capsys.readouterr().err
    _no_traceback(err)
    assert err.strip() == "mimic: error: --max-seconds must be a finite number, got nan"


# -- D7: --root for a kind that writes raw footage ----------------------------------------------------


def test_d7_root_of_mop_video_is_refused(tmp_path, capsys):
    argv = ["record", "mop-video", "--root", str(tmp_path / "ds"), "--raw", str(tmp_path / "raw")]
    assert main(argv) == 2
    err = capsys.readouterr().err
    _no_traceback(err)
    assert "record mop-video writes raw footage, not a dataset: --root has no effect" in err
    assert "mimic import" in err
    assert not (tmp_path / "ds").exists() and not (tmp_path / "raw").exists()


# -- D8: replay refuses what validate rejects ------------------------------------------------------------


def _nan_action(table: pa.Table) -> pa.Table:
    col = table.column("action").combine_chunks()
    n = col.type.list_size
    values = np.asarray(col.flatten().to_numpy(zero_copy_only=False)).reshape(-1, n).copy()
    values[3, 2] = np.nan
    arr = pa.FixedSizeListArray.from_arrays(pa.array(values.reshape(-1), pa.float32()), n)
    return table.set_column(table.schema.get_field_index("action"), "action", arr)


def _edit_fps(root: Path) -> None:
    info = json.loads((root / "meta/info.json").read_text())
    info["fps"] = 25
    (root / "meta/info.json").write_text(json.dumps(info, indent=4))


@pytest.mark.parametrize(
    ("damage", "expected"),
    [
        (
            lambda r: _rewrite_data(r, _nan_action),
            "episode 0: 'action' has 1 non-finite value(s) (first at frame 3",
        ),
        (_edit_fps, "timestamp step(s) differ from 1/fps = 0.04 s"),
    ],
    ids=["nan-action", "fps-edited"],
)
def test_d8_replay_refuses_a_dataset_validate_rejects(copy, capsys, damage, expected):
    damage(copy)
    assert main(["dataset", "validate", str(copy)]) == 2
    assert expected in capsys.readouterr().err
    assert main(["replay", str(copy), "--episode", "0", "--mode", "kinematic"]) == 2
    out, err = capsys.readouterr()
    _no_traceback(err)
    assert f"mimic: error: {copy} does not validate" in err and expected in err
    assert "within thresholds" not in out


# -- D9: push refuses what validate rejects ----------------------------------------------------------------


def test_d9_push_validates_first_and_force_says_so(copy, tmp_path, capsys):
    (copy / "data/chunk-000/file-001.parquet").unlink()
    store = tmp_path / "store"
    dest = f"file://{store / 'ds'}"
    assert main(["dataset", "push", str(copy), dest, "--no-progress"]) == 2
    err = capsys.readouterr().err
    _no_traceback(err)
    assert "episode 1: its data file data/chunk-000/file-001.parquet is missing" in err
    assert "not pushed" in err and "--force" in err
    assert not store.exists()  # not a byte was published
    assert main(["dataset", "push", str(copy), dest, "--no-progress", "--force"]) == 0
    out, err = capsys.readouterr()
    assert "does not validate" in err and "publishing it anyway (--force)" in err
    assert "(--force: published with" in out
    assert (store / "ds" / "meta/info.json").is_file()


# -- D10: --threads 0 ------------------------------------------------------------------------------------------


def test_d10_zero_threads_is_refused(tmp_path, capsys):
    out = tmp_path / "ckpt"
    with pytest.raises(SystemExit) as e:
        main(["train", "correspondence", "--dataset", str(tmp_path), "--threads", "0", "--out", str(out)])
    assert e.value.code == 2
    err = capsys.readouterr().err
    _no_traceback(err)
    assert "argument --threads: must be an integer >= 1, got 0" in err
    assert not out.exists()


# -- D11: a resumed recording never repeats a kept episode's draw --------------------------------------------------


def test_d11_resume_after_delete_episodes_draws_a_new_episode(motion, tmp_path, capsys):
    edited = tmp_path / "edited"
    handle_delete_episodes(
        EditDatasetConfig(
            DeleteEpisodesConfig(episode_indices=[0]),
            repo_id="local/motion",
            root=str(motion),
            new_root=str(edited),
        )
    )
    assert main(["dataset", "repair", str(edited), "--source", str(motion)]) == 0
    argv = ["record", "baxter-motion", "--root", str(edited), "--resume", "--episodes", "1"]
    assert main([*argv, "--episode-seconds", "0.5"]) == 0
    capsys.readouterr()
    metas = sorted(read_episode_meta(edited), key=lambda m: m["episode_index"])
    assert [m["draw"][1] for m in metas] == [1, 2, 3]  # kept draws 1, 2; the new one past them
    seeds = [m["seed"] for m in metas]
    assert len(set(seeds)) == 3, seeds
    table = pq.read_table(edited / "data", columns=["episode_index", "action"]).to_pandas()
    firsts = [np.asarray(table[table.episode_index == k].action.iloc[0]) for k in range(3)]
    assert not np.array_equal(firsts[2], firsts[0]) and not np.array_equal(firsts[2], firsts[1])


# -- D13, D14: one trainer per --out, checkpoints saved whole --------------------------------------------------------


def _tensors(value: float) -> dict[str, np.ndarray]:
    return {"w": np.full((3, 2), value, np.float32)}


def test_d13_second_trainer_into_the_same_out_is_refused(tmp_path, capsys):
    out = tmp_path / "ckpt"
    save_checkpoint(out, "mlp-correspondence", {"a": 1}, _tensors(1.0))
    before = _files(out)
    with DatasetLock(out, "training correspondence", what="checkpoint"):
        argv = ["train", "correspondence", "--dataset", str(tmp_path / "none"), "--out", str(out)]
        assert main(argv) == 2
    err = capsys.readouterr().err
    _no_traceback(err)
    assert (
        f"{out} is locked by another mimic process (pid {os.getpid()}, training correspondence since" in err
    )
    assert {k: v for k, v in _files(out).items() if k != ".mimic.lock"} == before


HOLD_LOCK = """
import sys, time
from mimic.data.lock import DatasetLock
with DatasetLock(sys.argv[1], "training correspondence", what="checkpoint"):
    print("locked", flush=True)
    time.sleep(120)
"""


def test_d13_the_lock_of_another_process_names_its_pid(tmp_path, capsys):
    out = tmp_path / "ckpt"
    save_checkpoint(out, "mlp-correspondence", {"a": 1}, _tensors(1.0))
    holder = subprocess.Popen(
        [sys.executable, "-c", HOLD_LOCK, str(out)], cwd=REPO, stdout=subprocess.PIPE, text=True
    )
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "locked"
        argv = ["train", "correspondence", "--dataset", str(tmp_path / "none"), "--out", str(out)]
        assert main(argv) == 2
    finally:
        holder.kill()
        holder.wait()
    err = capsys.readouterr().err
    assert f"is locked by another mimic process (pid {holder.pid}, training correspondence" in err
    assert load_checkpoint(out, "mlp-correspondence")[0]["config"] == {"a": 1}


def test_d13_a_failed_training_leaves_no_out_folder(tmp_path, capsys):
    out = tmp_path / "ckpt"
    assert main(["train", "correspondence", "--dataset", str(tmp_path / "none"), "--out", str(out)]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert not out.exists()


KILLED_SAVE = """
import os, signal, sys
import numpy as np
from mimic.policies import checkpoint as c
real = c._exchange
def exchange(a, b):
    if sys.argv[2] == "after":
        real(a, b)
    os.kill(os.getpid(), signal.SIGKILL)
c._exchange = exchange
c.save_checkpoint(sys.argv[1], "t", {"v": 2}, {"w": np.full((3, 2), 2.0, np.float32)})
"""


@pytest.mark.parametrize(("moment", "value"), [("before", 1.0), ("after", 2.0)])
def test_d14_a_killed_save_leaves_the_old_or_the_new_checkpoint_whole(tmp_path, moment, value):
    out = tmp_path / "ckpt"
    save_checkpoint(out, "t", {"v": 1}, _tensors(1.0))
    (out / "notes.txt").write_text("kept beside the checkpoint")
    proc = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(KILLED_SAVE), str(out), moment],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    doc, tensors = load_checkpoint(out, "t", {"w": (3, 2)})
    assert doc["config"] == {"v": value} and float(tensors["w"][0, 0]) == value
    assert (out / "notes.txt").read_text() == "kept beside the checkpoint"
    assert len(list(tmp_path.glob(".ckpt.saving-*"))) == 1  # the killed save's folder ...
    save_checkpoint(out, "t", {"v": 3}, _tensors(3.0))
    assert list(tmp_path.glob(".ckpt.saving-*")) == []  # ... is removed by the next save
    assert load_checkpoint(out, "t")[0]["config"] == {"v": 3}
