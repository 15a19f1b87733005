"""End to end with stock LeRobot: `mimic record pick-place` → `lerobot-train --policy.type=act` →
`lerobot-eval --env.type=mimic_pick_place --eval.recording=true` in mimic's environment (tiny
settings, offline), in a clean environment: no PYTHONPATH, no discovery flags (the plug-in
distributions lerobot_env_mimic / lerobot_policy_mimic are found by name), run from a folder
outside the repository. The rollout dataset validates and replays in mimic; so do the rollouts of
a stock ACT in `mimic_mop`."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mimic.cli import main
from mimic.data.io import episode_frames
from mimic.data.spec import read_episode_meta, read_spec
from mimic.envs.mop import MopEnv
from mimic.envs.pick_place import PickPlaceEnv

BIN = Path(sys.executable).parent
REPO = Path(__file__).resolve().parents[2]


def clean_env() -> dict[str, str]:
    """A shell's environment with nothing pointing at mimic's sources (no PYTHONPATH)."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH" and not k.startswith("PYTEST")}
    # nothing is downloaded: ACT's backbone starts from random weights
    return {**env, "HF_HUB_OFFLINE": "1", "OMP_NUM_THREADS": "1", "WANDB_MODE": "disabled"}


def _run(cmd: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    env = clean_env()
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
            "--env.type=mimic_pick_place",
            "--env.image_size=32",
            "--env.episode_length=4",
            "--eval.n_episodes=2",
            "--eval.batch_size=2",  # LeRobot 0.6.1 records one rollout per folder: all episodes in one
            "--eval.recording=true",
            "--seed=100000",
            f"--output_dir={out}",
        ],
        tmp_path,
    )
    info = json.loads((out / "eval_info.json").read_text())
    (task,) = info["per_task"]
    assert task["task_group"] == "mimic_pick_place"
    # 4 steps (0.2 s) cannot carry the box 0.2 m: the env's is_success reaches lerobot as a failure
    assert task["metrics"]["successes"] == [False, False] and info["overall"]["n_episodes"] == 2
    # one dataset per env (LeRobot's layout), each with mimic's metadata: seed, initial state, names
    recs = sorted((out / "recordings" / "mimic_pick_place_0").glob("env_*"))
    assert [r.name for r in recs] == ["env_0", "env_1"]
    seeds = []
    for rec in recs:
        spec = read_spec(rec)
        assert spec is not None and spec.kind == "pick-place" and spec.robot == "baxter"
        assert {"observation.state", "observation.images.teleop_view", "action"} <= set(spec.features)
        assert spec.features["observation.state"]["names"][:2] == ["right_s0.pos", "right_s1.pos"]
        (meta,) = read_episode_meta(rec)
        seeds.append(meta["seed"])
        cols = episode_frames(rec, 0)
        assert cols["observation.state"].shape == (4, 17) and cols["action"].shape == (4, 8)
        assert main(["dataset", "validate", str(rec)]) == 0
        assert main(["replay", str(rec), "--episode", "0", "--mode", "kinematic"]) == 0
    assert sorted(seeds) == [100000, 100001]  # lerobot-eval's seeds


def untrained_act(out: Path, size: int) -> Path:
    """A stock ACT for ``mimic_mop``'s features (state 12, ``third_person``, 6 joint targets), saved as
    lerobot-train saves one, from random weights: its actions sit near the UR10e's home posture."""
    import torch
    from lerobot.configs.types import FeatureType, PolicyFeature
    from lerobot.policies.act.configuration_act import ACTConfig
    from lerobot.policies.act.modeling_act import ACTPolicy
    from lerobot.policies.factory import make_pre_post_processors

    from mimic.robots.ur10e_mop import HOME_Q_RAD

    torch.manual_seed(0)
    inputs = {"observation.state": PolicyFeature(FeatureType.STATE, (12,)),
              "observation.images.third_person": PolicyFeature(FeatureType.VISUAL, (3, size, size))}  # fmt: skip
    cfg = ACTConfig(
        input_features=inputs, output_features={"action": PolicyFeature(FeatureType.ACTION, (6,))},
        device="cpu", push_to_hub=False, pretrained_backbone_weights=None, chunk_size=5, n_action_steps=5,
        dim_model=32, dim_feedforward=64, n_heads=2, n_encoder_layers=1, n_decoder_layers=1, n_vae_encoder_layers=1,
    )  # fmt: skip
    stats = {"observation.state": {"mean": np.zeros(12), "std": np.ones(12)},
             "action": {"mean": HOME_Q_RAD, "std": np.full(6, 0.01)},
             "observation.images.third_person": {"mean": np.full((3, 1, 1), 0.5), "std": np.full((3, 1, 1), 0.25)}}  # fmt: skip
    ACTPolicy(cfg).save_pretrained(out)
    for pipeline in make_pre_post_processors(cfg, dataset_stats=stats):
        pipeline.save_pretrained(out)
    return out


def test_lerobot_eval_records_mop_rollouts_that_validate_and_replay(tmp_path, capsys):
    """`--eval.recording=true` on mimic_mop: each env's rollout gets mimic's metadata (its own seed and
    reference: every episode starts at home, so the first reward tells them apart) and replays
    dynamically (the action is the joint targets)."""
    model = untrained_act(tmp_path / "act", 32)
    out = tmp_path / "eval"
    _run(
        [
            str(BIN / "lerobot-eval"),
            f"--policy.path={model}",
            "--policy.device=cpu",
            "--env.type=mimic_mop",
            "--env.image_size=32",  # LeRobot's AV1 encoder dies (SIGFPE) on 24 px videos
            "--env.episode_length=4",
            "--eval.n_episodes=2",
            "--eval.batch_size=2",
            "--eval.recording=true",
            "--seed=200000",
            f"--output_dir={out}",
        ],
        tmp_path,
    )
    recs = sorted((out / "recordings" / "mimic_mop_0").glob("env_*"))
    assert [r.name for r in recs] == ["env_0", "env_1"]
    seeds = []
    for rec in recs:
        spec = read_spec(rec)
        assert (
            spec is not None and spec.kind == "mop-rollout" and spec.robot == "ur10e-mop" and spec.fps == 30
        )
        assert spec.features["observation.state"]["names"][:2] == [
            "shoulder_pan_joint.pos",
            "shoulder_lift_joint.pos",
        ]
        assert {"observation.eef.mop_joint", "observation.images.third_person", "action"} <= set(
            spec.features
        )
        (meta,) = read_episode_meta(rec)
        seeds.append(meta["seed"])
        cols = episode_frames(rec, 0)
        assert cols["observation.state"].shape == (4, 12) and cols["action"].shape == (4, 6)
        # the recorded reward is the env's: minus the distance to this episode's reference path
        sim = MopEnv(cameras=())
        try:
            sim.reset(seed=meta["seed"])
            np.testing.assert_allclose(sim.reference_uv_m, meta["reference_uv_m"])
            _, reward, *_ = sim.step(cols["action"][0])
        finally:
            sim.close()
        assert cols["next.reward"][0] == pytest.approx(reward, abs=1e-6)
        assert main(["dataset", "validate", str(rec)]) == 0
        assert main(["replay", str(rec), "--episode", "0"]) == 0  # dynamic: initial state + joint targets
        assert "replay dynamic" in capsys.readouterr().out
    assert sorted(seeds) == [200000, 200001]
