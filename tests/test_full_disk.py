"""A full disk in every writing command, simulated with a file-size limit on a real process.

Each test starts a real ``mimic`` process (or a Python one for the run log alone) under
``RLIMIT_FSIZE`` with ``SIGXFSZ`` ignored, so a write past the limit fails with ``EFBIG`` as a
write to a full disk fails with ``ENOSPC``, instead of killing the process. The failed write is
timed by watching the output folders for a file that reached the limit; each test then asserts a
single clear message naming that file, an exit status ≠ 0 within 5 s of the failed write, no
traceback, ``run.json`` ``failed`` and the data that existed before whole.
"""

from __future__ import annotations

import json
import os
import re
import resource
import signal
import subprocess
import sys
import textwrap
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from mimic.data import hub
from mimic.data.scratch import PREFIX, remove_stale_scratch

REPO = Path(__file__).resolve().parents[1]
MIMIC = str(REPO / ".venv/bin/mimic")


def _limit(nbytes: int):
    def preexec() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # EFBIG instead of being killed
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        resource.setrlimit(resource.RLIMIT_FSIZE, (nbytes, nbytes))

    return preexec


def _at_limit(dirs: list[Path], nbytes: int) -> Path | None:
    for d in dirs:
        if not d.exists():
            continue
        for p in d.rglob("*"):
            try:
                if p.is_file() and p.stat().st_size >= nbytes:
                    return p
            except OSError:
                continue
    return None


def _watch(
    proc: subprocess.Popen, full: Callable[[], Any], timeout: float, what: str, err: Path | None = None
) -> tuple[Any, float | None]:
    """Poll ``proc`` until it exits; returns (the first truthy ``full()``, s from then to the exit).

    Until ``full()`` is seen it is polled every 5 ms: a command that cleans up its partial file
    after ENOSPC frees the disk again within milliseconds, and a slower poll can miss the full disk
    altogether (then the time is None)."""
    found, t_full, deadline = None, None, time.monotonic() + timeout
    while proc.poll() is None and time.monotonic() < deadline:
        if not found:
            found = full()
            t_full = time.monotonic() if found else None
        time.sleep(0.05 if found else 0.005)
    t_exit = time.monotonic()
    if proc.poll() is None:
        proc.kill()
        proc.wait()
        tail = err.read_text()[-3000:] if err is not None else ""
        pytest.fail(f"{what} still running after {timeout} s; its stderr ends:\n{tail}")
    return found or full(), (t_exit - t_full) if t_full is not None else None


def run_limited(cmd: list[str], nbytes: int, watch: list[Path], env: dict[str, str], timeout: float = 300):
    """Run ``cmd`` under a file-size limit of ``nbytes``; returns (rc, stderr, file at the limit, s from it to exit)."""
    err_path = watch[0].parent / f"stderr-{time.monotonic_ns()}.txt"
    with open(err_path, "w") as err:
        proc = subprocess.Popen(
            cmd, env=env, stdout=subprocess.DEVNULL, stderr=err, preexec_fn=_limit(nbytes), cwd=REPO
        )
        full, after = _watch(
            proc, lambda: _at_limit(watch, nbytes), timeout, f"{cmd[1:3]} under a file-size limit", err_path
        )
    return proc.returncode, err_path.read_text(), full, after


def _env(tmp_path: Path) -> dict[str, str]:
    return {
        **os.environ,
        "MIMIC_RECORDINGS": str(tmp_path / "recordings"),
        "TMPDIR": str(tmp_path / "tmp"),
        "OMP_NUM_THREADS": "1",
    }


def _run_json(tmp_path: Path) -> dict:
    (doc,) = [json.loads(p.read_text()) for p in (tmp_path / "recordings").glob("*/run.json")]
    return doc


