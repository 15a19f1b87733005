"""``mimic bench --long``: hour-long recordings through :class:`mimic.data.recorder.Recorder`.

Recordings of teleoperation-like data at 40 Hz (issue 6 §6):

* one hour state-only (144,000 frames) in 5-minute episodes, as an operator records a session;
* ten minutes with two 128x128 cameras (24,000 frames, 5-minute episodes, streaming h264);
* (``quick`` only) a recording as *one* episode: LeRobot buffers an episode in memory until
  ``save_episode``; at one hour this costs another ~10 min here (see :func:`embed_rows`).

Every ``add_frame`` call is timed; the figure of merit is the median cost over the last 5 % of
frames against the median over the first 5 % of the same run (target: within 20 %). Peak RSS comes
from a thread sampling ``psutil`` every 50 ms; the RSS growth over the second half of a recording
shows whether memory is bounded. Throughput (frames/s including ``save_episode`` checkpoints) is
compared with the 40 Hz real-time rate a live recorder must sustain. The frame data is generated
before timing starts (smooth random joint motions, a textured scene panning under the cameras), so
only the recorder is measured. Unpaced camera runs feed frames faster than the video encoder
threads can encode them, so their ``add_frame`` cost is the back-pressure of LeRobot's bounded
encoder queue (30 frames per camera); the paced run feeds at 40 Hz wall-clock as a live rig does.
``quick=True`` runs 90 s / 30 s equivalents for the tests.
"""

from __future__ import annotations

import tempfile
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mimic.bench import BenchRow
from mimic.data.recorder import Recorder
from mimic.data.spec import DatasetSpec, image, pose_names, vector

SUITE = "long"
FPS = 40
WINDOW = 0.05  # fraction of frames in the start and end windows
DRIFT_TARGET = 1.2  # end/start add_frame cost
STATE_DIM, ACTION_DIM = 14, 7  # two 7-D controller poses → one 7-joint arm, as vive-baxter
CAM = (128, 128)


@dataclass(frozen=True)
class Scenario:
    """One recording: its length, the episode length and the number of cameras."""

    name: str  # shown in the bench table
    seconds: float  # recording length at FPS
    episode_s: float  # episode length (the last episode may be shorter)
    cameras: int  # 0 (state only) or 2 (128x128 each)
    paced: bool = False  # feed frames at 40 Hz wall-clock, as a live rig does (else as fast as possible)

    @property
    def frames(self) -> int:
        return round(self.seconds * FPS)

    def episode_lengths(self) -> list[int]:
        per = round(self.episode_s * FPS)
        full, rest = divmod(self.frames, per)
        return [per] * full + ([rest] if rest else [])


FULL = (
    Scenario("state 1 h, 5-min episodes", 3600, 300, 0),
    Scenario("2 cams 128x128, 10 min, 5-min episodes", 600, 300, 2),
    Scenario("2 cams 128x128, 90 s at 40 Hz wall-clock", 90, 90, 2, paced=True),
)  # the 1-h single episode costs another ~10 min here (save_episode, see embed_rows); QUICK measures it
QUICK = (
    Scenario("state 90 s, 30-s episodes", 90, 30, 0),
    Scenario("state 90 s, one episode", 90, 90, 0),
    Scenario("2 cams 128x128, 30 s, 15-s episodes", 30, 15, 2),
)


class RssSampler(threading.Thread):
    """Samples this process's resident set size (bytes) every ``period_s`` until stopped."""

    def __init__(self, period_s: float = 0.05) -> None:
        super().__init__(daemon=True)
        import psutil

        self._proc, self._period, self._stop_evt = psutil.Process(), period_s, threading.Event()
        self.samples: list[tuple[float, int]] = []  # (perf_counter s, rss bytes)

    def run(self) -> None:
        while not self._stop_evt.is_set():
            self.samples.append((time.perf_counter(), self._proc.memory_info().rss))
            self._stop_evt.wait(self._period)

    def stop(self) -> list[tuple[float, int]]:
        self._stop_evt.set()
        self.join()
        return self.samples

    def rss_at(self, t: float) -> int:
        """RSS of the last sample taken at or before ``t`` (perf_counter seconds)."""
        before = [r for s, r in self.samples if s <= t]
        return before[-1] if before else self.samples[0][1]


def drift(cost_ns: np.ndarray, window: float = WINDOW) -> tuple[float, float]:
    """(median cost of the first, of the last ``window`` fraction of calls), in µs."""
    n = max(1, int(len(cost_ns) * window))
    return float(np.median(cost_ns[:n])) / 1e3, float(np.median(cost_ns[-n:])) / 1e3


def motion(n: int, dim: int, rng: np.random.Generator) -> np.ndarray:
    """(n, dim) float32 smooth random motion: low-pass filtered random accelerations, ±~1 rad."""
    acc = rng.normal(size=(n, dim))
    k = np.exp(-np.arange(0, 4 * FPS) / FPS)  # ~1 s smoothing kernel
    vel = np.stack([np.convolve(acc[:, j], k / k.sum(), mode="same") for j in range(dim)], axis=1)
    pos = np.cumsum(vel, axis=0) / FPS
    return (np.sin(pos) * 1.0).astype(np.float32)


