"""What a ``lerobot-train`` checkpoint of a mimic policy records about its training: dataset, arm, calibration.

``lerobot-train`` writes the run's whole config next to the policy (``pretrained_model/train_config.json``:
``dataset.root``, ``dataset.repo_id``, ``dataset.episodes``), and the plug-in's policies record the
dataset root in ``config.json`` (``dataset_root``, from the dataset metadata ``lerobot-train`` hands
the policy). :func:`lerobot_provenance` turns both into the ``extra`` that mimic's own checkpoints
carry (``dataset``, ``arm``, ``calibrated``, ``train_episodes``, ``train_demonstrators``,
``withheld_demonstrator``), so ``mimic teleop pick-place --policy CK`` and ``mimic eval
correspondence`` take a LeRobot checkpoint as they take their own. This module imports no LeRobot
code: it reads JSON only.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from mimic.data.spec import read_episode_meta
from mimic.errors import CheckpointError

TRAIN_CONFIG = "train_config.json"  # lerobot-train's TrainPipelineConfig, saved with the policy


def _train_config(ckpt_dir: Path) -> dict[str, Any]:
    path = ckpt_dir / TRAIN_CONFIG
    if not path.is_file():
        return {}
    try:
        doc = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise CheckpointError(f"{path}: not a readable lerobot-train config ({e})") from e
    return doc if isinstance(doc, dict) else {}


def lerobot_provenance(ckpt_dir: str | Path, policy_config: dict[str, Any]) -> dict[str, Any]:
    """The ``extra`` of a mimic checkpoint, for a LeRobot-layout folder (see the module docstring)."""
    ckpt = Path(ckpt_dir)
    dataset_cfg = _train_config(ckpt).get("dataset") or {}
    root = dataset_cfg.get("root") or policy_config.get("dataset_root")
    arm = str(policy_config.get("arm", "right"))
    extra: dict[str, Any] = {"arm": arm, "layout": "lerobot", "calibrated": False}
    if not root:
        return extra
    extra["dataset"] = str(root)
    episodes = dataset_cfg.get("episodes")
    if episodes is not None:
        extra["train_episodes"] = [int(e) for e in episodes]
    extra |= _demonstrators(Path(root), arm, extra.get("train_episodes"))
    return extra


def _demonstrators(root: Path, arm: str, episodes: list[int] | None) -> dict[str, Any]:
    """Training / withheld demonstrators of ``arm`` from the dataset's episode metadata (vive-baxter)."""
    try:
        meta = read_episode_meta(root)
    except (OSError, ValueError):
        return {}  # the dataset is not here (moved): the path is still recorded
    by_episode = {
        int(m["episode_index"]): int(m["demonstrator"])
        for m in meta
        if "demonstrator" in m and m.get("arm", arm) == arm
    }
    if not by_episode:
        return {}
    used = set(by_episode) if episodes is None else set(episodes) & set(by_episode)
    train = sorted({by_episode[e] for e in used})
    left_out = sorted(set(by_episode.values()) - set(train))
    out: dict[str, Any] = {"train_demonstrators": train}
    if len(left_out) == 1:
        out["withheld_demonstrator"] = left_out[0]
    return out
