"""``mimic eval mop``: Table VII — each method's robot mopping vs the human demonstration video.

For the demonstration a ``mop-tracking`` checkpoint was extracted from (its dataset and episode):

* ``tracking`` (method 1): the UR10e executes the checkpoint's IK trajectory;
* ``tcn-pilqr`` (method 2): the noise-free rollout of a ``mimic train pilqr`` checkpoint
  (``--pilqr``, through ``mimic.policies.pilqr.rollout``; docs/mop_rl.md), paired with the human
  frames it was trained against; without a checkpoint the row says "not available".

Each run's third-person video is recorded; against the human's third-person video: the average
cosine similarity of the mean Farneback flow inside the box, and the mean distance between the
human's tracked mop position and the robot's simulated one (:mod:`mimic.eval.mop_metrics`).
Prints the table, writes ``report.md`` with side-by-side frames and trajectory plots, logs the
rollouts to the run log (rerun + MCAP).
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Sequence
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
from tqdm import tqdm

from mimic.errors import ConfigError
from mimic.eval.mop_metrics import score
from mimic.eval.mop_report import write_mop_report
from mimic.eval.mop_resolution import take_resolution
from mimic.eval.report import markdown_table
from mimic.policies.mop_tracking.pipeline import (
    execute,
    load_episode,
    robot_box_warp,
    track_human,
    world_to_uv,
)
from mimic.policies.mop_tracking.policy import TrackingPolicy
from mimic.policies.pilqr.mop import MopSim
from mimic.policies.pilqr.perturb import (
    candidate_targets,
    declared_perturbations,
    human_uv_at_steps,
    run_open_loop,
)
from mimic.policies.pilqr.policy import PilqrPolicy
from mimic.policies.pilqr.rollout import rollout
from mimic.policies.pilqr.weights import take_path
from mimic.robots.render_env import setup_rendering
from mimic.robots.ur10e_scene import ARM_JOINTS
from mimic.runlog import RunLog
from mimic.vision.warp import make_warp

THESIS = {"tracking": (0.4752, 0.126), "tcn-pilqr": (0.7218, 0.019), "tracking-window": (0.4752, 0.126)}
METHOD_NAMES = {
    "tracking": "Method 1 (Tracking and IK)",
    "tcn-pilqr": "Method 2 (TCN and RL)",
    "tracking-window": "Method 1 on method 2's frames",
}


def add_arguments(parser: argparse.ArgumentParser, argv: Sequence[str]) -> None:
    parser.add_argument(
        "--checkpoint",
        type=Path,
        default=Path("policies/mop-tracking"),
        help="mop-tracking checkpoint (names the demonstration)",
    )
    parser.add_argument(
        "--method",
        choices=["tracking", "tcn-pilqr", "all"],
        default="all",
        help="methods to evaluate (default all)",
    )
    parser.add_argument(
        "--pilqr", type=Path, default=Path("policies/pilqr"), help="PILQR checkpoint for tcn-pilqr"
    )
    parser.add_argument(
        "--out", type=Path, default=Path("reports/mop"), help="report folder (default reports/mop)"
    )
    parser.add_argument("--size", type=int, default=128, help="robot video size (default 128)")
    parser.add_argument(
        "--resolution", action="store_true",
        help="with --pilqr: also roll out the take's imitation and declared perturbations through PILQR's "
        "simulator and report the TCN's embedding distance vs mop displacement per axis and Kendall's tau "
        "of its reward vs the distance to the human's path (resolution.json)",
    )  # fmt: skip


def run_tracking(tensors: dict[str, np.ndarray], size: int) -> tuple[Any, np.ndarray, int | None]:
    """Method 1: execute the checkpoint's IK trajectory; one robot frame per human frame."""

    run = execute(tensors["q_rad"], size=size)
    return run, np.arange(len(tensors["q_rad"])), None


def run_pilqr(pilqr_dir: Path, size: int) -> tuple[Any, np.ndarray, int] | None:
    """Method 2: the PILQR controller's noise-free rollout (docs/mop_rl.md), or None without a checkpoint.

    One clock (docs/mop.md): rollout state ``x_t`` — ``t / control_hz`` s after the lead-in, before
    action ``t`` — pairs with human frame ``human_frame_index[t]``, as in PILQR's cost; method 1's
    robot frame ``t`` pairs with human frame ``t`` the same way (:func:`execute`).
    """
    if not (Path(pilqr_dir) / "config.json").is_file():
        return None

    policy = PilqrPolicy.from_pretrained(pilqr_dir).mop
    out = rollout(policy, image_size=size)
    T = len(out["u_rad"])
    run = SimpleNamespace(
        frames=np.asarray(out["frames"]["third_person"])[:T],
        mop_head_world_m=np.asarray(out["mop_head_pos_m"])[:T],
        q_rad=np.asarray(out["q_rad"])[:T],
        q_target_rad=np.asarray(out["u_rad"]),
        contact_n=np.full(T, np.nan),
    )
    return run, np.asarray(policy.human_frame_index, dtype=int)[:T], int(policy.human_episode)


