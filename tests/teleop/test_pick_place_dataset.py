"""``mimic teleop pick-place --record DIR``: the trials as a ``pick-place`` LeRobot dataset (one episode
per trial, its outcome in the episode metadata) that ``mimic dataset validate`` and ``mimic replay``
take; ``--resume`` appends. Smallest sizes: 1 operator, 1 trial of 1 s (20 frames), 32 px images, no
run-log camera, no jitter measurement."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mimic.cli import main
from mimic.data.io import episode_frames
from mimic.data.spec import read_episode_meta, read_spec
from mimic.envs.pick_place import PickPlaceEnv

MIMIC = str(Path(sys.executable).parent / "mimic")
SMALL = [
    "--operators",
    "1",
    "--trials",
    "1",
    "--max-seconds",
    "1",
    "--camera-hz",
    "0",
    "--jitter-seconds",
    "0",
]


@pytest.fixture(scope="module")
def vive(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A small vive-baxter dataset: the oracle operator's hand range and population."""
    root = tmp_path_factory.mktemp("vive") / "vive"
    argv = ["record", "vive-baxter", "--root", str(root), "--demonstrators", "2", "--session-seconds", "5",
            "--episodes", "1"]  # fmt: skip
    assert main(argv) == 0
    return root


def test_teleop_record_saves_each_trial_as_a_pick_place_episode(vive: Path, tmp_path: Path, capsys):
    out = tmp_path / "trials"
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"} | {"OMP_NUM_THREADS": "1"}
    cmd = [MIMIC, "teleop", "pick-place", "--true-ik", "--dataset", str(vive), *SMALL, "--record", str(out),
           "--record-image-size", "32"]  # fmt: skip
    r = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    assert f"1 trial(s) saved to {out} (1 episodes in all)" in r.stdout

    # written as `mimic record pick-place` writes: the env's kind, rate and features
    spec = read_spec(out)
    sim = PickPlaceEnv(image_size=32, cameras=("teleop_view",))
    try:
        assert spec is not None and spec.kind == "pick-place" and spec.robot == "baxter"
        assert spec.fps == sim.fps == 20 and spec.features == sim.features()
    finally:
        sim.close()
    assert spec.meta["source"] == "mimic teleop pick-place" and spec.meta["control_freq_hz"] == 100.0

    # one episode with the trial's outcome: 1 s of an oracle trial ends at the time limit
    (meta,) = read_episode_meta(out)
    assert meta["policy"] == "true-ik" and (meta["operator"], meta["trial"], meta["seed"]) == (0, 0, 0)
    assert meta["success"] is False and meta["cause"] == "time limit" and meta["time_s"] == 1.0
    assert len(meta["initial_state"]) > 14 and len(meta["A_m"]) == len(meta["B_m"]) == 3
    cols = episode_frames(out, 0)
    assert cols["observation.state"].shape == (20, 17) and cols["action"].shape == (
        20,
        8,
    )  # 100 Vive frames / 5
    np.testing.assert_allclose(
        cols["observation.state"][:, 15:17], np.tile(meta["B_m"][:2], (20, 1)), atol=1e-6
    )
    assert set(cols["action"][:, 7]) == {-1.0}  # the gripper stays open while reaching
    right, a = cols["observation.state"][:, :7], cols["action"][:, :7]  # the right arm's joints come first
    assert np.abs(right[-1] - right[0]).max() > 0.01  # the arm moved toward the box
    # frame t's action is the command as it stands when frame t + 1 is observed: nearer that frame's
    # joints than frame t's (the arm tracks the command a little behind)
    to_next, to_this = np.abs(a[:-1] - right[1:]).max(axis=1), np.abs(a[:-1] - right[:-1]).max(axis=1)
    assert np.median(to_next) < np.median(to_this)

    assert main(["dataset", "validate", str(out)]) == 0
    assert main(["replay", str(out), "--episode", "0", "--mode", "kinematic"]) == 0
    assert "within thresholds" in capsys.readouterr().out

    # a second run into the dataset is refused (nothing changes) unless it resumes: then it appends
    assert (
        main(["teleop", "pick-place", "--true-ik", "--dataset", str(vive), *SMALL, "--record", str(out)]) == 2
    )
    assert "already exists and is not empty; use --resume to append to it" in capsys.readouterr().err
    assert len(read_episode_meta(out)) == 1
    argv = ["teleop", "pick-place", "--true-ik", "--dataset", str(vive), *SMALL, "--seed", "1", "--record",
            str(out), "--record-image-size", "32", "--resume"]  # fmt: skip
    assert main(argv) == 0
    assert [m["seed"] for m in read_episode_meta(out)] == [0, 1000]
    assert main(["dataset", "validate", str(out)]) == 0
