"""A third view for the TCN: the robot's first-person camera while method 1 executes each take.

Method 1 (tracking + IK, :mod:`mimic.policies.mop_tracking`) turns a human take into a robot run
frame by frame (one waypoint per video frame, 30 Hz), so its robot video is time-aligned with the
human's: robot frame t shows the mop where the human's tracked mop was at frame t (up to the MIL
tracker's error, ~0.1 m, and the arm's 2-3 frame lag). Rendering the robot's tool camera
(``first_person``, the camera the PILQR reward embeds) along that run gives the TCN triplets whose
positive is a *robot* view of the same instant as the human anchor: the embedding learns to place
the robot's view of a mop position next to the human's third-person view of it, the gap the reward
otherwise has to bridge unseen. No ground truth is used: the tracking baseline bootstraps the learner.

Frames are rendered at the TCN's ``image_size`` as the reward does (``MopSim``), and can be cached
as one safetensors file per episode (``frames`` uint8 (T, S, S, 3); metadata: dataset, episode, size,
and for offset runs their sizes ``offsets_m``).
"""

from __future__ import annotations

import dataclasses
import functools
import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from safetensors import safe_open
from safetensors.numpy import load_file, save_file
from tqdm import tqdm

from mimic.errors import CheckpointError
from mimic.policies.mop_tracking.ik import solve_waypoints
from mimic.policies.mop_tracking.pipeline import execute, track_human, waypoints_world
from mimic.policies.pilqr.perturb import clip_to_box
from mimic.policies.tcn.data import Take
from mimic.robots.ur10e_scene import HOME_Q_RAD


def offsets_m(sizes_m: Sequence[float] = (0.15,)) -> tuple[tuple[float, float], ...]:
    """Spatial negatives' runs: method 1's path moved by each size forward, back, left and right
    (clipped into the box as the declared perturbations are): the mop elsewhere at the same instant."""
    return tuple(d for m in sizes_m for d in ((m, 0.0), (-m, 0.0), (0.0, m), (0.0, -m)))


OFFSETS_M = offsets_m()  # the default: 15 cm


@functools.lru_cache(maxsize=64)
def _tracked_uv(root: str, episode: int) -> np.ndarray:
    """Method 1's MIL track of the take (box frame, m), once per process for both kinds of run."""
    return track_human(Path(root), episode).uv_m


def method1_first_person(root: str | Path, episode: int, size: int) -> np.ndarray:
    """The robot's first-person frames (T, size, size, 3) uint8 while method 1 executes ``episode``."""
    ik = solve_waypoints(waypoints_world(_tracked_uv(str(Path(root).resolve()), episode)), HOME_Q_RAD)
    return execute(ik.q_rad, size=size, camera="first_person").frames


def method1_offset_first_person(
    root: str | Path, episode: int, size: int, sizes_m: Sequence[float] = (0.15,)
) -> np.ndarray:
    """The robot's first-person frames (n, T, size, size, 3) along method 1's path moved by each of
    :func:`offsets_m` ``(sizes_m)`` (one MIL track, one IK and execution per offset)."""
    uv = _tracked_uv(str(Path(root).resolve()), episode)
    runs = []
    for d in offsets_m(sizes_m):
        q = solve_waypoints(waypoints_world(clip_to_box(uv + np.asarray(d))), HOME_Q_RAD).q_rad
        runs.append(execute(q, size=size, camera="first_person").frames)
    return np.stack(runs)


def robot_views(
    root: str | Path,
    episodes: list[int],
    size: int,
    cache: str | Path | None = None,
    offsets: Sequence[float] | None = None,
) -> dict[int, np.ndarray]:
    """:func:`method1_first_person` of every episode (``offsets``, a list of sizes in m:
    :func:`method1_offset_first_person`), read from / written to ``cache`` if given."""
    out = {}
    sizes_m = [float(m) for m in offsets] if offsets else None
    tail = "px" if sizes_m is None else "px_offsets" + _offsets_tag(sizes_m)
    for k in tqdm(episodes, desc="method 1 robot views", unit="take"):
        path = Path(cache) / f"episode_{k:06d}_{size}{tail}.safetensors" if cache else None
        if path is not None and path.is_file():
            out[k] = _read(path, root, k, size, sizes_m)
            continue
        if sizes_m is None:
            out[k] = method1_first_person(root, k, size)
        else:
            out[k] = method1_offset_first_person(root, k, size, sizes_m)
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_suffix(".tmp")
            meta = {"dataset": str(Path(root).resolve()), "episode": str(k), "size": str(size)}
            if sizes_m is not None:
                meta["offsets_m"] = json.dumps(sizes_m)
            save_file({"frames": out[k]}, str(tmp), metadata=meta)
            tmp.replace(path)
    return out


def _offsets_tag(sizes_m: list[float]) -> str:
    """File-name tag of the offset sizes: none for the default 15 cm (older caches stay valid)."""
    return "" if sizes_m == [0.15] else "_" + "_".join(f"{m * 100:g}cm" for m in sizes_m)


def _read(path: Path, root: str | Path, episode: int, size: int, sizes_m: list[float] | None) -> np.ndarray:
    with safe_open(str(path), "np") as f:
        meta = f.metadata() or {}
    if meta.get("dataset") != str(Path(root).resolve()) or meta.get("size") != str(size):
        raise CheckpointError(
            f"{path}: cached robot views of dataset {meta.get('dataset')!r} at {meta.get('size')} px, "
            f"expected {str(Path(root).resolve())!r} at {size} px (use another --robot-views-cache)"
        )
    if sizes_m is not None and json.loads(meta.get("offsets_m", "[0.15]")) != sizes_m:
        raise CheckpointError(
            f"{path}: cached offset runs of sizes {meta.get('offsets_m', '[0.15]')} m, expected {sizes_m} m "
            "(use another --robot-views-cache)"
        )
    return load_file(str(path))["frames"]


def with_robot_views(
    takes: list[Take],
    frames: dict[int, np.ndarray],
    stride: int,
    offsets: dict[int, np.ndarray] | None = None,
) -> list[Take]:
    """Each take with ``robot_first`` = its episode's robot frames (and ``robot_offsets`` = its offset
    runs' frames, if given), strided and cut to the take's length; takes whose episode has no frames
    in ``frames`` stay as they are."""
    out = []
    for t in takes:
        if t.episode not in frames:
            out.append(t)
            continue
        f = frames[t.episode][::stride][: len(t.third)]
        n = min(len(t.third), len(f))
        o = offsets.get(t.episode) if offsets else None
        if o is not None:
            o = o[:, ::stride][:, :n]
            n = min(n, o.shape[1])
            o = o[:, :n]
        out.append(
            dataclasses.replace(t, third=t.third[:n], first=t.first[:n], robot_first=f[:n], robot_offsets=o)
        )
    return out
