"""The simulated mopping demonstrations: motion paths, the clapper, the two cameras' raw videos."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mimic.errors import ConfigError, UnknownNameError
from mimic.sources.mop_motions import (
    BOX_DEPTH_M,
    BOX_WIDTH_M,
    MOTIONS,
    Style,
    make_path,
    min_jerk,
    via_points,
)

STYLE = Style(speed_m_s=0.5, stroke_m=0.55, start_uv_m=(0.15, 0.0), dwell_s=0.1, repeats=2)


def test_min_jerk_boundary_conditions() -> None:
    tau = np.array([0.0, 0.5, 1.0])
    np.testing.assert_allclose(min_jerk(tau), [0.0, 0.5, 1.0])
    h = 1e-5  # zero velocity at both ends (finite differences)
    assert abs(min_jerk(np.array([h]))[0] / h) < 1e-6
    assert abs((1 - min_jerk(np.array([1 - h]))[0]) / h) < 1e-6


@pytest.mark.parametrize("motion", MOTIONS)
def test_paths_stay_inside_the_box_and_hit_their_via_points(motion: str) -> None:
    path = make_path(motion, STYLE)
    t = np.linspace(0, path.duration_s, 400)
    uv = path.position(t)
    assert np.all((uv[:, 0] >= 0.05) & (uv[:, 0] <= BOX_DEPTH_M - 0.05))
    assert np.all(np.abs(uv[:, 1]) <= BOX_WIDTH_M / 2 - 0.05)
    for k, p in enumerate(path.points):  # the path passes through every via point at its knot time
        tk = path.t_knots[min(2 * k, len(path.t_knots) - 1)] if k else 0.0
        np.testing.assert_allclose(path.position(tk), p, atol=1e-9)
    speed = np.linalg.norm(np.diff(uv, axis=0), axis=1) / np.diff(t)
    assert speed.max() < 2.0 * STYLE.speed_m_s  # min-jerk peak = 1.875 × the mean speed


def test_motion_shapes() -> None:
    left, right = via_points("forward-left", STYLE), via_points("forward-right", STYLE)
    assert left[2, 1] > left[1, 1] and right[2, 1] < right[1, 1]  # the 90° turn goes left (+v) / right (−v)
    assert left[1, 0] - left[0, 0] == pytest.approx(STYLE.stroke_m)  # forward stroke first
    scrub = via_points("scrub", STYLE)
    np.testing.assert_allclose(scrub[0], scrub[2])  # back and forth between two points
    with pytest.raises(UnknownNameError, match="sawtooth"):
        via_points("mopwalk", STYLE)


def test_config_rejects_bad_values() -> None:
    from mimic.config import from_dict
    from mimic.sources.mop_video import MopVideoConfig

    with pytest.raises(ConfigError, match="motions"):
        from_dict(MopVideoConfig, {"motions": ["dance"]})
    with pytest.raises(ConfigError, match="unknown key 'colour'"):
        from_dict(MopVideoConfig, {"colour": 1})


def test_one_take_two_cameras_with_ground_truth(tmp_path) -> None:
    from mimic.robots.render_env import setup_rendering

    setup_rendering()
    from mimic.sources.mop_video import MopVideoConfig, record_take, sample_demonstrators
    from mimic.vision.sync import find_clapper
    from mimic.vision.video import read_frames, video_info

    cfg = MopVideoConfig(width=128, height=96, repeats=1, noise_std=2.0)
    person = sample_demonstrators(2, np.random.default_rng(3))[1]
    truth = record_take(person, "scrub", 1, cfg, tmp_path, np.random.default_rng(4))
    meta = json.loads((tmp_path / "take.json").read_text())
    assert meta["motion"] == "scrub" and "truth" not in json.dumps(meta)
    starts = [c["start_s"] for c in truth["cameras"].values()]
    assert starts[0] != starts[1]  # the cameras start at different times
    for cam, c in truth["cameras"].items():
        fps, n, w, h = video_info(tmp_path / f"{cam}.mp4")
        assert (fps, w, h) == (30.0, 128, 96) and n == c["n_frames"] == len(c["mop_head_box_m"])
        found = find_clapper(read_frames(tmp_path / f"{cam}.mp4", stop=c["clapper_frame"] + 40), cam)
        assert abs(found.clapper_frame - c["clapper_frame"]) <= 1
        heads = np.array(c["mop_head_box_m"])
        assert np.all(heads[:, 0] > 0) and np.all(np.abs(heads[:, 1]) < BOX_WIDTH_M / 2)