def _assert_clean_failure(
    rc: int, stderr: str, full: Path | None, after_s: float | None, nbytes: int
) -> Path:
    """One ``mimic: error: cannot write <file>: ...`` line, the file one that hit the limit; exit ≠ 0 within 5 s.

    Returns the file named. (A temporary file the command removed on the way out may be gone.)
    """
    assert rc is not None and rc > 0, (rc, stderr[-2000:])
    assert "Traceback" not in stderr, stderr[-3000:]
    errors = re.findall(r"mimic: error:[^\r\n]*", stderr)  # (after a progress bar's \r, on its line)
    assert len(errors) == 1, stderr[-3000:]
    assert full is not None, "no file reached the limit"
    assert after_s is not None and after_s < 5.0, f"exit {after_s:.1f} s after the failed write"
    m = re.match(r"mimic: error: cannot write (/\S+): ", errors[0])
    assert m, errors[0]
    named = Path(m[1])
    assert not named.exists() or named.stat().st_size >= nbytes or named.is_dir(), errors[0]
    assert f"the process's file-size limit is {nbytes:,} bytes" in errors[0]
    return named


RUNLOG_CHILD = textwrap.dedent(
    """
    import faulthandler, sys, numpy as np
    faulthandler.dump_traceback_later(60, exit=True)  # a hang shows where it is
    from mimic.cli import main  # noqa: F401  (the CLI's handler is what a command gets)
    from mimic.errors import WriteFailedError
    from mimic.runlog import RunLog
    try:
        with RunLog("fill", root=sys.argv[1]) as log:
            rng = np.random.default_rng(0)
            for i in range(100000):
                log.set_time(frame=i)
                log.scalars("x", float(i))
                log.image("cam", rng.integers(0, 255, (64, 64, 3), dtype=np.uint8))
    except WriteFailedError as e:
        print(f"mimic: error: {e}", file=sys.stderr)
        sys.exit(1)
    """
)


def test_the_run_log_itself_stops_at_a_failed_write_and_never_blocks_exit(tmp_path):
    (tmp_path / "tmp").mkdir()
    script = tmp_path / "child.py"
    script.write_text(RUNLOG_CHILD)
    rec = tmp_path / "recordings"
    rc, stderr, full, after = run_limited(
        [sys.executable, str(script), str(rec)], 200_000, [rec], _env(tmp_path), timeout=120
    )
    named = _assert_clean_failure(rc, stderr, full, after, 200_000)
    assert named.name in ("run.rrd", "run.mcap") and named.parent.parent == rec
    doc = _run_json(tmp_path)
    assert doc["status"] == "failed" and str(named) in doc["error"]
    assert doc["runlog"]["dropped_total"] == 0


def test_a_stale_encoder_scratch_folder_is_removed_by_the_next_recorder(tmp_path, monkeypatch):
    """D12: the folder of a killed recording (its pid gone) goes; a live process's stays."""
    import tempfile

    from mimic.data.scratch import new_scratch_dir

    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = tmp_path / f"{PREFIX}{dead.pid}-abc"
    (stale / "videos").mkdir(parents=True)
    (stale / "videos" / "ep.mp4").write_bytes(b"x" * 100)
    live = tmp_path / f"{PREFIX}1-def"  # pid 1 is always alive
    live.mkdir()
    other = tmp_path / "mimic-encoder-notapid"
    other.mkdir()
    assert remove_stale_scratch(tmp_path) == [stale]
    assert not stale.exists() and live.exists() and other.exists()
    (tmp_path / f"{PREFIX}{dead.pid}-ghi").mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    mine = new_scratch_dir()
    assert mine.name.startswith(f"{PREFIX}{os.getpid()}-") and mine.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([mine.name, live.name, other.name])