def scene(rng: np.random.Generator) -> np.ndarray:
    """A (2H, 2W, 3) uint8 textured floor; each camera sees a window of it that pans over time."""
    h, w = CAM
    base = rng.integers(0, 255, size=(2 * h // 8, 2 * w // 8, 3), dtype=np.uint8)
    tex = np.kron(base, np.ones((8, 8, 1), np.uint8))
    yy, xx = np.mgrid[0 : 2 * h, 0 : 2 * w]
    return (0.6 * tex + 0.4 * (127 + 127 * np.sin(xx / 9.0 + yy / 13.0))[..., None]).astype(np.uint8)


def frames(sc: Scenario, length: int, episode: int, floor: np.ndarray) -> Iterator[dict[str, Any]]:
    rng = np.random.default_rng([7, episode])
    state, action = motion(length, STATE_DIM, rng), motion(length, ACTION_DIM, rng)
    h, w = CAM
    for i in range(length):
        f: dict[str, Any] = {"observation.state": state[i], "action": action[i], "task": "teleoperate"}
        for c in range(sc.cameras):
            y, x = (i * (1 + c)) % h, (i * (2 - c) // 2) % w
            f[f"observation.images.cam{c}"] = np.ascontiguousarray(floor[y : y + h, x : x + w])
        yield f


def spec_for(sc: Scenario) -> DatasetSpec:
    feats = {
        "observation.state": vector(pose_names("left.") + pose_names("right.")),
        "action": vector([f"right_{j}" for j in ("s0", "s1", "e0", "e1", "w0", "w1", "w2")]),
    }
    for c in range(sc.cameras):
        feats[f"observation.images.cam{c}"] = image(*CAM)
    return DatasetSpec("bench-long", FPS, feats, robot="baxter", meta={"bench": sc.name})


def record(sc: Scenario, root: Path, progress: bool = True) -> dict[str, Any]:
    """Record ``sc`` into ``root``; per-call add_frame costs (ns), save_episode times, RSS samples."""
    from tqdm import tqdm

    floor = scene(np.random.default_rng(0))
    cost = np.zeros(sc.frames, dtype=np.int64)
    saves: list[float] = []
    k, t_pace = 0, 0.0
    sampler = RssSampler()
    sampler.start()
    t0 = time.perf_counter()
    marks = {}  # fraction of frames → perf_counter time when reached
    with (
        Recorder(root, spec_for(sc)) as rec,
        tqdm(total=sc.frames, unit="frame", desc=sc.name, disable=not progress) as bar,
    ):
        for ep, length in enumerate(sc.episode_lengths()):
            for frame in frames(sc, length, ep, floor):
                if k == 0:
                    t_pace = time.perf_counter()
                while sc.paced and time.perf_counter() < t_pace + k / FPS:  # frame k is due at k / FPS
                    time.sleep(0.0005)
                t_ns = time.perf_counter_ns()
                rec.add_frame(frame)
                cost[k] = time.perf_counter_ns() - t_ns
                k += 1
                if k in (int(sc.frames * WINDOW), sc.frames // 2):
                    marks[k] = time.perf_counter()
                bar.update(1)
            t_s = time.perf_counter()
            rec.save_episode({"seed": ep})
            saves.append(time.perf_counter() - t_s)
    wall = time.perf_counter() - t0
    samples = sampler.stop()
    return {
        "cost_ns": cost,
        "saves": saves,
        "wall_s": wall,
        "rss": samples,
        "sampler": sampler,
        "marks": marks,
        "rss_before": samples[0][1],
        "episodes": len(saves),
    }


MIB = 1 / 2**20


def rows_for(sc: Scenario, r: dict[str, Any], written: int) -> list[BenchRow]:
    """The rows of one scenario's run ``r``: add_frame drift, memory, throughput and completeness."""
    return [
        _drift_row(sc, r["cost_ns"], r["episodes"]),
        *_memory_rows(sc, r),
        *_throughput_rows(sc, r, written),
        *_reopen_rows(sc, r["cost_ns"]),
    ]


def _drift_row(sc: Scenario, cost_ns: np.ndarray, episodes: int) -> BenchRow:
    """add_frame cost of the last 5 % of frames against the first 5 % (medians; means in the note)."""
    start_us, end_us = drift(cost_ns)
    tail = len(cost_ns) // 20
    mean_start, mean_end = (float(np.mean(c)) / 1e3 for c in (cost_ns[:tail], cost_ns[-tail:]))
    return BenchRow(
        SUITE,
        f"{sc.name}: add_frame, last 5 %",
        end_us,
        "µs",
        "first 5 % of frames",
        start_us,
        f"<= {DRIFT_TARGET}x",
        end_us / start_us <= DRIFT_TARGET,
        f"medians; means {mean_start:.1f} → {mean_end:.1f} µs; {sc.frames:,} frames, {episodes} episodes",
    )


def _memory_rows(sc: Scenario, r: dict[str, Any]) -> list[BenchRow]:
    """Peak RSS against RSS before recording; growth over the second half against half-way RSS."""
    peak = max(s for _, s in r["rss"]) * MIB
    half = r["sampler"].rss_at(r["marks"].get(sc.frames // 2, r["rss"][-1][0])) * MIB
    end = r["rss"][-1][1] * MIB
    return [
        BenchRow(
            SUITE,
            f"{sc.name}: peak RSS",
            peak,
            "MiB",
            "RSS before recording",
            r["rss_before"] * MIB,
            note=f"RSS at half-way {half:.0f} MiB, at the end {end:.0f} MiB",
        ),
        BenchRow(
            SUITE,
            f"{sc.name}: RSS growth, 2nd half",
            end - half,
            "MiB",
            "RSS at half-way",
            half,
            "<= 5 % of half-way RSS",
            end - half <= 0.05 * half,
        ),
    ]


def _throughput_rows(sc: Scenario, r: dict[str, Any], written: int) -> list[BenchRow]:
    """Frames per second including save_episode against real time; every frame in the dataset."""
    fps, saves = sc.frames / r["wall_s"], r["saves"]
    return [
        BenchRow(
            SUITE,
            f"{sc.name}: throughput incl. save_episode",
            fps,
            "frames/s",
            "real time (40 Hz)",
            float(FPS),
            ">= 1x real time",
            fps >= FPS,
            f"save_episode first {saves[0]:.2f} s, last {saves[-1]:.2f} s, total {sum(saves):.1f} s",
        ),
        BenchRow(
            SUITE,
            f"{sc.name}: frames in the dataset",
            float(written),
            "frames",
            "frames recorded",
            float(sc.frames),
            "all",
            written == sc.frames,
        ),
    ]


def _reopen_rows(sc: Scenario, cost_ns: np.ndarray) -> list[BenchRow]:
    """The first add_frame of an episode reopens the dataset (the recorder's checkpoint): last vs 2nd."""
    starts = np.cumsum([0, *sc.episode_lengths()])[:-1]
    if len(starts) < 3:
        return []
    first = cost_ns[starts] / 1e6  # ms; starts[0] follows create(), the others a resume
    return [
        BenchRow(
            SUITE,
            f"{sc.name}: reopen at episode start, last episode",
            float(first[-1]),
            "ms",
            "2nd episode",
            float(first[1]),
            note=f"first add_frame of each episode (LeRobotDataset.resume inside); {len(starts)} episodes, "
            f"max {first[1:].max():.0f} ms",
        ),
    ]


def embed_rows(n: int) -> list[BenchRow]:
    """LeRobot's ``embed_images`` (a per-row ``datasets.map``) against the same map batched.

    ``DatasetWriter._save_episode_data`` calls it on every episode even without image features;
    it dominates ``save_episode`` of state-only data (a cost per frame, paid when the episode ends).
    """
    import datasets
    from datasets.table import embed_table_storage
    from lerobot.datasets.feature_utils import get_hf_features_from_features
    from lerobot.datasets.io_utils import embed_images
    from lerobot.utils.constants import DEFAULT_FEATURES

    feats = {**spec_for(Scenario("", 1, 1, 0)).features, **DEFAULT_FEATURES}
    hf = get_hf_features_from_features(feats)
    rng = np.random.default_rng(0)
    cols = {
        k: [rng.normal(size=f["shape"]).astype(f["dtype"]) if f["shape"] != (1,) else 0 for _ in range(n)]
        for k, f in feats.items()
    }
    table = datasets.Dataset.from_dict({k: cols[k] for k in hf}, features=hf, split="train")
    a = time.perf_counter()
    embed_images(table)
    per_row = (time.perf_counter() - a) / n * 1e3
    a = time.perf_counter()
    table.with_format("arrow").map(embed_table_storage, batched=True)
    batched = (time.perf_counter() - a) / n * 1e3
    return [
        BenchRow(
            SUITE,
            "LeRobot embed_images, state-only episode",
            per_row,
            "ms/frame",
            "the same map batched",
            batched,
            note=f"{n} frames; 1 h at 40 Hz would spend "
            f"{per_row * 144_000 / 1e3 / 60:.1f} min in it (batched: {batched * 144_000 / 1e3:.1f} s)",
        )
    ]


def run(quick: bool) -> list[BenchRow]:
    """Run every scenario (QUICK or FULL) in a temporary folder; rows as in :class:`BenchRow`."""
    from lerobot.datasets.dataset_metadata import LeRobotDatasetMetadata

    rows: list[BenchRow] = []
    for sc in QUICK if quick else FULL:
        with tempfile.TemporaryDirectory(prefix="mimic-bench-long-") as tmp:
            root = Path(tmp) / "ds"
            r = record(sc, root)
            written = int(LeRobotDatasetMetadata("local/bench-long", root=root).total_frames)
            rows += rows_for(sc, r, written)
    return rows + embed_rows(300 if quick else 2400)
