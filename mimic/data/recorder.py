"""The recorder: create or resume a LeRobot dataset, add frames, save episodes, always finalize.

LeRobot keeps its parquet writers open until ``finalize()``, so a killed process leaves files
without footers. The recorder therefore *checkpoints every episode*:

1. the episode's line is appended to ``meta/mimic_episodes.jsonl`` and fsync'ed (an intent: a line
   whose episode never completed is recognisably stale, its index is not below ``total_episodes``);
2. ``LeRobotDataset.save_episode`` writes the episode's own data parquet, video files and
   episodes-meta parquet (every episode gets new files because the writer is reopened per episode);
3. ``finalize()`` closes every writer, so all files on disk are complete;
4. ``meta/mimic_checkpoint.json`` is replaced atomically with copies of ``info.json``,
   ``stats.json`` and the task list: the last state known to be consistent.

A crash (``kill -9``) can only lose the episode in progress; what it leaves behind (footer-less
parquet, an orphan video, staging folders, totals ahead of the files, a torn line) is exactly
what :mod:`mimic.data.repair` moves aside. Ctrl-C during steps 1-4 is deferred until they finish.
One recorder per dataset: the recorder holds :class:`~mimic.data.lock.DatasetLock`.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from mimic.data.checkpoint import atomic_write_text, write_checkpoint
from mimic.data.io import quiet_ffmpeg, quiet_progress, repo_id_for
from mimic.data.lock import LOCK_NAME, DatasetLock
from mimic.data.repair import plan_repair
from mimic.data.scratch import new_scratch_dir
from mimic.data.spec import MIMIC_EPISODES, MIMIC_META, DatasetSpec, read_spec
from mimic.errors import DatasetError

CRASH_ENV = "MIMIC_TEST_CRASH_AT"  # tests only: "<point>:<episode>" SIGKILLs the recorder there
_CREATE_TMP = ".mimic-create"


def _crash_point(point: str, episode: int) -> None:
    """Test hook: ``MIMIC_TEST_CRASH_AT=after-save:2`` kills the process there (as kill -9 would)."""
    if os.environ.get(CRASH_ENV) == f"{point}:{episode}":
        os.kill(os.getpid(), signal.SIGKILL)


@contextlib.contextmanager
def _sigint_deferred() -> Iterator[list[int]]:
    """Hold back Ctrl-C inside the block; the caller re-raises it afterwards if one came."""
    received: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield received
        return
    previous = signal.signal(signal.SIGINT, lambda signum, frame: received.append(signum))
    try:
        yield received
    finally:
        signal.signal(signal.SIGINT, previous)


class _LastEpisodes:
    """Stands in for ``LeRobotDatasetMetadata.episodes`` in a writer: the last row only.

    A writer reads ``episodes[-1]`` (where the previous episode's files and frames end) and
    ``len(episodes)``, nothing else; loading every episodes-meta file instead (what
    ``LeRobotDataset.resume`` does) costs O(episodes) per checkpoint.
    """

    def __init__(self, last: dict[str, Any]) -> None:
        self._last, self._n = last, int(last["episode_index"]) + 1

    def __len__(self) -> int:
        return self._n

    def __getitem__(self, index: int) -> dict[str, Any]:
        if index in (-1, self._n - 1):
            return self._last
        raise IndexError(f"the recorder's writer metadata holds only episode {self._n - 1}, not {index}")


def _load_last_episode(root: Path) -> _LastEpisodes:
    import pyarrow.parquet as pq

    files = sorted((Path(root) / "meta/episodes").glob("*/*.parquet"))
    if not files:
        raise FileNotFoundError(f"{root}/meta/episodes has no parquet file")
    columns = [c for c in pq.read_schema(files[-1]).names if not c.startswith("stats/")]
    rows = pq.read_table(files[-1], columns=columns).to_pylist()
    return _LastEpisodes(max(rows, key=lambda r: r["episode_index"]))


@contextlib.contextmanager
def _last_episode_only() -> Iterator[None]:
    """While reopening a writer, lerobot loads only the last episodes-meta row (see _LastEpisodes)."""
    import lerobot.datasets.dataset_metadata as dm

    original = dm.load_episodes
    dm.load_episodes = _load_last_episode
    try:
        yield
    finally:
        dm.load_episodes = original


def _embed_images_batched(dataset: Any) -> Any:
    """LeRobot's ``embed_images``, but batched, and a no-op when no feature is an image.

    LeRobot (0.6.1) maps ``embed_table_storage`` over the episode row by row even when there are no
    image columns (videos are not embedded): 1.4-3.5 ms per frame, 12-40 s at the end of a
    5-minute 40 Hz episode. ``embed_table_storage`` works on whole Arrow tables, so a batched map
    gives the same table.
    """
    import datasets
    from datasets.table import embed_table_storage

    if not any(isinstance(f, datasets.Image) for f in dataset.features.values()):
        return dataset
    fmt = dataset.format
    dataset = dataset.with_format("arrow").map(embed_table_storage, batched=True)
    return dataset.with_format(**fmt)


@contextlib.contextmanager
def _fast_embed_images() -> Iterator[None]:
    """While saving an episode, lerobot's writer embeds images with :func:`_embed_images_batched`."""
    import lerobot.datasets.dataset_writer as dw

    original = dw.embed_images
    dw.embed_images = _embed_images_batched
    try:
        yield
    finally:
        dw.embed_images = original


VIDEO_STATS_FRAMES = (
    100  # frames per episode and camera the video stats use at least (lerobot's minimum sample)
)
VIDEO_STATS_PIXELS = 4096  # pixels per kept frame at most (every k-th in raster order)


class _SampledFrameStats:
    """Per-camera video stats from evenly strided frames of the episode, not from every frame.

    LeRobot's streaming encoder threads update a ``RunningQuantileStats`` (means, extremes and
    5,000-bin histograms per channel) with every frame; that costs several times the h264 encoding
    itself and is most of ``save_episode``, which waits for the threads to drain. LeRobot's own
    non-streaming path computes video stats from a sample of frames
    (``compute_stats.sample_indices``, 100 frames for episodes up to ~500). This tracker keeps
    frames ``0, s, 2s, ...`` (``s`` doubling whenever more than ``2 * VIDEO_STATS_FRAMES`` are
    kept, so between 100 and 200 frames), of each at most ``VIDEO_STATS_PIXELS`` pixels (every
    k-th in raster order), and computes the same statistics over them at the end; ``count`` is
    that of every pixel of every frame, so episodes weigh in ``aggregate_stats`` as before.
    """

    def __init__(self, real: type, *args: Any, **kwargs: Any) -> None:
        self._real, self._args, self._kwargs = real, args, kwargs
        self._kept: list[np.ndarray] = []
        self._stride, self._seen, self._rows = 1, 0, 0

    def update(self, batch: np.ndarray) -> None:
        if self._seen % self._stride == 0:
            self._rows = len(batch)
            self._kept.append(np.array(batch[:: max(1, len(batch) // VIDEO_STATS_PIXELS)], copy=True))
            if len(self._kept) > 2 * VIDEO_STATS_FRAMES:
                self._kept, self._stride = self._kept[::2], self._stride * 2
        self._seen += 1

    def get_statistics(self) -> dict[str, np.ndarray]:
        stats = self._real(*self._args, **self._kwargs)
        stats.update(np.concatenate(self._kept))
        out = stats.get_statistics()
        out["count"] = np.array([self._seen * self._rows])
        return out


def _use_sampled_video_stats() -> None:
    """Give LeRobot's streaming encoder threads (only those) :class:`_SampledFrameStats` (idempotent).

    The thread imports ``RunningQuantileStats`` from ``compute_stats`` when it starts, so the
    module attribute becomes a factory that hands other callers the real class as before.
    """
    import lerobot.datasets.compute_stats as cs
    from lerobot.datasets.video_utils import _CameraEncoderThread

    if getattr(cs.RunningQuantileStats, "_mimic_sampled", False):
        return
    real = cs.RunningQuantileStats

    def tracker(*args: Any, **kwargs: Any) -> Any:
        if isinstance(threading.current_thread(), _CameraEncoderThread):
            return _SampledFrameStats(real, *args, **kwargs)
        return real(*args, **kwargs)

    tracker._mimic_sampled = True  # type: ignore[attr-defined]
    cs.RunningQuantileStats = tracker


def _encode_outside_the_dataset(encoder: Any, scratch: Path) -> None:
    """Make LeRobot's streaming encoder write its episode videos under ``scratch``.

    LeRobot (0.6.1) puts each episode's ``tmp*`` encoder folder into the dataset root, so a kill
    during frames left a folder that made the dataset fail validation until repair. Outside the
    dataset a kill leaves the dataset as it was after the last saved episode; ``save_episode``
    moves the finished MP4 into ``videos/`` as before.
    """
    start_episode = encoder.start_episode

    def start_in_scratch(*args: Any, temp_dir: Path | None = None, **kwargs: Any) -> Any:
        return start_episode(*args, temp_dir=scratch, **kwargs)

    encoder.start_episode = start_in_scratch


def encoder_config(vcodec: str = "h264", preset: str | None = "ultrafast") -> Any:
    """The recorder's ``RGBEncoderConfig``: ``vcodec`` with ``preset`` (libx264's fastest by default).

    At 128x128 libx264's ``ultrafast`` preset costs about half the CPU of its default (``medium``)
    per frame, at the price of larger files (CRF and GOP stay LeRobot's defaults: same quality,
    same random access); ``preset=None`` keeps the codec's default.
    """
    from lerobot.configs.video import RGBEncoderConfig

    return RGBEncoderConfig(vcodec=vcodec, preset=preset) if preset else RGBEncoderConfig(vcodec=vcodec)


class Recorder:
    """Writes episodes of one :class:`DatasetSpec` into a LeRobot dataset at ``root``.

    Use as a context manager: on leaving (normally, on an exception or on Ctrl-C) the episode in
    progress is discarded, the dataset finalized and the lock released, so every saved episode
    stays loadable. ``resume=True`` appends to an existing dataset whose fps, features and robot
    match ``spec`` (a missing or empty folder is created); a dataset left inconsistent by a crash
    must be repaired first (``mimic dataset repair``).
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
        video_preset: str | None = "ultrafast",
        encoder_queue_frames: int = 1024,
        allow_nonfinite: bool = False,
    ) -> None:
        self.root = Path(root)
        self.spec = spec
        self.repo_id = repo_id or repo_id_for(self.root)
        self._writer_kwargs: dict[str, Any] = {
            "streaming_encoding": streaming_encoding,
            "encoder_queue_maxsize": encoder_queue_frames,  # lerobot drops frames when it is full
        }
        self._vcodec, self._preset = vcodec, video_preset
        self._allow_nonfinite = allow_nonfinite
        self._ds: Any = None  # the open LeRobotDataset (write mode) or None between episodes
        self._pending = 0  # frames added to the episode in progress
        self._scratch_dir: Path | None = None  # where the streaming encoder writes (see _open)
        self._made_root = not self.root.exists()  # a failure before the first episode removes it
        self._created = False  # this recorder wrote the (empty) dataset's metadata
        self.lock = DatasetLock(self.root, purpose=f"recording {spec.kind}").acquire()
        try:
            if any(p.name not in (LOCK_NAME, _CREATE_TMP) for p in self.root.iterdir()):
                if not resume:
                    raise DatasetError(
                        f"{self.root} already exists and is not empty; use --resume to append to it"
                    )
                self._check_resume()
            else:
                self._create()
                self._created = True
        except BaseException:
            self.lock.release()
            raise
        self._episodes = int(json.loads((self.root / "meta/info.json").read_text())["total_episodes"])
        quiet_ffmpeg()
        if self.spec.camera_keys():
            _use_sampled_video_stats()

    # -- lifecycle -------------------------------------------------------------------------

    def _encoder(self) -> Any:
        return encoder_config(self._vcodec, self._preset) if self.spec.camera_keys() else None

    def _create(self) -> None:
        """Write the empty dataset's metadata (lerobot creates only missing folders, so via a temp one)."""
        from lerobot.datasets.dataset_metadata import LeRobotDatasetMetadata

        tmp = self.root / _CREATE_TMP
        if tmp.exists():
            shutil.rmtree(tmp)  # our own leftover of an interrupted create (empty metadata only)
        LeRobotDatasetMetadata.create(
            self.repo_id,
            fps=self.spec.fps,
            features=self.spec.features,
            robot_type=self.spec.robot,
            root=tmp,
            use_videos=True,
        )
        atomic_write_text(tmp / MIMIC_META, json.dumps(jsonable(self.spec.to_json()), indent=2))
        os.replace(tmp / "meta", self.root / "meta")
        tmp.rmdir()
        write_checkpoint(self.root)

    def _check_resume(self) -> None:

        if not (self.root / "meta" / "info.json").is_file():
            raise DatasetError(
                f"cannot resume {self.root}: meta/info.json is missing (not a LeRobot dataset)"
            )
        stored = read_spec(self.root)
        if stored is None:
            raise DatasetError(f"cannot resume {self.root}: {MIMIC_META} is missing (not written by mimic)")
        diffs = stored.differences(self.spec)
        if diffs:
            raise DatasetError(
                f"cannot resume {self.root}: it does not match this recording:\n  - " + "\n  - ".join(diffs)
            )
        needed = plan_repair(self.root).actions
        if needed:
            raise DatasetError(
                f"cannot resume {self.root}: an earlier recording was interrupted and left:\n  - "
                + "\n  - ".join(a.reason_line() for a in needed)
                + f"\nrun `mimic dataset repair {self.root}` first"
            )

    def _open(self) -> Any:
        if self._ds is None:
            from lerobot.datasets.lerobot_dataset import LeRobotDataset

            with quiet_progress(), _last_episode_only():
                self._ds = LeRobotDataset.resume(
                    self.repo_id, root=self.root, rgb_encoder=self._encoder(), **self._writer_kwargs
                )
            encoder = getattr(self._ds.writer, "_streaming_encoder", None)
            if encoder is not None:
                _encode_outside_the_dataset(encoder, self._scratch())
        return self._ds

    def _scratch(self) -> Path:
        """This recorder's folder for the episode videos being encoded (outside the dataset)."""
        if self._scratch_dir is None:
            self._scratch_dir = new_scratch_dir()  # removes those of killed recordings first
        return self._scratch_dir

    @property
    def num_episodes(self) -> int:
        """Episodes saved so far (including those of a resumed dataset)."""
        return self._episodes

    # -- recording -------------------------------------------------------------------------

    def add_frame(self, frame: dict[str, Any]) -> None:
        """Add one frame: every feature of the spec plus ``"task"`` (str)."""
        if not self._allow_nonfinite:
            self._check_finite(frame)
        try:
            self._open().add_frame(frame)
        except ValueError as e:  # lerobot's validate_frame: missing/extra keys, shapes, dtypes
            raise DatasetError(f"{self.root}: episode {self._episodes}, frame {self._pending}: {e}") from e
        self._pending += 1

    def _check_finite(self, frame: dict[str, Any]) -> None:
        for key, ft in self.spec.features.items():
            if ft["dtype"] not in ("float32", "float64") or key not in frame:
                continue
            value = np.asarray(frame[key], dtype=np.float64).reshape(-1)
            bad = np.flatnonzero(~np.isfinite(value))
            if len(bad):
                names = self.spec.names(key) or [str(i) for i in range(len(value))]
                dims = ", ".join(f"{names[i]}={value[i]}" for i in bad[:5])
                raise DatasetError(
                    f"{self.root}: episode {self._episodes}, frame {self._pending}: "
                    f"{key!r} is not finite ({dims}); expected finite values"
                )

    def save_episode(self, episode_meta: dict[str, Any] | None = None) -> int:
        """Save the episode in progress, checkpoint the dataset, return the episode index."""
        if self._pending == 0:
            raise DatasetError(f"{self.root}: save_episode called with no frames added")
        ds, index = self._open(), self._episodes
        jsonl = self.root / MIMIC_EPISODES
        with _sigint_deferred() as interrupted:
            offset = jsonl.stat().st_size if jsonl.exists() else 0
            line = json.dumps({"episode_index": index, **jsonable(episode_meta or {})})
            with open(jsonl, "a") as f:
                f.write(line + "\n")
                f.flush()
                os.fsync(f.fileno())
            try:
                _crash_point("before-save", index)
                with quiet_progress(), _fast_embed_images():
                    ds.save_episode()
                _crash_point("after-save", index)
                ds.finalize()
            except BaseException:
                with open(jsonl, "r+") as f:  # the episode never completed: withdraw its line
                    f.truncate(offset)
                self._ds, self._pending = None, 0
                raise
            self._ds, self._pending = None, 0
            self._episodes = index + 1
            _crash_point("after-finalize", index)
            write_checkpoint(self.root)
        if interrupted:
            raise KeyboardInterrupt
        return index

    def discard_episode(self) -> None:
        """Drop the frames of the episode in progress."""
        if self._ds is not None and self._pending:
            self._ds.clear_episode_buffer()
        self._pending = 0

    def finalize(self) -> None:
        """Discard the episode in progress, close every writer, release the lock (idempotent)."""
        try:
            self.discard_episode()
            if self._ds is not None:
                self._ds.finalize()
                self._ds = None
        finally:
            self.lock.release()
            if self._scratch_dir is not None:
                shutil.rmtree(self._scratch_dir, ignore_errors=True)
                self._scratch_dir = None

    def remove_if_unused(self) -> bool:
        """Remove the dataset this recorder created if no episode was saved into it (a recording that
        failed before its first episode leaves no stub dataset behind); True if it did."""
        if not self._created or self._episodes or self.lock.held:
            return False
        if self._made_root:
            shutil.rmtree(self.root, ignore_errors=True)
        else:  # the folder was there, empty (new datasets only go into empty folders): empty it again
            for child in list(self.root.iterdir()):
                if child.is_dir() and not child.is_symlink():
                    shutil.rmtree(child, ignore_errors=True)
                else:
                    child.unlink(missing_ok=True)
        return True

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, *exc: object) -> None:
        self.finalize()
        if exc_type is not None:
            self.remove_if_unused()


def jsonable(value: Any) -> Any:
    """numpy arrays and scalars inside dicts and lists as plain JSON values (keys as strings)."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    return value
