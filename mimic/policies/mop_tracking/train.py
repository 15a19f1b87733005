"""``mimic train mop-tracking --dataset DIR``: extract a demonstration's waypoints and IK trajectory.

"Training" method 1 means: track the mop head in one human demonstration (an episode of a
``mop-video`` dataset), turn it into robot waypoints and solve the IK once; the checkpoint holds
the result (safetensors + config.json), which ``mimic eval mop --method tracking`` executes.

Tensors: ``uv_m`` (T, 2) tracked mop head (box frame, m; raw tracker output, the human's position
in Table VII's distance); ``track_ok`` (T,) tracker success; ``waypoints_world_m`` (T, 2) (after the
optional ``--smooth-s`` low-pass); ``q_rad`` (T, 6) IK joint trajectory (arm joints, ±π limits);
``ik_success`` (T,); ``ik_pos_err_m`` (T,); ``corners_px`` (4, 2); ``corner_uv_m`` (4, 2).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mimic.config import to_dict
from mimic.data.io import read_info
from mimic.data.spec import read_episode_meta
from mimic.errors import ConfigError
from mimic.policies import runtime
from mimic.policies.mop_tracking.ik import solve_waypoints
from mimic.policies.mop_tracking.pipeline import smooth_path, track_human, waypoints_world
from mimic.policies.mop_tracking.policy import TrackingConfig, TrackingPolicy
from mimic.robots.render_env import setup_rendering
from mimic.robots.ur10e_scene import HOME_Q_RAD


def add_arguments(parser: argparse.ArgumentParser, argv: Sequence[str]) -> None:
    parser.add_argument("--dataset", type=Path, required=True, help="a mop-video dataset folder")
    parser.add_argument(
        "--episode", type=int, default=None, help="demonstration episode (default: the first of --task)"
    )
    parser.add_argument(
        "--task", default="scrub", help="motion to imitate when --episode is not given (default scrub)"
    )
    runtime.add_out_argument(parser, "mop-tracking")
    runtime.add_threads_argument(parser)
    parser.add_argument(
        "--init-box", default=None, metavar="X,Y,W,H", help="initial mop box in the orthographic view (px)"
    )
    parser.add_argument(
        "--corners",
        default=None,
        metavar="X1,Y1,...,X4,Y4",
        help="box corners in the image (bottom-left, bottom-right, top-right, top-left)",
    )
    parser.add_argument(
        "--px-per-m", type=float, default=100.0, help="orthographic view resolution (default 100 px/m)"
    )
    parser.add_argument(
        "--smooth-s",
        type=float,
        default=0.0,
        help="Gaussian low-pass of the tracked path, sigma in s (default 0: raw tracker output, as the thesis)",
    )


def _ints(text: str | None, n: int, what: str) -> list[float] | None:
    if text is None:
        return None
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError as e:
        raise ConfigError(f"{what} must be {n} comma-separated numbers, got {text!r}") from e
    if len(vals) != n:
        raise ConfigError(f"{what} must be {n} comma-separated numbers, got {len(vals)}")
    return vals


def pick_episode(root: Path, episode: int | None, task: str) -> int:
    """The episode to imitate: ``episode`` or the first whose task is ``task``."""
    read_info(root)  # a missing folder or a non-dataset is named as such, not as "no such task"
    if episode is not None:
        return episode
    metas = read_episode_meta(root)
    for m in metas:
        if m.get("task") == task:
            return int(m["episode_index"])
    tasks = sorted({str(m.get("task")) for m in metas})
    raise ConfigError(f"{root}: no episode with task {task!r}; tasks: {', '.join(tasks) or '(none)'}")


def extract(
    root: Path,
    episode: int,
    *,
    init_box: Any = None,
    corners: Any = None,
    px_per_m: float = 100.0,
    smooth_s: float = 0.0,
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Track, map and solve one demonstration; ``(tensors, summary)``."""

    h = track_human(root, episode, corners_px=corners, init_box=init_box, px_per_m=px_per_m)
    uv = smooth_path(h.uv_m, smooth_s, h.fps)
    wp = waypoints_world(uv)
    ik = solve_waypoints(wp, HOME_Q_RAD)
    tensors = {
        "uv_m": h.uv_m,
        "track_ok": h.ok.astype(np.uint8),
        "waypoints_world_m": wp,
        "q_rad": ik.q_rad,
        "ik_success": ik.success.astype(np.uint8),
        "ik_pos_err_m": ik.pos_err_m,
        "corners_px": h.corners_px,
        "corner_uv_m": h.corner_uv,
    }
    err = np.linalg.norm(h.uv_m - h.truth_uv_m, axis=1)
    err_wp = np.linalg.norm(uv - h.truth_uv_m, axis=1)
    summary = {
        "frames": len(wp),
        "task": h.task,
        "fps": h.fps,
        "ik_success_rate": float(ik.success.mean()),
        "tracker_ok_rate": float(h.ok.mean()),
        "tracking_error_mean_m": float(np.nanmean(err)) if np.isfinite(err).any() else None,
        "waypoint_error_mean_m": float(np.nanmean(err_wp)) if np.isfinite(err_wp).any() else None,
    }
    return {k: np.asarray(v) for k, v in tensors.items()}, summary


def run(args: argparse.Namespace) -> int:

    setup_rendering()
    runtime.set_threads(args.threads)
    if not 0.0 <= args.smooth_s <= 1.0:
        raise ConfigError(f"--smooth-s must be in 0..1 s, got {args.smooth_s}")
    box = _ints(args.init_box, 4, "--init-box")
    corners = _ints(args.corners, 8, "--corners")
    episode = pick_episode(args.dataset, args.episode, args.task)
    cfg = TrackingConfig(str(args.dataset), episode, args.px_per_m, box, corners, args.smooth_s)
    config = to_dict(cfg)
    t0 = time.monotonic()
    with runtime.train_log("mop-tracking", config) as log:
        tensors, summary = extract(
            args.dataset,
            episode,
            init_box=tuple(int(v) for v in box) if box else None,
            corners=np.array(corners).reshape(4, 2) if corners else None,
            px_per_m=args.px_per_m,
            smooth_s=args.smooth_s,
        )
        for t, (uv, q) in enumerate(zip(tensors["uv_m"], tensors["q_rad"], strict=True)):
            log.set_time(frame=t, sim_time=t / summary["fps"])
            log.scalars("track/uv_m", {"u": float(uv[0]), "v": float(uv[1])})
            log.joints("robot/ik", [f"j{i}" for i in range(6)], commanded=q)
        out = runtime.finish(log, TrackingPolicy(cfg, tensors, summary), args.out,
                             "mop-tracking checkpoint (waypoints + IK joint trajectory)", **summary,
                             seconds=round(time.monotonic() - t0, 2))  # fmt: skip
    terr = summary["tracking_error_mean_m"]
    terr_s = f", tracking error vs ground truth {terr:.3f} m" if terr is not None else ""
    text = (f"episode {episode} ({summary['task']}), {summary['frames']} waypoints, IK success "
            f"{summary['ik_success_rate']:.1%}{terr_s} in {time.monotonic() - t0:.1f} s")  # fmt: skip
    print(runtime.summary_line("mop-tracking", text, out, log))
    return 0