@pytest.mark.slow  # two recordings with a camera: over a minute on 2 loaded cores
def test_record_with_a_camera_on_a_full_disk(tmp_path):
    """D5: `record --camera --resume` onto a dataset: the failed write is named, the episodes recorded before are kept."""
    from mimic.data.validate import check_dataset

    env = _env(tmp_path)
    (tmp_path / "tmp").mkdir()
    root = tmp_path / "bm"
    argv = [
        "record",
        "baxter-motion",
        "--root",
        str(root),
        "--episode-seconds",
        "0.5",
        "--camera",
        "frontview",
    ]
    first = subprocess.run([MIMIC, *argv, "--episodes", "1"], env=env, capture_output=True, text=True)
    assert first.returncode == 0, first.stderr
    (before,) = (tmp_path / "recordings").iterdir()
    before.rename(tmp_path / "first-run")
    rc, stderr, full, after = run_limited(
        [MIMIC, *argv, "--episodes", "3", "--resume"], 60_000, [root, tmp_path / "recordings"], env
    )
    _assert_clean_failure(rc, stderr, full, after, 60_000)
    doc = _run_json(tmp_path)
    assert doc["status"] == "failed" and "cannot write" in doc["error"]
    kept = check_dataset(root)
    assert kept.problems == [] and kept.episodes >= 1, kept.problems
    assert not list((tmp_path / "tmp").glob(f"{PREFIX}*")), "the recorder left its scratch folder"


def _digests(root: Path) -> dict[str, str]:
    import hashlib

    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


@pytest.fixture(scope="module")
def pushed(tmp_path_factory) -> tuple[str, Path]:
    """A small dataset (two episodes of a 3-D state and action) pushed to a file:// hub, in this process."""
    import numpy as np

    from mimic.data.recorder import Recorder
    from mimic.data.spec import DatasetSpec, vector

    base = tmp_path_factory.mktemp("hub")
    src = base / "src"
    names = ["j0", "j1", "j2"]
    spec = DatasetSpec("full-disk", 10, {"observation.state": vector(names), "action": vector(names)})
    with Recorder(src, spec) as rec:
        for ep in range(2):
            for i in range(8):
                state = np.full(3, ep + i / 10, np.float32)
                rec.add_frame({"observation.state": state, "action": state, "task": "wave"})
            rec.save_episode({"seed": ep})
    hub.push(src, f"file://{base / 'hub'}", progress=False)
    return f"file://{base / 'hub'}", src


