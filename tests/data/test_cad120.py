"""CAD-120 parsing (exact file formats), error messages with file:line, and the import command."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mimic.cli import main
from mimic.data.importers import cad120
from mimic.errors import DatasetError


@pytest.fixture
def fixture_dir(tmp_path: Path) -> Path:
    return cad120.write_fixture(tmp_path / "cad", np.random.default_rng(0), videos=2, segments=4)


def _folder(root: Path) -> Path:
    return root / "Subject1_annotations" / "arranging_objects"


def test_skeleton_lines_have_171_values_and_positions_in_metres(fixture_dir: Path) -> None:
    path = _folder(fixture_dir) / "0510100000.txt"
    first = path.read_text().splitlines()[0]
    assert len(cad120._fields(first)) == 171 and path.read_text().splitlines()[-1] == "END"
    frames, pos = cad120.parse_skeleton(path)
    vals = np.array(cad120._fields(first), float)
    assert frames[0] == 1 and pos.shape[1:] == (15, 3)
    np.testing.assert_allclose(pos[0, 0], vals[11:14] / 1000)  # joint 1: after 9 ORI + ORI_CONF
    np.testing.assert_allclose(pos[0, 12], vals[1 + 154 + 4 : 1 + 154 + 7] / 1000)  # joint 13 (right hand)


def test_collect_skips_null_and_ends_each_track_at_its_goal(fixture_dir: Path) -> None:
    segs = cad120.collect(fixture_dir)
    assert len(segs) == 2 * 3  # 4 segments per video, the last one null
    assert all(s["segment"].sub_activity != "null" for s in segs)
    for s in segs:
        np.testing.assert_allclose(s["track"][-1], s["goals"][s["goal"]])
        assert len(s["goals"]) == 4 and len(s["classes"]) == 4
    assert cad120.split(segs, 0).count(1) >= 1


@pytest.mark.parametrize(
    ("file", "edit", "message"),
    [
        (
            "0510100000.txt",
            lambda t: t.replace(",", "", 1),
            r"0510100000\.txt:1: expected 171 comma-separated values, got 170",
        ),
        ("0510100000.txt", lambda t: t.replace("END\n", ""), r"the last line must be END"),
        (
            "labeling.txt",
            lambda t: t.replace("reachable", "x").replace(",1,", ",one,", 1),
            r"labeling\.txt:1: expected video_id",
        ),
        (
            "labeling.txt",
            lambda t: t.replace(t.split(",")[3], "juggling", 1),
            r"labeling\.txt:1: unknown sub-activity 'juggling'",
        ),
        (
            "activityLabel.txt",
            lambda t: t.replace("1:bowl", "bowl"),
            r"activityLabel\.txt:1: object entry 'bowl' is not id:type",
        ),
    ],
)
def test_malformed_lines_are_rejected_with_file_and_line(
    fixture_dir: Path, file: str, edit, message: str
) -> None:
    path = _folder(fixture_dir) / file
    path.write_text(edit(path.read_text()))
    with pytest.raises(DatasetError, match=message):
        cad120.collect(fixture_dir)


def test_object_files_parse_frame_id_and_box(fixture_dir: Path) -> None:
    rows = cad120.parse_objects(_folder(fixture_dir) / "0510100000_obj1.txt")
    assert (
        rows.shape[1] == 6 and rows[0, :2].tolist() == [1.0, 1.0] and rows[0, 3:].tolist() == [120, 180, 200]
    )


def test_import_writes_a_goal_dataset(tmp_path: Path) -> None:
    src = cad120.write_fixture(tmp_path / "cad", np.random.default_rng(1), videos=1, segments=3)
    out = tmp_path / "ds"
    assert main(["import", "cad120", str(src), "--out", str(out)]) == 0
    from mimic.policies.goal_ioc.data import read_episodes

    episodes, fps = read_episodes(out)
    assert fps == 30 and len(episodes) == 2
    for e in episodes:
        assert e["goals"].shape == (3, 3) and len(e["classes"]) == 3
        np.testing.assert_allclose(e["eef_pos"][-1], e["goals"][e["goal"]], atol=1e-6)