def evaluate(
    ckpt_dir: Path, methods: list[str], pilqr_dir: Path, size: int, log: Any = None
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Run every method and score it; ``(results per method, context)``."""

    tracking = TrackingPolicy.from_pretrained(ckpt_dir)
    tensors = tracking.tensors
    root, episode = Path(tracking.config.dataset), tracking.config.episode
    frames, env, task, fps = load_episode(root, episode)
    hw = make_warp(tensors["corners_px"], tensors["corner_uv_m"], tracking.config.px_per_m)
    rw = robot_box_warp(size, hw.px_per_m)
    human = {episode: ([hw.warp(f) for f in frames], tensors["uv_m"], env[:, :2])}
    results: dict[str, Any] = {}
    for m in methods:
        got = run_tracking(tensors, size) if m == "tracking" else run_pilqr(pilqr_dir, size)
        if got is None:
            results[m] = None
            continue
        run, idx, ep = got
        ep = episode if ep is None else ep
        if ep not in human:  # PILQR imitated another demonstration: track that one too
            h = track_human(root, ep, corners_px=tensors["corners_px"], corner_uv=tensors["corner_uv_m"])
            human[ep] = ([hw.warp(f) for f in h.frames], h.uv_m, h.truth_uv_m)
        ortho, uv, truth = human[ep]
        robot_uv = world_to_uv(run.mop_head_world_m[:, :2])
        robot_ortho = [rw.warp(f) for f in run.frames]
        s = score([ortho[i] for i in idx], robot_ortho, uv[idx], robot_uv, truth[idx])
        results[m] = {"run": run, "scores": s, "robot_uv": robot_uv, "human_episode": ep, "human_index": idx,
                      "robot_ortho": robot_ortho}  # fmt: skip
        if log is not None:
            _log_run(log, m, run, fps)
    window = same_frames_as_pilqr(results, human)
    if window is not None:
        results["tracking-window"] = window
    ctx = {"frames": frames, "human_uv": tensors["uv_m"], "truth_uv": env[:, :2], "task": task,
           "episode": episode, "dataset": root, "fps": fps}  # fmt: skip
    return results, ctx


def same_frames_as_pilqr(results: dict[str, Any], human: dict[int, Any]) -> dict[str, Any] | None:
    """Method 1 scored on exactly the human frames method 2 is paired with, or None.

    PILQR imitates ``horizon`` steps at ``control_hz`` (4 s at 10 Hz by default) of the take, method 1
    the whole take at the video rate; their Table VII rows only compare when they cover the same
    frames. Method 1's robot frame ``t`` pairs with human frame ``t``, so its run is subsampled at
    method 2's ``human_index`` and scored as method 2 is (flow between consecutive kept frames).
    """

    r1, r2 = results.get("tracking"), results.get("tcn-pilqr")
    if not r1 or not r2 or r1["human_episode"] != r2["human_episode"]:
        return None
    idx = np.asarray(r2["human_index"], dtype=int)
    idx = idx[idx < len(r1["run"].frames)]
    ortho, uv, truth = human[r1["human_episode"]]
    run = r1["run"]
    sub = SimpleNamespace(
        frames=run.frames[idx],
        mop_head_world_m=run.mop_head_world_m[idx],
        q_rad=run.q_rad[idx],
        q_target_rad=run.q_target_rad[idx],
        contact_n=run.contact_n[idx],
    )
    robot_ortho = r1["robot_ortho"]
    s = score(
        [ortho[i] for i in idx], [robot_ortho[i] for i in idx], uv[idx], r1["robot_uv"][idx], truth[idx]
    )
    return {"run": sub, "scores": s, "robot_uv": r1["robot_uv"][idx], "human_episode": r1["human_episode"],
            "human_index": idx, "robot_ortho": [robot_ortho[i] for i in idx]}  # fmt: skip


def _log_run(log: Any, method: str, run: Any, fps: int) -> None:

    for t in range(len(run.q_rad)):
        log.set_time(frame=t, sim_time=t / fps)
        log.joints(f"{method}/joints", list(ARM_JOINTS), commanded=run.q_target_rad[t], achieved=run.q_rad[t])
        log.scalars(f"{method}/mop_head_z_m", float(run.mop_head_world_m[t, 2]))
        if getattr(run, "link_poses", None):
            log.transforms(f"world/{method}/robot", run.link_poses[t])
        if t % 10 == 0:
            log.image(f"{method}/third_person", run.frames[t])
    log.line_strip(f"world/{method}/mop_path", run.mop_head_world_m)


def reward_resolution(pilqr_dir: Path, out: Path) -> dict[str, Any]:
    """``--resolution``: :mod:`mimic.eval.mop_resolution` on the PILQR checkpoint's take; writes
    ``resolution.json`` in ``out``."""
    if not (Path(pilqr_dir) / "config.json").is_file():
        raise ConfigError(f"--resolution needs a PILQR checkpoint (--pilqr), none at {pilqr_dir}")
    policy = PilqrPolicy.from_pretrained(pilqr_dir).mop
    cfg, root = policy.config, Path(str(policy.meta.get("dataset", "")))
    uv_frames, ok = take_path(root, policy.human_episode)
    uv = human_uv_at_steps(uv_frames, ok, policy.human_frame_index, f"{root} episode {policy.human_episode}")
    sim = MopSim(policy.tcn_dir, cfg.control_hz, cfg.image_size)
    try:
        runs = {c.name: run_open_loop(sim, candidate_targets(c), cfg.horizon)
                for c in tqdm(declared_perturbations(uv), desc="perturbations", unit="run")}  # fmt: skip
    finally:
        sim.close()
    res = take_resolution(runs, policy.v, uv)
    Path(out).mkdir(parents=True, exist_ok=True)
    (Path(out) / "resolution.json").write_text(json.dumps({"episode": policy.human_episode, **res}, indent=1))
    return res


def table_rows(results: dict[str, Any]) -> list[list[Any]]:
    rows = []
    for m, r in results.items():
        tc, td = THESIS[m]
        if r is None:
            rows.append([METHOD_NAMES[m], "not available", "not available", "n/a", tc, td])
            continue
        s = r["scores"]
        rows.append([METHOD_NAMES[m], s.cosine, s.distance_m, s.distance_truth_m, tc, td])
    return rows


HEADER = [
    "method",
    "avg cosine similarity",
    "distance (m)",
    "distance to true human mop (m)",
    "thesis cosine",
    "thesis distance (m)",
]


def run(args: argparse.Namespace) -> int:

    setup_rendering()
    if not 32 <= args.size <= 512:
        raise ConfigError(f"--size must be in 32..512, got {args.size}")
    methods = ["tracking", "tcn-pilqr"] if args.method == "all" else [args.method]
    t0 = time.monotonic()
    config = {
        "checkpoint": str(args.checkpoint),
        "methods": methods,
        "pilqr": str(args.pilqr),
        "size": args.size,
    }
    with RunLog("eval-mop", config=config) as log:
        results, ctx = evaluate(args.checkpoint, methods, args.pilqr, args.size, log)
        rows = table_rows(results)
        report = write_mop_report(args.out, results, ctx, markdown_table(HEADER, rows))
        log.add_output(report, "Table VII report")
        summ = {
            f"{m}_{k}": getattr(r["scores"], k)
            for m, r in results.items()
            if r
            for k in ("cosine", "distance_m", "distance_truth_m")
        }
        log.summary(**summ, seconds=round(time.monotonic() - t0, 2))
    print(markdown_table(HEADER, rows))
    if getattr(args, "resolution", False):
        res = reward_resolution(args.pilqr, args.out)
        tau, curve = res["kendall_tau"], res["curve"]
        for axis, pts in curve.items():
            print(f"TCN resolution along {axis}: " + ", ".join(
                f"{p['offset_m'] * 100:.0f} cm: embedding {p['embedding_distance']:.3f}, TCN term "
                f"{p['tcn_increase']:+.2f}, below the imitation's {p['beats_imitation']:.0%}"
                for p in pts))  # fmt: skip
        print(f"Kendall's tau of the TCN term vs the distance to the human's path: {tau:.3f}")
        near, d3 = res["closest_to_path"], {n: m["path_distance_3d_m"] for n, m in res["measures"].items()}
        tail = "" if near == "imitation" else f"; the imitation {d3['imitation']:.3f} m"
        print(
            f"nearest the human's path (the cheapest under a perfect reward): {near} ({d3[near]:.3f} m{tail})"
        )
    print(
        f"Table VII for episode {ctx['episode']} ({ctx['task']}) in {time.monotonic() - t0:.1f} s -> {report}; run log {log.dir}"
    )
    return 0
