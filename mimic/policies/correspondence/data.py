"""Arrays of a ``vive-baxter`` dataset for the correspondence models, and the demonstrator splits.

``load_correspondence(root)`` reads the LeRobot dataset once (through ``lerobot``) into numpy:
``X`` = ``observation.state`` (n, 14), ``Y`` = ``action`` (n, 7), ``eef`` (n, 7), the demonstrator
id, the arm (the episode task) and the episode index of every frame. Splits are by demonstrator
(thesis §2.4.3): one is withheld for the offline experiment, leave-one-demonstrator-out
cross-validation runs on the rest; :func:`loocv_folds` never puts a demonstrator on both sides.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mimic.errors import DatasetError, UnknownNameError

REQUIRED = ("observation.state", "action", "observation.eef", "demonstrator")


@dataclass(frozen=True)
class CorrespondenceData:
    """Per-frame arrays of one dataset (all arms)."""

    X: np.ndarray  # (n, 14) controllers relative to the headset (observation.state)
    Y: np.ndarray  # (n, 7) arm joint angles (rad)
    eef: np.ndarray  # (n, 7) FK hand pose of Y
    demonstrator: np.ndarray  # (n,) int
    arm: np.ndarray  # (n,) str, "right" / "left"
    episode: np.ndarray  # (n,) int
    root: Path

    def select(self, mask: np.ndarray) -> CorrespondenceData:
        return CorrespondenceData(
            self.X[mask],
            self.Y[mask],
            self.eef[mask],
            self.demonstrator[mask],
            self.arm[mask],
            self.episode[mask],
            self.root,
        )

    def for_arm(self, arm: str) -> CorrespondenceData:
        if arm not in set(self.arm.tolist()):
            raise UnknownNameError(f"arm in {self.root}", arm, sorted(set(self.arm.tolist())))
        return self.select(self.arm == arm)

    def demonstrators(self) -> list[int]:
        return sorted({int(d) for d in self.demonstrator})


def load_correspondence(root: str | Path) -> CorrespondenceData:
    """Read a ``vive-baxter`` dataset (LeRobot v3) into arrays; clear errors for anything else."""
    from mimic.data.io import _to_numpy, load_dataset

    root = Path(root)
    ds = load_dataset(root)
    cols = set(ds.hf_dataset.column_names)
    missing = [k for k in REQUIRED if k not in cols]
    if missing:
        raise DatasetError(f"{root}: not a vive-baxter dataset, features missing: {', '.join(missing)}")
    # straight from the Arrow table: 100x faster than numpy-formatted columns (which go row by row)
    table = ds.hf_dataset.data.table if hasattr(ds.hf_dataset.data, "table") else ds.hf_dataset.data
    feats = ds.meta.features

    def col(key: str) -> np.ndarray:
        ft = feats.get(key, {"dtype": "int64", "shape": [1]})
        return _to_numpy(table.column(key).combine_chunks(), ft)

    tasks = {int(i): str(t) for t, i in zip(ds.meta.tasks.index, ds.meta.tasks["task_index"], strict=True)}
    arm = np.array([tasks[int(i)] for i in col("task_index").reshape(-1)])
    return CorrespondenceData(
        X=col("observation.state").astype(np.float64),
        Y=col("action").astype(np.float64),
        eef=col("observation.eef").astype(np.float64),
        demonstrator=col("demonstrator").reshape(-1).astype(int),
        arm=arm,
        episode=col("episode_index").reshape(-1).astype(int),
        root=root,
    )


def withheld_demonstrator(demonstrators: list[int], seed: int) -> int:
    """The demonstrator withheld for the offline experiment ("randomly withheld", §2.4.3)."""
    if len(demonstrators) < 3:
        raise DatasetError(
            f"the protocol needs at least 3 demonstrators (1 withheld + 2 for LOOCV), got {demonstrators}"
        )
    return int(np.random.default_rng(seed).choice(demonstrators))


def loocv_folds(demonstrators: list[int], max_folds: int | None = None) -> Iterator[tuple[list[int], int]]:
    """Leave-one-demonstrator-out folds ``(train ids, test id)`` (at most ``max_folds``)."""
    ids = sorted(demonstrators)
    for k, test in enumerate(ids):
        if max_folds is not None and k >= max_folds:
            return
        yield [d for d in ids if d != test], test