def test_dataset_pull_on_a_full_disk(tmp_path, pushed):
    """The file named is the local copy being written (not the source), and a re-pull resumes it."""
    url, src = pushed
    (tmp_path / "tmp").mkdir()
    dest = tmp_path / "ds"
    rc, stderr, full, after = run_limited(
        [MIMIC, "dataset", "pull", url, str(dest), "--no-progress"], 20_000, [dest], _env(tmp_path)
    )
    named = _assert_clean_failure(rc, stderr, full, after, 20_000)
    assert named.parent.is_relative_to(dest) and named.name.endswith(".part"), named
    assert _run_json(tmp_path)["status"] == "failed"
    assert not (dest / hub.MANIFEST).exists()  # an incomplete pull is not marked complete
    done = subprocess.run(
        [MIMIC, "dataset", "pull", url, str(dest), "--no-progress"],
        env=_env(tmp_path),
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    assert _digests(dest / "data") == _digests(src / "data")


@pytest.fixture(scope="module")
def vive(tmp_path_factory) -> tuple[Path, Path]:
    """A small vive-baxter dataset and a linear correspondence checkpoint trained on it (in this process)."""
    from mimic.cli import main

    base = tmp_path_factory.mktemp("vive")
    root = base / "vive"
    argv = ["record", "vive-baxter", "--root", str(root), "--demonstrators", "4", "--session-seconds", "5"]
    assert main(argv) == 0
    ckpt = base / "linear"
    argv = ["train", "correspondence", "--dataset", str(root), "--model", "linear", "--out", str(ckpt)]
    assert main(argv) == 0
    return root, ckpt


@pytest.mark.slow  # a torch training process: ~30 s on 2 loaded cores
def test_train_on_a_full_disk_keeps_the_old_checkpoint(tmp_path, vive):
    """D6: the failed save is named, nothing hangs, the checkpoint already in --out stays loadable."""
    from mimic.policies.correspondence.model import load_model

    root, ckpt = vive
    out = tmp_path / "ck"
    import shutil

    shutil.copytree(ckpt, out)
    before = _digests(out)
    (tmp_path / "tmp").mkdir()
    cfg = tmp_path / "mlp.toml"
    cfg.write_text('model = "mlp"\n[mlp]\nmax_epochs = 4\nwindow = 3\n')
    cmd = [MIMIC, "train", "correspondence", "--dataset", str(root), "--config", str(cfg), "--out", str(out)]
    rc, stderr, full, after = run_limited(cmd, 30_000, [out, tmp_path / "recordings"], _env(tmp_path))
    _assert_clean_failure(rc, stderr, full, after, 30_000)
    assert _run_json(tmp_path)["status"] == "failed"
    assert _digests(out) == before and load_model(out) is not None


@pytest.mark.slow  # an evaluation process with plots: ~45 s on 2 loaded cores
def test_eval_on_a_full_disk(tmp_path, vive):
    root, ckpt = vive
    before = _digests(ckpt)
    (tmp_path / "tmp").mkdir()
    rep = tmp_path / "rep"
    cmd = [
        MIMIC,
        "eval",
        "correspondence",
        "--dataset",
        str(root),
        "--policies",
        str(ckpt),
        "--out",
        str(rep),
    ]
    rc, stderr, full, after = run_limited(cmd, 8_000, [rep, tmp_path / "recordings"], _env(tmp_path))
    _assert_clean_failure(rc, stderr, full, after, 8_000)
    assert _run_json(tmp_path)["status"] == "failed"
    assert _digests(ckpt) == before


@pytest.mark.slow  # writes a LeRobot dataset: ~50 s on 2 loaded cores
def test_import_on_a_full_disk(tmp_path):
    import numpy as np

    from mimic.data.importers.cad120 import write_fixture

    src = write_fixture(tmp_path / "cad", np.random.default_rng(1), videos=1, segments=3)
    before = _digests(src)
    (tmp_path / "tmp").mkdir()
    out = tmp_path / "ds"
    cmd = [MIMIC, "import", "cad120", str(src), "--out", str(out)]
    rc, stderr, full, after = run_limited(cmd, 20_000, [out, tmp_path / "recordings"], _env(tmp_path))
    _assert_clean_failure(rc, stderr, full, after, 20_000)
    assert _run_json(tmp_path)["status"] == "failed"
    assert _digests(src) == before


@pytest.mark.slow  # a simulated teleoperation process: ~40 s on 2 loaded cores
def test_teleop_on_a_full_disk(tmp_path):
    from mimic.policies.goal_ioc.model import GoalIOCModel
    from mimic.policies.goal_ioc.params import initial_params

    model = GoalIOCModel(initial_params(1 / 30), 1 / 30, 4.0, "goal", {"median_length": 100})
    ckpt = model.save(tmp_path / "goal", {})
    before = _digests(ckpt)
    (tmp_path / "tmp").mkdir()
    cmd = [MIMIC, "teleop", "pointing", "--predictor", str(ckpt), "--operators", "1"]
    env = _env(tmp_path) | {"NUMBA_CACHE_DIR": str(tmp_path / "numba")}  # its JIT cache: not in the checkout
    watch = [tmp_path / "recordings", tmp_path / "numba"]
    rc, stderr, full, after = run_limited(cmd, 10_000, watch, env)
    _assert_clean_failure(rc, stderr, full, after, 10_000)
    assert _run_json(tmp_path)["status"] == "failed"
    assert _digests(ckpt) == before


@pytest.mark.slow  # the foundation suite up to its recorder bench: ~60 s on 2 loaded cores
def test_bench_on_a_full_disk(tmp_path):
    """The recorder bench's video in the temp folder hits the limit: named, and the bench's scratch folder removed."""
    (tmp_path / "tmp").mkdir()
    cmd = [MIMIC, "bench", "--suite", "foundation", "--quick"]
    watch = [tmp_path / "tmp", tmp_path / "recordings"]
    rc, stderr, full, after = run_limited(cmd, 100_000, watch, _env(tmp_path))
    _assert_clean_failure(rc, stderr, full, after, 100_000)
    assert _run_json(tmp_path)["status"] == "failed"
    assert not list((tmp_path / "tmp").glob("mimic-bench-*"))


@pytest.fixture
def tiny_disk(tmp_path):
    """A real full disk: a 512 KiB tmpfs mounted for the test (needs root and mount rights; else skipped)."""
    mnt = tmp_path / "tiny"
    mnt.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=512k", "tmpfs", str(mnt)], capture_output=True)
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({done.stderr.decode().strip() or 'no mount rights'})")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)


def _assert_no_space(rc: int, stderr: str, after_s: float | None) -> Path:
    """One ``mimic: error: cannot write <file>: No space left on device ...`` line; exit ≠ 0 within 5 s."""
    assert rc is not None and rc > 0, (rc, stderr[-2000:])
    assert "Traceback" not in stderr, stderr[-3000:]
    errors = re.findall(r"mimic: error:[^\r\n]*", stderr)
    assert len(errors) == 1, stderr[-3000:]
    m = re.match(r"mimic: error: cannot write (/\S+): No space left on device", errors[0])
    assert m, errors[0]
    assert after_s is not None, "the disk was never seen full while the command ran"
    assert after_s < 5.0, f"exit {after_s:.1f} s after the disk filled"
    return Path(m[1])


def _run_until_full(cmd: list[str], disk: Path, env: dict[str, str], timeout: float = 120):
    """Run ``cmd``; returns (rc, stderr, seconds from the disk's filling to the exit)."""
    err_path = disk.parent / f"stderr-{time.monotonic_ns()}.txt"
    with open(err_path, "w") as err:
        proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=err, cwd=REPO)
        what = f"{cmd[1:3]} on a full disk"
        _, after = _watch(proc, lambda: os.statvfs(disk).f_bavail == 0, timeout, what, err_path)
    return proc.returncode, err_path.read_text(), after


