"""``mimic import mop-videos RAW_DIR --root DIR``: raw two-camera mop footage → a synced LeRobot dataset.

Input: one folder per take holding two videos (``third_person.mp4`` and ``first_person.mp4``, or any
two video files: ``--views THIRD,FIRST`` names their stems, else the sorted first one is taken as
the third-person view), optionally ``take.json`` (demonstrator, motion, take) and, for simulated
footage only, ``truth.json`` (evaluation-only ground truth). Takes are the folders below RAW_DIR
that hold videos (RAW_DIR itself if it holds them).

Per take (thesis §4.3.3): find the blue-sheet clapper frame ``r_k`` in each view
(:mod:`mimic.vision.sync`), drop every frame before it, clip both views to the shorter remainder
``T = min_k(N_k - r_k)``, resize to ``--size`` and write one episode:

* ``observation.images.third_person``, ``observation.images.first_person`` (video, ``size``²);
* ``observation.environment_state`` = the true mop-head position ``(u, v, z)`` in the yellow box's
  frame (m), from ``truth.json`` at the third-person frames ``r_tp + j`` — EVALUATION ONLY, never a
  policy input; real footage has no ground truth, so its dataset has no such feature
  (``has_ground_truth: false``; mixing takes with and without ``truth.json`` is refused);
* task = the motion (``take.json``, else a motion name in the folder name, else ``mopping``).

Episode metadata records the detected clapper frames, the view offset ``r_fp − r_tp`` and, with a
sidecar, the generated ones, so a user sees how well the sync worked.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from mimic.data.recorder import Recorder
from mimic.data.spec import DatasetSpec, image, vector
from mimic.errors import DatasetError
from mimic.runlog import RunLog
from mimic.vision.sync import find_clapper
from mimic.vision.video import read_frames, video_info

VIDEO_SUFFIXES = (".mp4", ".mov", ".avi", ".mkv")
MOTION_NAMES = ("sawtooth", "forward-left", "forward-right", "scrub")
ENV_NAMES = ["mop_head_u_m", "mop_head_v_m", "mop_head_z_m"]
KIND = "mop-video"


def mop_video_spec(size: int, fps: int, ground_truth: bool = True) -> DatasetSpec:
    """The dataset spec: two video views and (simulated footage) the evaluation-only mop-head position."""
    features = {
        "observation.images.third_person": image(size, size),
        "observation.images.first_person": image(size, size),
    }
    if ground_truth:
        features["observation.environment_state"] = vector(ENV_NAMES)
    return DatasetSpec(
        kind=KIND,
        fps=fps,
        features=features,
        robot=None,
        meta={
            "environment_state": "ground-truth mop head (box frame u, v, z in m), evaluation only",
            "box_size_m": [0.9144, 1.2192],
        },
    )


def find_takes(raw: Path) -> list[Path]:
    """Take folders under ``raw`` (sorted), each holding at least two video files."""
    if not raw.is_dir():
        raise DatasetError(f"raw footage folder {raw} does not exist")
    candidates = [raw, *sorted(p for p in raw.iterdir() if p.is_dir())]
    takes = [p for p in candidates if len(_videos(p)) >= 2]
    if not takes:
        raise DatasetError(f"{raw}: no take folders with two video files ({', '.join(VIDEO_SUFFIXES)}) found")
    return takes


def _videos(folder: Path) -> list[Path]:
    return sorted(p for p in folder.iterdir() if p.suffix.lower() in VIDEO_SUFFIXES and p.is_file())


def take_views(folder: Path, views: tuple[str, str] | None) -> tuple[Path, Path]:
    """``(third_person, first_person)`` video files of a take folder."""
    vids = _videos(folder)
    by_stem = {p.stem: p for p in vids}
    names = views or (
        ("third_person", "first_person") if {"third_person", "first_person"} <= set(by_stem) else None
    )
    if names is not None:
        missing = [n for n in names if n not in by_stem]
        if missing:
            raise DatasetError(f"{folder}: no video named {missing[0]!r}; videos here: {', '.join(by_stem)}")
        return by_stem[names[0]], by_stem[names[1]]
    if len(vids) != 2:
        raise DatasetError(
            f"{folder}: {len(vids)} videos and no third_person/first_person names; use --views THIRD,FIRST"
        )
    return vids[0], vids[1]


def take_task(folder: Path, meta: dict[str, Any]) -> str:
    if "motion" in meta:
        return str(meta["motion"])
    for m in sorted(MOTION_NAMES, key=len, reverse=True):
        if m in folder.name:
            return m
    return "mopping"


def _read_json(path: Path) -> dict[str, Any]:
    if not path.is_file():
        return {}
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise DatasetError(f"{path}: not valid JSON: {e}") from e


def sync_take(third: Path, first: Path, search_s: float) -> dict[str, Any]:
    """Clapper frames of both views, their fps and frame counts."""

    out: dict[str, Any] = {}
    for name, path in (("third_person", third), ("first_person", first)):
        fps, n, _, _ = video_info(path)
        track = find_clapper(read_frames(path, stop=int(search_s * fps)), str(path))
        out[name] = {"fps": fps, "n_frames": n, "clapper_frame": track.clapper_frame, "file": path.name}
    rates = {round(v["fps"], 2) for v in out.values()}
    if len(rates) != 1:
        raise DatasetError(
            f"{third.parent}: the two views have different frame rates {sorted(rates)}; re-encode them to one rate"
        )
    return out


def import_take(
    rec: Any, folder: Path, views: tuple[str, str] | None, size: int, search_s: float, ground_truth: bool
) -> dict[str, Any]:
    """Sync, clip and write one take as an episode; return its episode metadata."""

    third, first = take_views(folder, views)
    meta, truth = _read_json(folder / "take.json"), _read_json(folder / "truth.json")
    sync = sync_take(third, first, search_s)
    r_tp, r_fp = sync["third_person"]["clapper_frame"], sync["first_person"]["clapper_frame"]
    T = min(v["n_frames"] - v["clapper_frame"] for v in sync.values())
    env = np.full((T, 3), np.nan, dtype=np.float32)
    if truth:
        heads = np.asarray(truth["cameras"]["third_person"]["mop_head_box_m"], dtype=np.float32)
        n = max(0, min(T, len(heads) - r_tp))
        env[:n] = heads[r_tp : r_tp + n]
    task = take_task(folder, meta)
    written = 0
    for j, (a, b) in enumerate(
        zip(read_frames(third, start=r_tp), read_frames(first, start=r_fp), strict=False)
    ):
        if j >= T:
            break
        frame = {
            "observation.images.third_person": cv2.resize(a, (size, size), interpolation=cv2.INTER_AREA),
            "observation.images.first_person": cv2.resize(b, (size, size), interpolation=cv2.INTER_AREA),
            "task": task,
        }
        if ground_truth:
            frame["observation.environment_state"] = env[j]
        rec.add_frame(frame)
        written += 1
    ep: dict[str, Any] = {
        "take_id": folder.name,
        "task": task,
        "frames": written,
        "sync": sync,
        "view_offset_frames": r_fp - r_tp,
        "has_ground_truth": bool(truth),
        **{k: meta[k] for k in ("demonstrator", "motion", "take") if k in meta},
    }
    if truth:
        gen = {c: v["clapper_frame"] for c, v in truth["cameras"].items()}
        ep["generated_clapper_frames"] = gen
        ep["generated_view_offset_frames"] = gen["first_person"] - gen["third_person"]
    return ep


def add_arguments(parser: argparse.ArgumentParser, argv: Sequence[str]) -> None:
    parser.add_argument("raw", type=Path, metavar="RAW_DIR", help="folder of take folders (two videos each)")
    parser.add_argument("--root", type=Path, required=True, help="dataset folder to create")
    parser.add_argument(
        "--size", type=int, default=128, help="square frame size of the dataset (default 128)"
    )
    parser.add_argument(
        "--views", default=None, metavar="THIRD,FIRST", help="video file stems of the two views"
    )
    parser.add_argument(
        "--search-s",
        type=float,
        default=8.0,
        help="seconds at the start searched for the clapper (default 8)",
    )
    parser.add_argument("--resume", action="store_true", help="append to an existing dataset")


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    if not 32 <= args.size <= 512:
        raise DatasetError(f"--size must be in 32..512, got {args.size}")
    views = tuple(v.strip() for v in args.views.split(",")) if args.views else None
    if views is not None and len(views) != 2:
        raise DatasetError(f"--views must name two video stems THIRD,FIRST, got {args.views!r}")
    takes = find_takes(args.raw)
    fps = round(_first_fps(takes[0], views))
    with_truth = [(t / "truth.json").is_file() for t in takes]
    if any(with_truth) and not all(with_truth):
        missing = [t.name for t, w in zip(takes, with_truth, strict=True) if not w]
        raise DatasetError(
            f"{args.raw}: takes {', '.join(missing[:5])} have no truth.json but others do; import simulated and real footage separately"
        )
    config = {
        "raw": str(args.raw),
        "root": str(args.root),
        "size": args.size,
        "views": views,
        "takes": len(takes),
    }
    t0, frames, errs = time.monotonic(), 0, []
    with (
        RunLog("import-mop-videos", config=config) as log,
        Recorder(args.root, mop_video_spec(args.size, fps, all(with_truth)), resume=args.resume) as rec,
    ):
        for i, folder in enumerate(tqdm(takes, unit="take", desc="import mop videos", dynamic_ncols=True)):
            ep = import_take(rec, folder, views, args.size, args.search_s, all(with_truth))
            rec.save_episode(ep)
            frames += ep["frames"]
            log.set_time(frame=i)
            log.scalars("import/view_offset_frames", float(ep["view_offset_frames"]))
            if "generated_view_offset_frames" in ep:
                errs.append(ep["view_offset_frames"] - ep["generated_view_offset_frames"])
        dt = time.monotonic() - t0
        worst = int(np.max(np.abs(errs))) if errs else None
        log.summary(takes=len(takes), frames=frames, seconds=round(dt, 2), worst_sync_error_frames=worst)
        log.add_output(args.root, "synced two-view mop video dataset")
    extra = f"; worst sync error vs generated offsets {worst} frame(s)" if worst is not None else ""
    print(
        f"imported {len(takes)} take(s), {frames} frames in {dt:.1f} s -> {args.root}{extra}; run log {log.dir}"
    )
    return 0


def _first_fps(folder: Path, views: tuple[str, str] | None) -> float:

    return video_info(take_views(folder, views)[0])[0]
