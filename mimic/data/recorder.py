"""The recorder: create or resume a LeRobot dataset, add frames, save episodes, always finalize.

LeRobot keeps its parquet writers open until ``finalize()``, so a killed process leaves files
without footers. The recorder therefore *checkpoints every episode*: after ``save_episode`` it
finalizes the dataset (closing every writer, so everything on disk is complete) and reopens it with
``LeRobotDataset.resume`` for the next episode (which starts new data/meta files). A crash can then
only lose the episode in progress. ``meta/mimic.json`` holds the :class:`DatasetSpec`;
``meta/mimic_episodes.jsonl`` gets one fsync'ed line per saved episode.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from mimic.data.spec import MIMIC_EPISODES, MIMIC_META, DatasetSpec, read_spec
from mimic.errors import DatasetError


def _atomic_write_text(path: Path, text: str) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(text)
    with open(tmp, "rb+") as f:
        os.fsync(f.fileno())
    os.replace(tmp, path)


class Recorder:
    """Writes episodes of one :class:`DatasetSpec` into a LeRobot dataset at ``root``.

    Use as a context manager: on leaving (normally, on an exception or on Ctrl-C) the episode in
    progress is discarded and the dataset finalized, so every saved episode stays loadable.
    """

    def __init__(
        self,
        root: str | Path,
        spec: DatasetSpec,
        *,
        resume: bool = False,
        repo_id: str | None = None,
        streaming_encoding: bool = True,
        vcodec: str = "h264",
    ) -> None:
        self.root = Path(root)
        self.spec = spec
        self.repo_id = repo_id or f"local/{self.root.name}"
        self._writer_kwargs: dict[str, Any] = {"streaming_encoding": streaming_encoding}
        self._vcodec = vcodec
        self._ds: Any = None  # the open LeRobotDataset (write mode) or None between episodes
        self._pending = 0  # frames added to the episode in progress
        if resume:
            self._check_resume()
        elif self.root.exists() and any(self.root.iterdir()):
            raise DatasetError(f"{self.root} already exists and is not empty; use --resume to append to it")
        else:
            self._create()

    # -- lifecycle -------------------------------------------------------------------------

    def _encoder(self) -> Any:
        from lerobot.configs.video import RGBEncoderConfig

        return RGBEncoderConfig(vcodec=self._vcodec) if self.spec.camera_keys() else None

    def _create(self) -> None:
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        self._ds = LeRobotDataset.create(
            self.repo_id,
            fps=self.spec.fps,
            features=self.spec.features,
            root=self.root,
            robot_type=self.spec.robot,
            use_videos=True,
            rgb_encoder=self._encoder(),
            metadata_buffer_size=1,
            **self._writer_kwargs,
        )
        _atomic_write_text(self.root / MIMIC_META, json.dumps(self.spec.to_json(), indent=2))

    def _check_resume(self) -> None:
        if not (self.root / "meta" / "info.json").is_file():
            raise DatasetError(f"cannot resume {self.root}: meta/info.json is missing (not a LeRobot dataset)")
        stored = read_spec(self.root)
        if stored is None:
            raise DatasetError(f"cannot resume {self.root}: {MIMIC_META} is missing (not written by mimic)")
        diffs = stored.differences(self.spec)
        if diffs:
            raise DatasetError(f"cannot resume {self.root}: it does not match this recording:\n  - " + "\n  - ".join(diffs))

    def _open(self) -> Any:
        if self._ds is None:
            from lerobot.datasets.lerobot_dataset import LeRobotDataset

            self._ds = LeRobotDataset.resume(
                self.repo_id, root=self.root, rgb_encoder=self._encoder(), **self._writer_kwargs
            )
        return self._ds

    @property
    def num_episodes(self) -> int:
        """Episodes saved so far (including those of a resumed dataset)."""
        from lerobot.datasets.dataset_metadata import LeRobotDatasetMetadata

        if self._ds is not None:
            return int(self._ds.meta.total_episodes)
        return int(LeRobotDatasetMetadata(self.repo_id, root=self.root).total_episodes)

    # -- recording -------------------------------------------------------------------------

    def add_frame(self, frame: dict[str, Any]) -> None:
        """Add one frame: every feature of the spec plus ``"task"`` (str)."""
        self._open().add_frame(frame)
        self._pending += 1

    def save_episode(self, episode_meta: dict[str, Any] | None = None) -> int:
        """Save the episode in progress, checkpoint the dataset, return the episode index."""
        if self._pending == 0:
            raise DatasetError(f"{self.root}: save_episode called with no frames added")
        ds = self._open()
        index = int(ds.meta.total_episodes)
        ds.save_episode()
        ds.finalize()
        self._ds, self._pending = None, 0
        line = json.dumps({"episode_index": index, **_jsonable(episode_meta or {})})
        with open(self.root / MIMIC_EPISODES, "a") as f:
            f.write(line + "\n")
            f.flush()
            os.fsync(f.fileno())
        return index

    def discard_episode(self) -> None:
        """Drop the frames of the episode in progress."""
        if self._ds is not None and self._pending:
            self._ds.clear_episode_buffer()
        self._pending = 0

    def finalize(self) -> None:
        """Discard the episode in progress and close every writer (idempotent)."""
        self.discard_episode()
        if self._ds is not None:
            self._ds.finalize()
            self._ds = None

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.finalize()


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    return value