def test_the_run_log_on_a_real_full_disk(tmp_path, tiny_disk):
    """ENOSPC itself (not a file-size limit): the run log names its file, marks the run failed, exits."""
    (tmp_path / "tmp").mkdir()
    script = tmp_path / "child.py"
    script.write_text(RUNLOG_CHILD)
    rec = tiny_disk / "recordings"
    rc, stderr, after = _run_until_full([sys.executable, str(script), str(rec)], tiny_disk, _env(tmp_path))
    named = _assert_no_space(rc, stderr, after)
    assert named.name in ("run.rrd", "run.mcap") and named.parent.parent == rec
    (doc,) = [json.loads(p.read_text()) for p in rec.glob("*/run.json")]
    assert doc["status"] == "failed" and str(named) in doc["error"]


def test_dataset_pull_onto_a_real_full_disk(tmp_path, tiny_disk, pushed):
    """A pull that fills the disk names the file it was writing and leaves no completed-pull manifest."""
    url, src = pushed
    (tmp_path / "tmp").mkdir()
    filler = tiny_disk / "filler.bin"  # leave the pull less room than the dataset needs
    free = os.statvfs(tiny_disk).f_bavail * os.statvfs(tiny_disk).f_frsize
    need = sum(p.stat().st_size for p in src.rglob("*") if p.is_file())
    filler.write_bytes(b"\0" * max(free - need // 2, 0))
    dest = tiny_disk / "ds"
    cmd = [MIMIC, "dataset", "pull", url, str(dest), "--no-progress"]
    rc, stderr, after = _run_until_full(cmd, tiny_disk, _env(tmp_path))
    named = _assert_no_space(rc, stderr, after)
    assert named.is_relative_to(dest), named
    assert _run_json(tmp_path)["status"] == "failed"
    assert not (dest / hub.MANIFEST).exists()
