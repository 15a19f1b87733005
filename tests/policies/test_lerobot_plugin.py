"""mimic policies inside stock LeRobot: ``lerobot-train --policy.type=mimic_correspondence`` trains the
MLP through LeRobot's own loop on a vive-baxter dataset, the checkpoint loads in mimic (teleop and
eval included, with the dataset and arm it recorded), exported mimic checkpoints load in LeRobot's
factory and run in ``lerobot-eval --env.type=mimic_pick_place --env.operator=true``.

The stock commands run as a user runs them after the README's setup: in a clean environment (no
PYTHONPATH), from a folder outside the repository, with no discovery flags: the plug-in
distributions ``lerobot_policy_mimic`` / ``lerobot_env_mimic`` are found by name. The discovery
flags of a plain ``pip install mimic`` are tested too."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from mimic.cli import main
from mimic.errors import CheckpointError
from mimic.policies import load_policy
from mimic.policies.correspondence.config import CorrespondenceConfig
from mimic.policies.correspondence.kernels import KernelExpansionModel, LinearModel
from mimic.policies.correspondence.mlp import MLPModel, build_torch
from mimic.policies.correspondence.model import CorrespondenceModel, Standardiser
from mimic.policies.correspondence.policy import CorrespondencePolicy

PLUGIN = "--policy.discover_packages_path=mimic.policies.lerobot_plugin"
REPO = Path(__file__).resolve().parents[2]
torch.set_num_threads(1)


ENV_PLUGIN = "--env.discover_packages_path=mimic.envs"


def lerobot_cli(name: str, *args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    """A stock lerobot command of this environment, in a clean shell's environment (no PYTHONPATH)."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH" and not k.startswith("PYTEST")}
    env |= {"HF_HUB_OFFLINE": "1", "WANDB_MODE": "disabled", "OMP_NUM_THREADS": "1"}
    exe = Path(sys.executable).parent / name
    return subprocess.run([str(exe), *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def vive(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("vive") / "vive"
    argv = [
        "record",
        "vive-baxter",
        "--root",
        str(root),
        "--demonstrators",
        "2",
        "--session-seconds",
        "5",
        "--episodes",
        "4",
    ]
    assert main(argv) == 0
    return root


@pytest.fixture(scope="module")
def trained(vive: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    from mimic.data.spec import read_episode_meta

    metas = read_episode_meta(vive)
    right = [int(m["episode_index"]) for m in metas if m["arm"] == "right" and m["demonstrator"] == 0]
    assert right, "the dataset has right-arm episodes of demonstrator 0 (1 is withheld)"
    out = tmp_path_factory.mktemp("lr") / "run"
    r = lerobot_cli(
        "lerobot-train", "--policy.type=mimic_correspondence", "--policy.depth=2", "--policy.width=16",
        "--policy.device=cpu", "--policy.push_to_hub=false", "--dataset.repo_id=local/vive",
        f"--dataset.root={vive}", f"--dataset.episodes=[{','.join(map(str, right))}]", "--steps=30", "--batch_size=32",
        "--save_freq=30", "--log_freq=10", "--num_workers=0", "--wandb.enable=false", f"--output_dir={out}",
        cwd=out.parent,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr[-3000:]
    ckpt = out / "checkpoints" / "last" / "pretrained_model"
    assert (ckpt / "model.safetensors").is_file(), r.stderr[-2000:]
    (out / "train.log").write_text(r.stdout + r.stderr)
    return ckpt


def test_lerobot_train_fits_the_mlp_and_mimic_loads_it(trained: Path, vive: Path):
    from lerobot.policies.factory import make_pre_post_processors

    from mimic.policies.correspondence.data import load_correspondence
    from mimic.policies.lerobot_plugin.modeling_mimic_correspondence import MimicCorrespondencePolicy

    assert json.loads((trained / "config.json").read_text())["type"] == "mimic_correspondence"
    policy = load_policy(trained)
    assert policy.type == "correspondence" and policy.model.name == "mlp" and policy.model.depth == 2
    data = load_correspondence(vive).for_arm("right")
    lr = MimicCorrespondencePolicy.from_pretrained(trained)
    pre, post = make_pre_post_processors(lr.config, pretrained_path=str(trained))
    X = torch.as_tensor(data.X[:64], dtype=torch.float32)
    via_lerobot = post(lr.select_action(pre({"observation.state": X})))
    via_mimic = policy.select_action({"observation.state": X})
    np.testing.assert_allclose(via_mimic.numpy(), via_lerobot.numpy(), atol=1e-5)
    # LeRobot's own loop optimised it: the logged training loss (MSE of z-scores) went down
    log = (trained.parents[2] / "train.log").read_text()
    losses = [float(v) for v in re.findall(r" loss:([0-9.]+)", log)]
    assert len(losses) == 3 and losses[-1] < losses[0], losses


def test_the_lerobot_checkpoint_records_its_dataset_arm_and_demonstrators(trained: Path, vive: Path):
    policy = load_policy(trained)
    assert Path(policy.extra["dataset"]).resolve() == vive.resolve()
    assert policy.extra["arm"] == "right" and policy.extra["calibrated"] is False
    assert policy.extra["train_demonstrators"] == [0] and policy.extra["withheld_demonstrator"] == 1
    assert json.loads((trained / "config.json").read_text())["dataset_root"] == str(vive)


def test_mimic_eval_takes_the_lerobot_checkpoint(trained: Path, vive: Path, tmp_path: Path):
    # as a mimic checkpoint: the withheld demonstrator comes from the checkpoint (no --test-demonstrator)
    argv = ["eval", "correspondence", "--dataset", str(vive), "--policies", str(trained),
            "--out", str(tmp_path / "report")]  # fmt: skip
    assert main(argv) == 0
    results = json.loads((tmp_path / "report" / "results.json").read_text())
    rmse = results["t1"]["mlp"]["right"][0]
    assert np.isfinite(rmse) and rmse > 0
    assert results["info"]["mlp"]["right"]["depth"] == 2  # the lerobot-trained 2 x 16 network


@pytest.mark.slow  # builds the robosuite pick-and-place scene (~25 s a trial on 2 cores)
def test_the_lerobot_checkpoint_runs_in_mimic_teleop(vive: Path, trained: Path):
    # the checkpoint records its dataset (the operator's hand range): no --dataset, as for mimic's own
    argv = ["teleop", "pick-place", "--policy", str(trained), "--operators", "1", "--trials", "1",
            "--max-seconds", "1", "--camera-hz", "0", "--jitter-seconds", "0"]  # fmt: skip
    assert main(argv) == 0


def _eval_in_teleop_env(export: Path, out: Path, *flags: str) -> dict:
    r = lerobot_cli(
        "lerobot-eval", f"--policy.path={export}", *flags, "--policy.device=cpu",
        "--env.type=mimic_pick_place", "--env.operator=true", "--env.cameras=[]", "--env.episode_length=3",
        "--eval.n_episodes=1", "--eval.batch_size=1", "--seed=100000", f"--output_dir={out}", cwd=out.parent,
    )  # fmt: skip
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-3000:]
    return json.loads((out / "eval_info.json").read_text())


def test_lerobot_eval_runs_an_exported_mimic_policy_in_the_teleop_env(tmp_path: Path):
    """``lerobot-eval --policy.path=<export> --env.type=mimic_pick_place``: the correspondence model
    maps the simulated operator's Vive state to the arm (no discovery flags), and the flags of a
    plain ``pip install mimic`` are accepted with --policy.path (LeRobot hands them to the config)."""
    fitted_like("mlp").save_pretrained(tmp_path / "mimic")
    assert main(["policy", "export", str(tmp_path / "mimic"), str(tmp_path / "export")]) == 0
    info = _eval_in_teleop_env(tmp_path / "export", tmp_path / "eval")
    assert info["overall"]["n_episodes"] == 1 and info["per_task"][0]["metrics"]["successes"] == [False]
    info = _eval_in_teleop_env(tmp_path / "export", tmp_path / "eval-flags", PLUGIN, ENV_PLUGIN)
    assert info["overall"]["n_episodes"] == 1


def test_teleop_loads_the_lerobot_checkpoint_and_checks_its_arm(trained: Path, tmp_path: Path, capsys):
    """``mimic teleop pick-place --policy DIR`` loads it (the arm check runs after loading)."""
    left = tmp_path / "left"
    shutil.copytree(trained, left)
    cfg = json.loads((left / "config.json").read_text())
    (left / "config.json").write_text(json.dumps({**cfg, "arm": "left"}))
    assert main(["teleop", "pick-place", "--policy", str(left), "--trials", "1"]) == 2
    assert "uses the right arm; this model is for the left arm" in capsys.readouterr().err
    (left / "model.safetensors").write_bytes(b"\0" * 16)
    assert main(["teleop", "pick-place", "--policy", str(left), "--trials", "1"]) == 2
    assert "model.safetensors: not a readable safetensors file" in capsys.readouterr().err


@pytest.mark.parametrize("model", ["linear", "mlp", "svr-rbf"])
def test_an_exported_mimic_checkpoint_acts_the_same_in_lerobot(model: str, tmp_path: Path):
    from lerobot.policies.factory import get_policy_class, make_pre_post_processors

    from mimic.policies.lerobot_plugin.export import export_lerobot

    policy = fitted_like(model)
    obs = {"observation.state": torch.randn(5, 14, generator=torch.Generator().manual_seed(0))}
    policy.save_pretrained(tmp_path / "mimic")
    out = export_lerobot(tmp_path / "mimic", tmp_path / "lerobot")
    cls = get_policy_class(json.loads((out / "config.json").read_text())["type"])
    lr = cls.from_pretrained(out)
    pre, post = make_pre_post_processors(lr.config, pretrained_path=str(out))
    got = post(lr.select_action(pre(dict(obs))))
    want = policy.select_action(obs)
    np.testing.assert_allclose(got.numpy(), want.numpy(), rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(
        load_policy(out).select_action(obs).numpy(), want.numpy(), rtol=1e-4, atol=1e-4
    )
    weights = out / "model.safetensors"
    data = bytearray(weights.read_bytes())
    data[-1] ^= 0xFF  # a changed weight: LeRobot's own loader refuses it too
    weights.write_bytes(bytes(data))
    with pytest.raises(CheckpointError, match="changed after it was saved"):
        cls.from_pretrained(out)


def fitted_like(model: str) -> CorrespondencePolicy:
    """A correspondence policy with random parameters of the given model's form."""
    rng = np.random.default_rng(1)
    std = Standardiser(rng.normal(size=14), 1 + rng.random(14), rng.normal(size=7), 1 + rng.random(7))
    if model == "linear":
        m: CorrespondenceModel = LinearModel(rng.normal(size=(7, 14)), rng.normal(size=7))
    elif model == "mlp":
        m = MLPModel.from_torch(build_torch(2, 16), 2, 16, std, {})
    else:
        S, A = rng.normal(size=(9, 14)), rng.normal(size=(9, 7))
        m = KernelExpansionModel(model, "rbf", 1 / 14, 0, 1.0, S, A, rng.normal(size=7), std)
    return CorrespondencePolicy(m, CorrespondenceConfig(model=model), {"arm": "right"})


def test_lerobot_refuses_to_train_a_closed_form_model():
    from lerobot.configs.types import FeatureType, PolicyFeature

    from mimic.policies.lerobot_plugin.configuration_mimic_correspondence import MimicCorrespondenceConfig
    from mimic.policies.lerobot_plugin.modeling_mimic_correspondence import MimicCorrespondencePolicy

    cfg = MimicCorrespondenceConfig(
        model="svr-rbf", n_support=4, device="cpu",
        input_features={"observation.state": PolicyFeature(FeatureType.STATE, (14,))},
        output_features={"action": PolicyFeature(FeatureType.ACTION, (7,))},
    )  # fmt: skip
    batch = {"observation.state": torch.zeros(2, 14), "action": torch.zeros(2, 7)}
    with pytest.raises(ValueError, match="closed-form fit: train it with `mimic train correspondence`"):
        MimicCorrespondencePolicy(cfg).forward(batch)
    with pytest.raises(ValueError, match=r"needs the feature 'observation\.state' of shape \[14\]"):
        MimicCorrespondenceConfig(device="cpu", input_features={}, output_features={}).validate_features()


def test_policy_command_exports_and_describes(tmp_path: Path, capsys):
    fitted_like("mlp").save_pretrained(tmp_path / "mlp")
    assert main(["policy", "export", str(tmp_path / "mlp"), str(tmp_path / "lr")]) == 0
    assert json.loads((tmp_path / "lr" / "config.json").read_text())["type"] == "mimic_correspondence"
    assert (tmp_path / "lr" / "policy_preprocessor.json").is_file()
    assert main(["policy", "info", str(tmp_path / "lr")]) == 0
    out = capsys.readouterr().out
    assert (
        "type 'mimic_correspondence' (loads as CorrespondencePolicy)" in out
        and "net.0.weight: [16, 14]" in out
    )
    assert main(["policy", "export", str(tmp_path / "mlp"), str(tmp_path / "lr")]) == 2
    assert "exists; export writes a new folder" in capsys.readouterr().err


def test_policy_command_names_an_unknown_type(tmp_path: Path, capsys):
    fitted_like("linear").save_pretrained(tmp_path / "p")
    doc = json.loads((tmp_path / "p" / "config.json").read_text())
    (tmp_path / "p" / "config.json").write_text(json.dumps({**doc, "type": "act"}))
    assert main(["policy", "info", str(tmp_path / "p")]) == 2
    err = capsys.readouterr().err
    assert "unknown policy type (in" in err and "'act'; known: correspondence, goal-ioc" in err
