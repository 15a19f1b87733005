"""Two-view video takes for the TCN: loading from a mop-video dataset, splitting, triplet sampling.

A :class:`Take` holds the synchronised third-person and first-person frames of one episode, both
(T, S, S, 3) uint8 at the TCN's input size S. Triplets follow the thesis (§4.3.4): anchor = third-person
frame at t, positive = first-person frame at t, negative = first-person frame at t' with
``|t' − t| ≥ gap`` (one second of video).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from mimic.data.io import episode_frames, episode_video_frames, load_dataset
from mimic.data.spec import read_episode_meta
from mimic.errors import DatasetError

THIRD = "observation.images.third_person"
FIRST = "observation.images.first_person"


@dataclass(frozen=True)
class Take:
    """One synchronised take: third/first (T, S, S, 3) uint8; ``fps`` after striding.

    ``robot_first`` (T, S, S, 3), optional: the robot's first-person camera while method 1 executes
    this take, frame t at the human's frame t (a third view, :mod:`mimic.policies.tcn.robot_views`).
    ``robot_offsets`` (n, T, S, S, 3), optional: the same camera along n runs of method 1's path
    moved by a constant offset, frame t at the same instant (spatial negatives).
    """

    third: np.ndarray
    first: np.ndarray
    fps: float
    demonstrator: str
    task: str
    episode: int
    robot_first: np.ndarray | None = None
    robot_offsets: np.ndarray | None = None

    def positive_views(self, names: list[str]) -> list[np.ndarray]:
        """The take's frames of those non-anchor views ``names`` (of ``first_person``,
        ``robot_first_person``) it has; a take with none of them is an error."""
        frames = {"first_person": self.first, "robot_first_person": self.robot_first}
        have = [f for n in names if (f := frames.get(n)) is not None]
        if not have:
            raise DatasetError(
                f"episode {self.episode} ({self.demonstrator}, {self.task}) has no {names} frames"
            )
        return have


def resize_frames(frames: np.ndarray, size: int) -> np.ndarray:
    """(T, H, W, 3) uint8 → (T, size, size, 3) uint8 (area interpolation)."""
    if frames.shape[1:3] == (size, size):
        return np.ascontiguousarray(frames)
    return np.stack([cv2.resize(f, (size, size), interpolation=cv2.INTER_AREA) for f in frames])


def to_tensor(frames: np.ndarray):  # -> torch.Tensor
    """(B, S, S, 3) uint8 → (B, 3, S, S) float32 in [0, 1]."""
    import torch

    return torch.from_numpy(np.ascontiguousarray(frames)).permute(0, 3, 1, 2).float().div_(255.0)


def _demonstrator(meta: dict, k: int) -> str:
    for key in ("demonstrator", "demonstrator_id", "person"):
        if key in meta:
            return str(meta[key])
    return f"episode-{k}"  # no demonstrator recorded: every take is its own demonstrator


def load_takes(root, size: int, stride: int = 1, task: str | None = None) -> list[Take]:
    """Every episode of the mop-video dataset at ``root`` (optionally only ``task``) as :class:`Take`."""

    ds = load_dataset(root)
    missing = [k for k in (THIRD, FIRST) if k not in ds.meta.video_keys]
    if missing:
        raise DatasetError(f"{root}: the TCN needs video features {THIRD} and {FIRST}; missing {missing}")
    metas = {int(m.get("episode_index", i)): m for i, m in enumerate(read_episode_meta(root))}
    tasks = ds.meta.tasks
    takes = []
    for k in range(int(ds.meta.total_episodes)):
        cols = episode_frames(ds, k)
        task_index = int(np.asarray(cols["task_index"]).reshape(-1)[0])
        name = str(tasks.index[task_index]) if hasattr(tasks, "index") else str(task_index)
        if task is not None and name != task:
            continue
        third = resize_frames(episode_video_frames(ds, k, THIRD)[::stride], size)
        first = resize_frames(episode_video_frames(ds, k, FIRST)[::stride], size)
        n = min(len(third), len(first))
        takes.append(
            Take(third[:n], first[:n], ds.meta.fps / stride, _demonstrator(metas.get(k, {}), k), name, k)
        )
    if not takes:
        known = ", ".join(str(t) for t in getattr(tasks, "index", []))
        raise DatasetError(f"{root}: no episode with task {task!r} (tasks: {known})")
    return takes


def split_by_demonstrator(takes: list[Take], val_fraction: float, seed: int) -> tuple[list[Take], list[Take]]:
    """Hold out whole demonstrators (at least one) for validation; returns (train, val)."""
    people = sorted({t.demonstrator for t in takes})
    if len(people) < 2:
        raise DatasetError(f"need takes of at least 2 demonstrators to hold one out, got {people}")
    rng = np.random.default_rng(seed)
    n_val = min(len(people) - 1, max(1, round(val_fraction * len(people))))
    val = set(rng.permutation(people)[:n_val].tolist())
    return [t for t in takes if t.demonstrator not in val], [t for t in takes if t.demonstrator in val]


class TripletSampler:
    """Draws (anchor, positive, negative) frame batches from takes (uniform over frames).

    The anchor is a third-person frame at t; one of the take's ``views`` (default: the human's
    first-person camera) is drawn per triplet, and the positive (at t) and the negative (≥ gap away)
    both come from it, as in the multi-view TCN (Sermanet et al. 2018, §3.1). With ``spatial`` > 0, a
    triplet whose positive is the robot view of a take with ``robot_offsets`` takes, with that
    probability, its negative from an offset run at the *same* instant: the mop elsewhere, the time
    the same, so only where the mop is tells positive from negative.
    """

    def __init__(
        self, takes: list[Take], gap_s: float, seed: int, views: list[str] | None = None, spatial: float = 0.0
    ) -> None:
        self.takes = [t for t in takes if len(t.third) > 2 * max(1, round(gap_s * t.fps))]
        if not self.takes:
            raise DatasetError(f"every take is shorter than twice the negative gap of {gap_s} s")
        self.views = [t.positive_views(views or ["first_person"]) for t in self.takes]
        self.gaps = [max(1, round(gap_s * t.fps)) for t in self.takes]
        lengths = np.array([len(t.third) for t in self.takes], float)
        self.p = lengths / lengths.sum()
        self.rng = np.random.default_rng(seed)
        self.spatial = float(spatial)

    def sample(self, batch: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Three (batch, S, S, 3) uint8 arrays."""
        a, p, n = [], [], []
        for j in self.rng.choice(len(self.takes), size=batch, p=self.p):
            take, gap = self.takes[j], self.gaps[j]
            T = len(take.third)
            t = int(self.rng.integers(T))
            far = np.concatenate([np.arange(0, max(0, t - gap + 1)), np.arange(min(T, t + gap), T)])
            t_neg = int(self.rng.choice(far))
            views = self.views[j]
            view = views[int(self.rng.integers(len(views)))] if len(views) > 1 else views[0]
            a.append(take.third[t])
            p.append(view[t])
            neg = self._spatial(take, t) if view is take.robot_first and self.spatial > 0 else None
            n.append(view[t_neg] if neg is None else neg)
        return np.stack(a), np.stack(p), np.stack(n)

    def _spatial(self, take: Take, t: int) -> np.ndarray | None:
        """An offset run's robot frame at ``t`` with probability ``spatial`` (None: a time negative)."""
        offs = take.robot_offsets
        if offs is None or len(offs) == 0 or self.rng.random() >= self.spatial:
            return None
        return offs[int(self.rng.integers(len(offs))), min(t, offs.shape[1] - 1)]
