"""mimic replay: divergence in both modes, exit status, refusals with clear messages."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from mimic.cli import main
from mimic.commands.replay import check_actions
from mimic.errors import DatasetError


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    """Two 1 s baxter-motion episodes recorded through the simulator (no camera)."""
    from mimic.data.recorder import Recorder
    from mimic.sources.baxter_motion import BaxterMotionConfig, BaxterMotionSource

    root = tmp_path_factory.mktemp("replay") / "motion"
    src = BaxterMotionSource(BaxterMotionConfig(episode_s=1.0, max_speed_rad_s=1.0))
    rng = np.random.default_rng(0)
    with Recorder(root, src.spec()) as rec:
        for i in range(2):
            for frame in src.episode(i, rng):
                rec.add_frame(frame)
            rec.save_episode(src.episode_meta())
    src.close()
    return root


def _summary(capsys) -> dict:
    from mimic.runlog import read_manifest, recordings_root

    run = sorted(recordings_root().glob("*-replay*"))[-1]
    return read_manifest(run)["summary"]


def test_kinematic_replay_reproduces_recorded_poses(dataset, capsys):
    assert main(["replay", str(dataset), "--episode", "1", "--mode", "kinematic"]) == 0
    s = _summary(capsys)
    assert s["frames"] == 20 and s["joint_rms_rad_max"] == 0.0
    assert s["eef_mm_max"] < 1e-3  # only the float32 storage of the recorded poses differs
    assert "joint RMS max" in capsys.readouterr().out


def test_dynamic_replay_is_bounded_and_the_threshold_sets_the_exit_status(dataset, capsys):
    assert main(["replay", str(dataset), "--episode", "0", "--mode", "dynamic"]) == 0
    s = _summary(capsys)
    assert s["joint_rms_rad_max"] < 1e-6 and s["eef_mm_max"] < 1e-2 and s["passed"] is True
    # the same replay against a zero threshold must fail: float32 storage leaves ~1e-8 rad
    assert main(["replay", str(dataset), "--episode", "0", "--threshold-joint-rad", "0"]) == 1


def _copy(dataset, tmp_path, edit_spec=None, edit_episodes=None):
    root = tmp_path / "copy"
    shutil.copytree(dataset, root)
    if edit_spec:
        spec = json.loads((root / "meta/mimic.json").read_text())
        edit_spec(spec)
        (root / "meta/mimic.json").write_text(json.dumps(spec))
    if edit_episodes:
        lines = [json.loads(x) for x in (root / "meta/mimic_episodes.jsonl").read_text().splitlines()]
        (root / "meta/mimic_episodes.jsonl").write_text(
            "".join(json.dumps(edit_episodes(x)) + "\n" for x in lines)
        )
    return root


def test_refuses_a_dataset_whose_features_do_not_fit_its_robot(dataset, tmp_path, capsys):
    root = _copy(dataset, tmp_path, edit_spec=lambda s: s.update(robot="ur10e-mop"))
    assert main(["replay", str(root), "--episode", "0"]) == 2
    err = capsys.readouterr().err
    assert "feature 'observation.eef.mop_joint' is missing" in err
    assert "this robot needs ['shoulder_pan_joint'" in err


@pytest.mark.parametrize("episode", ["2", "99", "-1"])
def test_an_episode_outside_the_dataset_names_the_valid_range(dataset, episode, capsys):
    """D5: before, --episode 99 said "has no initial_state" and -1 replayed the last episode."""
    assert main(["replay", str(dataset), "--episode", episode]) == 2
    err = capsys.readouterr().err
    assert f"episode {episode} is out of range for {dataset}: valid episodes are 0..1" in err


def test_a_dataset_without_a_robot_says_so(dataset, tmp_path, capsys):
    """D6: before, a robot-less dataset (e.g. mop-video footage) said "unknown robot 'None'"."""
    root = _copy(dataset, tmp_path, edit_spec=lambda s: s.update(robot=None, kind="mop-video"))
    assert main(["replay", str(root), "--episode", "0"]) == 2
    err = capsys.readouterr().err
    assert "'mop-video' dataset recorded without a simulated robot" in err
    assert "None" not in err and "baxter, ur10e-mop" in err


def test_an_unknown_robot_lists_the_known_ones(dataset, tmp_path, capsys):
    root = _copy(dataset, tmp_path, edit_spec=lambda s: s.update(robot="r2d2"))
    assert main(["replay", str(root), "--episode", "0"]) == 2
    assert "unknown robot 'r2d2'; known: baxter, ur10e-mop" in capsys.readouterr().err


def test_refuses_a_dataset_lacking_a_needed_feature(dataset, tmp_path, capsys):
    root = _copy(dataset, tmp_path, edit_spec=lambda s: s["features"].pop("observation.eef.left"))
    assert main(["replay", str(root), "--episode", "0", "--mode", "kinematic"]) == 2
    assert "feature 'observation.eef.left' is missing" in capsys.readouterr().err


def test_refuses_missing_initial_state_and_a_model_mismatch(dataset, tmp_path, capsys):
    root = _copy(
        dataset,
        tmp_path,
        edit_spec=lambda s: s["meta"].update(model_xml_sha256="0" * 64),
        edit_episodes=lambda e: {k: v for k, v in e.items() if k != "initial_state"},
    )
    args = ["replay", str(root), "--episode", "0", "--mode", "dynamic", "--allow-model-mismatch"]
    assert main(args) == 2
    assert "episode 0 has no initial_state" in capsys.readouterr().err
    assert main(["replay", str(root), "--episode", "0", "--mode", "kinematic"]) == 2
    assert "another baxter model (model_xml_sha256 000000000000" in capsys.readouterr().err
    assert main(["replay", str(root), "--episode", "5", "--mode", "kinematic"]) == 2
    assert "valid episodes are 0..1" in capsys.readouterr().err


def test_actions_outside_the_limits_are_refused_or_clamped(capsys):
    lo, hi = np.full(3, -1.0), np.full(3, 1.0)
    a = np.zeros((4, 3))
    a[2, 1] = 1.5
    with pytest.raises(DatasetError, match=r"frame 2 j1 = 1.5000 rad \(limits \[-1.0000, 1.0000\]\)"):
        check_actions(a, lo, hi, ["j0", "j1", "j2"], clamp=False, where="ds")
    clipped, n = check_actions(a, lo, hi, ["j0", "j1", "j2"], clamp=True, where="ds")
    assert n == 1 and clipped[2, 1] == 1.0 and "clamped" in capsys.readouterr().err
    assert check_actions(np.zeros((2, 3)), lo, hi, ["a", "b", "c"], clamp=False, where="ds")[1] == 0
    past = float(np.nextafter(np.float32(1), np.float32(2)))  # a target on the limit, stored as float32
    on_limit = np.full((1, 3), past)
    assert past > 1.0
    assert check_actions(on_limit, lo, hi, ["a", "b", "c"], clamp=False, where="ds")[0].max() == 1.0


@pytest.fixture(scope="module")
def ur10e_dataset(tmp_path_factory):
    """One 1 s UR10e episode recorded in the mopping env (sinusoidal joint targets about home)."""
    from mimic.data.recorder import Recorder
    from mimic.data.spec import DatasetSpec
    from mimic.envs.base import to_features
    from mimic.envs.mop import MopEnv

    root = tmp_path_factory.mktemp("replay") / "ur10e"
    env = MopEnv(cameras=(), motion="scrub")
    obs, _ = env.reset(seed=0)
    spec = DatasetSpec("ur10e-motion", env.fps, env.features(), env.adapter.name, env.adapter.serialize())
    q0 = obs["agent_pos"][:6].astype(float)
    with Recorder(root, spec) as rec:
        initial = env.adapter.get_state().tolist()
        for t in range(30):
            a = (q0 + 0.15 * np.sin(2 * np.pi * t / 30 + np.arange(6))).astype(np.float32)
            rec.add_frame({**to_features(obs), "action": a, "task": "joint motion"})
            obs, *_ = env.step(a.astype(float))
        rec.save_episode({"initial_state": initial})
    env.close()
    return root


@pytest.mark.parametrize("mode", ["kinematic", "dynamic"])
def test_a_ur10e_dataset_replays(ur10e_dataset, mode, capsys):
    """Before, replay refused every robot but Baxter ("mimic replay replays: baxter")."""
    assert (
        main(["replay", str(ur10e_dataset), "--episode", "0", "--mode", mode, "--camera", "third_person"])
        == 0
    )
    s = _summary(capsys)
    assert s["frames"] == 30 and s["passed"] is True
    assert s["joint_rms_rad_max"] < 1e-6 and s["eef_mm_max"] < 1e-2  # float32 storage only
