"""Table VII: the metrics on known motions, and the tiny record → import → train → eval chain."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from mimic.eval.mop_metrics import score


def moving_square(direction: tuple[int, int], n: int = 8) -> list[np.ndarray]:
    frames = []
    for k in range(n):
        img = np.full((90, 120, 3), 100, np.uint8)
        x, y = 40 + direction[0] * 3 * k, 40 + direction[1] * 3 * k
        cv2.rectangle(img, (x, y), (x + 14, y + 14), (30, 200, 60), -1)
        frames.append(img)
    return frames


def test_score_same_and_opposite_motion() -> None:
    uv = np.stack([np.linspace(0.2, 0.4, 8), np.zeros(8)], axis=1)
    same = score(moving_square((1, 0)), moving_square((1, 0)), uv, uv + np.array([0.0, 0.1]), uv)
    assert same.cosine == pytest.approx(1.0, abs=1e-6)
    assert same.distance_m == pytest.approx(0.1) and same.distance_truth_m == pytest.approx(0.1)
    opposite = score(moving_square((1, 0)), moving_square((-1, 0)), uv, uv, None)
    assert opposite.cosine < -0.95 and opposite.distance_m == 0.0 and np.isnan(opposite.distance_truth_m)
    across = score(moving_square((1, 0)), moving_square((0, 1)), uv, uv)
    assert abs(across.cosine) < 0.2


@pytest.mark.slow
def test_cli_chain_record_import_train_eval(tmp_path) -> None:
    from mimic.cli import main

    (tmp_path / "r.toml").write_text(
        '[mop-video]\ndemonstrators = 1\nmotions = ["scrub"]\ntakes = 1\nwidth = 128\nheight = 96\nrepeats = 1\n'
    )
    raw, ds, ck, rep = tmp_path / "raw", tmp_path / "ds", tmp_path / "ck", tmp_path / "rep"
    assert main(["record", "mop-video", "--raw", str(raw), "--config", str(tmp_path / "r.toml")]) == 0
    assert main(["import", "mop-videos", str(raw), "--root", str(ds), "--size", "96"]) == 0
    assert main(["train", "mop-tracking", "--dataset", str(ds), "--task", "scrub", "--out", str(ck)]) == 0
    extra = json.loads((ck / "config.json").read_text())["extra"]
    assert extra["ik_success_rate"] > 0.9 and extra["tracking_error_mean_m"] < 0.15
    assert (
        main(
            [
                "eval",
                "mop",
                "--checkpoint",
                str(ck),
                "--method",
                "tracking",
                "--out",
                str(rep),
                "--size",
                "96",
            ]
        )
        == 0
    )
    text = (rep / "report.md").read_text()
    assert (
        "Method 1 (Tracking and IK)" in text
        and (rep / "frames.png").is_file()
        and (rep / "trajectories.png").is_file()
    )
    row = next(line for line in text.splitlines() if line.startswith("| Method 1"))
    cos, dist = (float(v) for v in row.split("|")[2:4])
    assert -1.0 <= cos <= 1.0 and 0.0 <= dist < 0.5


def test_method_1_is_rescored_on_method_2s_frames() -> None:
    from types import SimpleNamespace

    from mimic.eval.mop import same_frames_as_pilqr

    T = 12
    frames = moving_square((1, 0), T)
    uv = np.stack([np.linspace(0.2, 0.5, T), np.zeros(T)], axis=1)
    run = SimpleNamespace(
        frames=np.array(frames),
        mop_head_world_m=np.zeros((T, 3)),
        q_rad=np.zeros((T, 6)),
        q_target_rad=np.zeros((T, 6)),
        contact_n=np.zeros(T),
    )
    r1 = {"run": run, "robot_uv": uv + 0.05, "human_episode": 3, "robot_ortho": frames}
    idx = np.array([0, 3, 6, 9, 20])  # method 2's human frames (20: past method 1's run, dropped)
    human = {3: (moving_square((-1, 0), T), uv, uv)}
    got = same_frames_as_pilqr({"tracking": r1, "tcn-pilqr": {"human_episode": 3, "human_index": idx}}, human)
    np.testing.assert_array_equal(got["human_index"], [0, 3, 6, 9])
    assert got["scores"].cosine < -0.95  # the human moves the other way in every kept frame pair
    assert len(got["scores"].per_frame_cos) == 3 and got["scores"].distance_m == pytest.approx(
        0.05 * np.sqrt(2)
    )
    other = {"tracking": r1, "tcn-pilqr": {"human_episode": 4, "human_index": idx}}
    assert same_frames_as_pilqr(other, human) is None  # different demonstrations: no common frames
    assert same_frames_as_pilqr({"tracking": r1, "tcn-pilqr": None}, human) is None
