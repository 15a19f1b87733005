"""Tiny chain through the real CLI: a two-view dataset → `mimic train tcn` → `mimic train pilqr` → rollout."""

from __future__ import annotations

import json

import numpy as np
import pytest


def _write_dataset(root, n_people: int = 3, T: int = 48) -> None:
    """A two-view dataset in the mop-video layout (blob frames; the importer's own spec)."""
    import cv2

    from mimic.data.importers.mop_videos import mop_video_spec
    from mimic.data.recorder import Recorder

    size = 32
    with Recorder(root, mop_video_spec(size, 10)) as rec:
        for p in range(n_people):
            rng = np.random.default_rng(p)
            phase = rng.uniform(0, np.pi)
            for t in range(T):
                a = np.full((size, size, 3), (40, 90, 40), np.uint8)
                b = np.full((size, size, 3), (70, 60, 50), np.uint8)
                u, v = 0.5 + 0.4 * np.sin(0.15 * t + phase), t / T
                cv2.circle(a, (int(4 + 24 * u), int(4 + 24 * v)), 3, (200, 50, 50), -1)
                cv2.circle(b, (int(4 + 24 * v), int(28 - 24 * u)), 3, (200, 50, 50), -1)
                rec.add_frame({"observation.images.third_person": a, "observation.images.first_person": b,
                               "observation.environment_state": np.array([u, v, 0.0], np.float32), "task": "scrub"})  # fmt: skip
            rec.save_episode({"demonstrator": p, "motion": "scrub"})


@pytest.mark.slow  # ~30 s alone, ~90 s on the shared 2 cores
def test_train_tcn_then_pilqr_through_the_cli(tmp_path, capsys):
    from mimic.cli import main
    from mimic.policies.pilqr.rollout import load_controller, rollout

    ds = tmp_path / "mop"
    _write_dataset(ds)
    tcn_toml = tmp_path / "tcn.toml"
    tcn_toml.write_text(
        "image_size = 32\nsteps = 30\nbatch_size = 8\nframe_stride = 1\nval_fraction = 0.34\n"
    )
    assert (
        main(
            ["train", "tcn", "--dataset", str(ds), "--out", str(tmp_path / "tcn"), "--config", str(tcn_toml)]
        )
        == 0
    )
    doc = json.loads((tmp_path / "tcn" / "config.json").read_text())
    assert (
        doc["type"] == "tcn"
        and 0 <= doc["extra"]["alignment_val"] <= 1
        and len(doc["extra"]["val_demonstrators"]) == 1
    )
    pilqr_toml = tmp_path / "pilqr.toml"
    pilqr_toml.write_text(
        "horizon = 4\nimage_size = 32\nlog_frames_every = 1\n[algorithm]\niterations = 1\nsamples = 2\n"
    )
    out = tmp_path / "pilqr"
    argv = ["train", "pilqr", "--dataset", str(ds), "--tcn", str(tmp_path / "tcn"), "--motion", "scrub",
            "--out", str(out), "--config", str(pilqr_toml), "--start", "home"]  # fmt: skip
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "pilqr: scrub" in printed and "noise-free cost" in printed
    summary = json.loads((out / "config.json").read_text())["extra"]
    assert summary["final_cost"] <= summary["initial_cost"]  # never ends above its start
    assert len(summary["predicted_improvement"]) == 1 and len(summary["kl_returned"]) == 1
    policy = load_controller(out)
    assert policy.controller.T == 4 and len(policy.meta["history"]) == 1
    assert str(policy.meta["demonstrator"]) == doc["extra"]["val_demonstrators"][0]  # the held-out person
    np.testing.assert_array_equal(policy.human_frame_index, [0, 1, 2, 3])  # 10 Hz control = 10 fps video
    assert rollout(policy, image_size=32)["frames"]["third_person"].shape == (5, 32, 32, 3)
    run = json.loads(next((tmp_path / "recordings").glob("*-train-pilqr/run.json")).read_text())
    assert run["status"] == "ok" and run["summary"]["rollouts"] == 4
    # the lockstep backend draws the torchrl path's noise: the same first batch, so the same first cost
    assert main([*argv[:-6], "--out", str(tmp_path / "pilqr-ls"), *argv[-4:], "--backend", "lockstep"]) == 0
    assert "(lockstep)" in capsys.readouterr().out
    history_ls = json.loads((tmp_path / "pilqr-ls" / "config.json").read_text())["extra"]["history"]
    np.testing.assert_allclose(history_ls[0]["cost_mean"], summary["history"][0]["cost_mean"], rtol=1e-5)
    grid = (
        pilqr_toml.read_text()
        + "[select]\nbeta = [0.0]\na1 = [0.0, 100.0]\na2 = [1000.0]\nz_offset = [0.0]\nburn_in_steps = [0]\n"
    )
    (tmp_path / "sel.toml").write_text(grid)
    argv = ["train", "pilqr", "--select-weights", "--dataset", str(ds), "--tcn", str(tmp_path / "tcn"),
            "--out", str(tmp_path / "w"), "--config", str(tmp_path / "sel.toml")]  # fmt: skip
    assert main(argv) == 0
    chosen = json.loads((tmp_path / "w" / "weights.json").read_text())
    assert set(chosen["auc_per_take"]) == {str(k) for k in range(3)} - {
        str(3 * 0 + int(doc["extra"]["val_demonstrators"][0]))
    }
    assert chosen["weights"]["a1"] in (0.0, 100.0) and 0 <= chosen["criterion"] <= 1
    assert "train with --config" in capsys.readouterr().out


def test_train_pilqr_names_a_missing_motion(tmp_path):
    from mimic.cli import main
    from mimic.errors import DatasetError
    from mimic.policies.pilqr.mop import pick_human_episode

    ds = tmp_path / "mop"
    _write_dataset(ds, n_people=1, T=12)
    with pytest.raises(DatasetError, match="no episode with task 'sawtooth'"):
        pick_human_episode(ds, "sawtooth", [])
    assert (
        main(
            [
                "train",
                "pilqr",
                "--dataset",
                str(ds),
                "--tcn",
                str(tmp_path / "nope"),
                "--out",
                str(tmp_path / "o"),
            ]
        )
        == 2
    )
