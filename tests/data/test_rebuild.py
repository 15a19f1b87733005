"""After stock ``lerobot-edit-dataset`` (delete, split, merge) a mimic dataset validates, replays, resumes.

The edits run through the stock CLI's own handlers (``lerobot.scripts.lerobot_edit_dataset``), in
process; each edit drops meta/mimic.json and meta/mimic_episodes.jsonl, which
``mimic dataset repair --source`` rebuilds from the episodes' content.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from lerobot.scripts.lerobot_edit_dataset import (
    DeleteEpisodesConfig,
    EditDatasetConfig,
    MergeConfig,
    SplitConfig,
    handle_delete_episodes,
    handle_merge,
    handle_split,
)

from mimic.cli import main
from mimic.data.rebuild import rebuild
from mimic.data.recorder import Recorder
from mimic.data.spec import MIMIC_EPISODES, MIMIC_META, read_episode_meta, read_spec
from mimic.data.validate import check_dataset
from mimic.errors import DatasetError
from mimic.sources.baxter_motion import BaxterMotionConfig, BaxterMotionSource


def _record(root: Path, episodes: int, seed: int, resume: bool = False) -> None:
    src = BaxterMotionSource(BaxterMotionConfig(episode_s=0.5, max_speed_rad_s=1.0))
    try:
        with Recorder(root, src.spec(), resume=resume) as rec:
            for i in range(rec.num_episodes, rec.num_episodes + episodes):
                for frame in src.episode(i, np.random.default_rng([seed, i])):
                    rec.add_frame(frame)
                rec.save_episode(src.episode_meta())
    finally:
        src.close()


@pytest.fixture(scope="module")
def original(tmp_path_factory):
    root = tmp_path_factory.mktemp("edit") / "motion"
    _record(root, 3, seed=0)
    return root


def _seeds(root: Path) -> list[int]:
    return [m["seed"] for m in sorted(read_episode_meta(root), key=lambda m: m["episode_index"])]


def _whole(root: Path, source_seeds: list[int], capsys) -> None:
    """Validates, replays its last episode from the rebuilt initial state, resumes with one more."""
    assert check_dataset(root).problems == []
    assert _seeds(root) == source_seeds
    n = len(source_seeds)
    assert main(["replay", str(root), "--episode", str(n - 1), "--mode", "dynamic"]) == 0
    assert "within thresholds" in capsys.readouterr().out
    _record(root, 1, seed=9, resume=True)
    assert check_dataset(root).problems == [] and len(read_episode_meta(root)) == n + 1


def test_delete_episodes_then_repair_restores_mimic_metadata(original, tmp_path, capsys):
    out = tmp_path / "deleted"
    handle_delete_episodes(
        EditDatasetConfig(
            DeleteEpisodesConfig(episode_indices=[1]),
            repo_id="local/motion",
            root=str(original),
            new_root=str(out),
        )
    )
    assert not (out / MIMIC_META).exists()  # what stock lerobot does
    assert main(["replay", str(out), "--episode", "0"]) == 2
    assert "dataset repair" in capsys.readouterr().err
    assert main(["dataset", "repair", str(out), "--source", str(original)]) == 0
    assert "metadata of 2 episode(s)" in capsys.readouterr().out
    seeds = _seeds(original)
    _whole(out, [seeds[0], seeds[2]], capsys)


def test_split_then_each_part_is_rebuilt(original, tmp_path, capsys):
    base = tmp_path / "split"
    handle_split(
        EditDatasetConfig(
            SplitConfig(splits={"train": [0, 2], "val": [1]}),
            repo_id="local/motion",
            root=str(original),
            new_root=str(base),
        )
    )
    seeds = _seeds(original)
    for part, expected in (("train", [seeds[0], seeds[2]]), ("val", [seeds[1]])):
        report = rebuild(base / part, [original])
        assert [o[1] for o in report.origin.values()] == ([0, 2] if part == "train" else [1])
        _whole(base / part, expected, capsys)


def test_merge_of_two_recordings_is_rebuilt_from_both(original, tmp_path, capsys):
    other = tmp_path / "other"
    _record(other, 2, seed=5)
    merged = tmp_path / "merged"
    handle_merge(
        EditDatasetConfig(
            MergeConfig(repo_ids=["local/a", "local/b"], roots=[str(original), str(other)]),
            new_repo_id="local/merged",
            new_root=str(merged),
        )
    )
    assert main(["dataset", "repair", str(merged), "--source", str(original), "--source", str(other)]) == 0
    _whole(merged, _seeds(original) + _seeds(other), capsys)


def test_an_in_place_edit_is_rebuilt_from_lerobots_backup(original, tmp_path, capsys):
    root = tmp_path / "inplace"
    shutil.copytree(original, root)
    handle_delete_episodes(
        EditDatasetConfig(
            DeleteEpisodesConfig(episode_indices=[0]),
            repo_id="local/inplace",
            root=str(root),
            new_repo_id="local/inplace",
            new_root=str(root),
        )
    )
    assert (tmp_path / "inplace_old" / MIMIC_META).is_file() and not (root / MIMIC_META).exists()
    assert main(["dataset", "repair", str(root)]) == 0  # no --source: DIR_old
    assert read_spec(root) == read_spec(original)
    assert _seeds(root) == _seeds(original)[1:]


def test_rebuild_refuses_foreign_episodes_and_missing_sources(original, tmp_path):
    other = tmp_path / "other"
    _record(other, 1, seed=7)
    with pytest.raises(DatasetError, match=r"episode\(s\) \[0\] match no episode of"):
        rebuild(other, [original])
    with pytest.raises(DatasetError, match="no source was given"):
        rebuild(tmp_path / "nowhere", [])
    lines = (other / MIMIC_EPISODES).read_text()
    assert json.loads(lines.splitlines()[0])["episode_index"] == 0  # untouched by the failed rebuild
