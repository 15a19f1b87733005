"""`mimic teleop pointing --assist step|sigmoid|none --predictor DIR`: goal-predictive assisted teleop.

The thesis's stated future work (§3.6): the simulated Kinect operator of ``mimic record pointing``
teleoperates the (kinematic) Baxter arm through the linear-regression correspondence, while a
trained inverse-LQR :class:`~mimic.policies.goal_ioc.predictor.GoalPredictor` updates the goal
posterior every frame and the assistance blends the joint command toward the predicted goal
(Schultz et al.). Each operator × goal reach is run with the chosen assistance and without it
(same operator, same random seed), and the mean reach time and hand path length are reported.
The arm is Baxter's pinocchio kinematics with its joint position controller (first-order lag).
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from mimic.errors import ConfigError


def add_arguments(parser: argparse.ArgumentParser, argv: Sequence[str]) -> None:
    parser.add_argument("--predictor", type=Path, required=True, help="goal-ioc checkpoint folder")
    parser.add_argument(
        "--assist", choices=("none", "step", "sigmoid"), default="step", help="assistance mode"
    )
    parser.add_argument("--operators", type=int, default=3, help="simulated operators (default 3)")
    parser.add_argument(
        "--layout", choices=("train", "test"), default="test", help="ball layout (default test)"
    )
    parser.add_argument("--seed", type=int, default=0, help="layouts, operators, episode noise")
    parser.add_argument(
        "--threshold", type=float, default=None,
        help="goal probability at which step assist switches on / sigmoid assist is half on (default 0.5)",
    )  # fmt: skip
    parser.add_argument(
        "--horizon",
        type=int,
        default=None,
        help="predictor horizon in frames (default: median training length)",
    )


def run_reaches(
    model: object,
    mode: str,
    operators: int,
    layout: str,
    seed: int,
    horizon: int | None,
    log: object = None,
    threshold: float | None = None,
) -> list[dict]:
    """One reach per operator × goal with assistance ``mode``; per-reach results."""
    from tqdm import tqdm

    from mimic.policies.goal_ioc.predictor import GoalPredictor
    from mimic.sources.pointing import PointingConfig, PointingSource
    from mimic.sources.pointing_sim import simulate_episode

    src = PointingSource(PointingConfig(layout_seed=seed, operators=operators))
    goals, q_goals = src.layouts[layout], src.goal_joints[layout]
    pred = GoalPredictor(model, goals, horizon)  # type: ignore[arg-type]
    results = []
    cfg = src.config
    assist = cfg.assist
    if threshold is not None:
        assist = dataclasses.replace(assist, step_threshold=threshold, sigmoid_centre=threshold)
    for k in tqdm(
        range(operators * len(goals)), desc=f"teleop pointing ({mode})", unit="reach", dynamic_ncols=True
    ):
        op, g = divmod(k, len(goals))
        pred.reset()
        ep = simulate_episode(
            src.operator(op), src.correspondence, goals, g, q_goals, mode, np.random.default_rng([seed, k]),
            fps=cfg.fps, reach_tol_m=cfg.reach_tol_m, max_s=cfg.max_s, assist=assist, smoothing=cfg.smoothing,
            predictor=pred,
        )  # fmt: skip
        path = float(np.linalg.norm(np.diff(ep.eef_pos, axis=0), axis=1).sum())
        results.append({"operator": op, "goal": g, "reached": ep.reached, "time_s": len(ep.eef_pos) / cfg.fps,
                        "path_m": path, "corrections": ep.corrections})  # fmt: skip
        if log is not None:
            log.set_time(frame=k)  # type: ignore[attr-defined]
            log.line_strip(f"world/{mode}/path", ep.eef_pos)  # type: ignore[attr-defined]
            log.scalars(f"teleop/{mode}", {"time_s": results[-1]["time_s"], "path_m": path})  # type: ignore[attr-defined]
    return results


def summarise(results: list[dict]) -> dict[str, float]:
    return {
        "reach_time_s": float(np.mean([r["time_s"] for r in results])),
        "path_length_m": float(np.mean([r["path_m"] for r in results])),
        "success": float(np.mean([r["reached"] for r in results])),
        "corrections": float(np.mean([r["corrections"] for r in results])),
    }


def run(args: argparse.Namespace) -> int:
    from mimic.policies.goal_ioc.policy import GoalIOCPolicy
    from mimic.runlog import RunLog
    from mimic.sources.pointing import PointingConfig, PointingSource

    if args.operators < 1:
        raise ConfigError(f"--operators must be >= 1, got {args.operators}")
    if args.threshold is not None and not 0 < args.threshold < 1:
        raise ConfigError(f"--threshold must be in (0, 1), got {args.threshold}")
    model = GoalIOCPolicy.from_pretrained(args.predictor).model
    t0 = time.perf_counter()
    modes = ["none"] if args.assist == "none" else [args.assist, "none"]
    config = {
        "predictor": str(args.predictor),
        "assist": args.assist,
        "operators": args.operators,
        "layout": args.layout,
    }
    with RunLog("teleop-pointing", config=config, seed=args.seed) as log:
        goals = PointingSource(PointingConfig(layout_seed=args.seed, operators=args.operators)).layouts[
            args.layout
        ]
        log.points("world/goals", goals, radii=np.full(len(goals), 0.04))
        stats = {
            m: summarise(
                run_reaches(
                    model, m, args.operators, args.layout, args.seed, args.horizon, log, args.threshold
                )
            )
            for m in modes
        }
        log.summary(**{f"{m}_{k}": v for m, s in stats.items() for k, v in s.items()})
    print("| assistance | reach time (s) | path length (m) | reached | corrections |")
    print("|---|---|---|---|---|")
    for m, s in stats.items():
        print(
            f"| {m} | {s['reach_time_s']:.2f} | {s['path_length_m']:.3f} | {100 * s['success']:.0f} % | {s['corrections']:.2f} |"
        )
    a, b = stats[modes[0]], stats["none"]
    print(f"teleop pointing: {args.operators * len(goals)} reaches per mode; {modes[0]}: {a['reach_time_s']:.2f} s, "
          f"{a['path_length_m']:.3f} m vs none: {b['reach_time_s']:.2f} s, {b['path_length_m']:.3f} m "
          f"({time.perf_counter() - t0:.1f} s); run log {log.dir}")  # fmt: skip
    return 0
