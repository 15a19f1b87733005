"""End to end with stock LeRobot: `mimic record pick-place` → `lerobot-train --policy.type=act` →
`lerobot-eval --env.type=mimic_pick_place` in mimic's environment (tiny settings, offline)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from mimic.cli import main
from mimic.data.io import episode_frames
from mimic.data.spec import read_episode_meta, read_spec
from mimic.envs.pick_place import PickPlaceEnv

BIN = Path(sys.executable).parent
REPO = Path(__file__).resolve().parents[2]


def _run(cmd: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    env = {
        **os.environ,
        "PYTHONPATH": f"{REPO}{os.pathsep}{os.environ.get('PYTHONPATH', '')}",
        "HF_HUB_OFFLINE": "1",  # nothing is downloaded: ACT's backbone starts from random weights
        "OMP_NUM_THREADS": "1",
    }
    out = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    return out


@pytest.fixture(scope="module")
def pick_place(tmp_path_factory):
    root = tmp_path_factory.mktemp("pp") / "pick-place"
    assert main(["record", "pick-place", "--root", str(root), "--episodes", "1", "--image-size", "32"]) == 0
    return root


def test_recorded_demonstration_is_what_the_env_observes_and_succeeds(pick_place, capsys):
    spec = read_spec(pick_place)
    env = PickPlaceEnv(image_size=32, cameras=("teleop_view",))
    try:
        assert spec.features == env.features() and spec.robot == "baxter" and spec.fps == env.fps
    finally:
        env.close()
    (meta,) = read_episode_meta(pick_place)
    assert meta["attempts"] >= 1 and 2.0 < meta["success_time_s"] < 30.0
    cols = episode_frames(pick_place, 0)
    assert cols["action"].shape[1] == 8 and set(cols["action"][:, 7]) <= {-1.0, 1.0}  # the gripper closed...
    assert cols["action"][:, 7].max() == 1.0 and cols["action"][-1, 7] == -1.0  # ...and let go
    # the state holds the 14 joints first, so the dataset replays kinematically on the Baxter adapter
    assert main(["replay", str(pick_place), "--episode", "0", "--mode", "kinematic"]) == 0
    assert "within thresholds" in capsys.readouterr().out


def test_stock_act_trains_on_it_and_lerobot_eval_runs_it_in_mimics_env(pick_place, tmp_path):
    train = tmp_path / "act"
    act = ["--policy.dim_model=32", "--policy.dim_feedforward=64", "--policy.n_heads=2"]
    act += ["--policy.n_encoder_layers=1", "--policy.n_decoder_layers=1", "--policy.n_vae_encoder_layers=1"]
    _run(
        [
            str(BIN / "lerobot-train"),
            "--policy.type=act",
            "--policy.pretrained_backbone_weights=null",
            "--policy.device=cpu",
            "--policy.push_to_hub=false",
            "--policy.chunk_size=5",
            "--policy.n_action_steps=5",
            *act,
            f"--dataset.repo_id=local/{pick_place.name}",
            f"--dataset.root={pick_place}",
            "--steps=2",
            "--batch_size=2",
            "--num_workers=0",
            "--save_freq=2",
            "--wandb.enable=false",
            f"--output_dir={train}",
        ],
        tmp_path,
    )
    model = train / "checkpoints/last/pretrained_model"
    assert json.loads((model / "config.json").read_text())["type"] == "act"
    out = tmp_path / "eval"
    _run(
        [
            str(BIN / "lerobot-eval"),
            f"--policy.path={model}",
            "--policy.device=cpu",
            "--env.discover_packages_path=mimic.envs",
            "--env.type=mimic_pick_place",
            "--env.image_size=32",
            "--env.episode_length=4",
            "--eval.n_episodes=1",
            "--eval.batch_size=1",
            f"--output_dir={out}",
        ],
        tmp_path,
    )
    info = json.loads((out / "eval_info.json").read_text())
    (task,) = info["per_task"]
    assert task["task_group"] == "mimic_pick_place"
    # 4 steps (0.2 s) cannot carry the box 0.2 m: the env's is_success reaches lerobot as a failure
    assert task["metrics"]["successes"] == [False] and info["overall"]["n_episodes"] == 1
    assert Path(task["metrics"]["video_paths"][0]).is_file()  # lerobot rendered the env
