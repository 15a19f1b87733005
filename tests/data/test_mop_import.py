"""`mimic record mop-video` → `mimic import mop-videos`: blue-sheet sync within ±1 frame, the dataset."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from mimic.cli import main
from mimic.errors import DatasetError

RECIPE = """[mop-video]
demonstrators = 1
motions = ["scrub", "forward-left"]
takes = 1
width = 128
height = 96
repeats = 1
"""


@pytest.fixture(scope="module")
def raw(tmp_path_factory):
    d = tmp_path_factory.mktemp("mop")
    (d / "recipe.toml").write_text(RECIPE)
    assert (
        main(
            [
                "record",
                "mop-video",
                "--raw",
                str(d / "raw"),
                "--config",
                str(d / "recipe.toml"),
                "--seed",
                "7",
            ]
        )
        == 0
    )
    return d


def test_import_recovers_the_generated_offsets(raw) -> None:
    from mimic.data.spec import read_episode_meta, read_spec
    from mimic.policies.mop_tracking.pipeline import load_episode

    root = raw / "ds"
    assert main(["import", "mop-videos", str(raw / "raw"), "--root", str(root), "--size", "64"]) == 0
    metas = read_episode_meta(root)
    assert [m["task"] for m in metas] == ["forward-left", "scrub"]  # sorted take folders
    for m in metas:
        gen, found = m["generated_clapper_frames"], {c: v["clapper_frame"] for c, v in m["sync"].items()}
        for cam in gen:
            assert abs(found[cam] - gen[cam]) <= 1, (m["take_id"], cam, found, gen)
        assert abs(m["view_offset_frames"] - m["generated_view_offset_frames"]) <= 1
    spec = read_spec(root)
    assert spec.kind == "mop-video" and spec.features["observation.images.first_person"]["shape"] == (
        64,
        64,
        3,
    )
    frames, env, task, fps = load_episode(root, 1)
    truth = json.loads((raw / "raw" / metas[1]["take_id"] / "truth.json").read_text())
    r = metas[1]["sync"]["third_person"]["clapper_frame"]
    heads = np.array(truth["cameras"]["third_person"]["mop_head_box_m"])
    np.testing.assert_allclose(env, heads[r : r + len(env)], atol=1e-5)  # ground truth of the kept frames
    assert (
        frames.shape[1:] == (64, 64, 3)
        and len(frames) == metas[1]["frames"]
        and task == "scrub"
        and fps == 30
    )


def test_real_footage_without_sidecars(raw, tmp_path, capsys) -> None:
    from mimic.data.spec import read_episode_meta
    from mimic.policies.mop_tracking.pipeline import load_episode

    take = next(p for p in sorted((raw / "raw").iterdir()) if "scrub" in p.name)
    real = tmp_path / "real" / "kitchen_scrub_1"
    real.mkdir(parents=True)
    shutil.copy(take / "third_person.mp4", real / "gopro_a.mp4")
    shutil.copy(take / "first_person.mp4", real / "gopro_b.mp4")
    root = tmp_path / "ds"
    assert main(["import", "mop-videos", str(tmp_path / "real"), "--root", str(root), "--size", "48"]) == 0
    (m,) = read_episode_meta(root)
    assert m["has_ground_truth"] is False and m["task"] == "scrub"
    assert m["sync"]["third_person"]["file"] == "gopro_a.mp4"
    _, env, _, _ = load_episode(root, 0)
    assert np.isnan(env).all()
    (real / "gopro_c.mp4").write_bytes((real / "gopro_a.mp4").read_bytes())
    assert main(["import", "mop-videos", str(tmp_path / "real"), "--root", str(tmp_path / "ds2")]) == 2
    assert (
        "kitchen_scrub_1: 3 videos and no third_person/first_person names; use --views"
        in capsys.readouterr().err
    )
    from mimic.data.importers.mop_videos import take_views

    with pytest.raises(DatasetError, match="no video named 'gopro_x'"):
        take_views(real, ("gopro_x", "gopro_b"))
