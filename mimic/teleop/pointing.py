"""`mimic teleop pointing --assist MODE... --predictor DIR`: goal-predictive assisted teleop.

The thesis's stated future work (§3.6): the simulated Kinect operator of ``mimic record pointing``
teleoperates Baxter through the linear-regression correspondence, while a trained inverse-LQR
:class:`~mimic.policies.goal_ioc.predictor.GoalPredictor` updates the goal posterior every frame
(online: the remaining time is marginalised) and the assistance blends the joint command toward
the predicted goal (Schultz et al.: ``step``, ``sigmoid``), by a factor that rises with the
predictor's confidence (Dragan & Srinivasa's arbitration: ``arbitration``), or toward every goal
weighted by its capped posterior (after Javdani et al.: ``posterior``); see
:mod:`mimic.sources.pointing_sim`. Each operator × goal × repeat reach is run with every chosen
assistance and without it (same operator, same random seed: paired). The simulated operator does
not know the assistance is there: it keeps its own plan and corrects only from the hand it sees.

The robot is the Baxter robot adapter (:class:`~mimic.robots.baxter.BaxterAdapter`, robosuite's
MJCF in MuJoCo) on its kinematic path: Baxter's joint position controller is modelled as a
first-order lag (as in ``mimic record pointing``), the adapter is set to the achieved joints every
frame and the hand position is MuJoCo's, mapped from the world into the robot base frame.

Reported with percentile-bootstrap 95 % intervals over reaches: mean reach time, path length and
the share of reaches that reached the ball, and the paired difference assisted − unassisted.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from collections.abc import Sequence
from pathlib import Path
from typing import cast

import numpy as np
from threadpoolctl import threadpool_limits

from mimic.errors import CheckpointError, ConfigError
from mimic.policies.goal_ioc.policy import GoalIOCPolicy
from mimic.policies.goal_ioc.predictor import GoalPredictor
from mimic.robots.baxter import BaxterAdapter
from mimic.runlog import RunLog
from mimic.sources.pointing import PointingConfig, PointingSource
from mimic.sources.pointing_sim import ASSIST_MODES, simulate_episode


def add_arguments(parser: argparse.ArgumentParser, argv: Sequence[str]) -> None:
    parser.add_argument("--predictor", type=Path, required=True, help="goal-ioc checkpoint folder")
    parser.add_argument(
        "--assist", choices=ASSIST_MODES, nargs="+", default=["step"],
        help="assistance mode(s), each measured against none on the same reaches (default step)",
    )  # fmt: skip
    parser.add_argument("--operators", type=int, default=6, help="simulated operators (default 6)")
    parser.add_argument(
        "--repeats", type=int, default=3, help="reaches per operator and ball (default 3: 30 per operator)"
    )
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
        help="one nominal horizon in frames instead of marginalising over the checkpoint's length prior",
    )


class BaxterHand:
    """Hand position (3, m, robot base frame) of the right arm at joints ``q_arm`` (7, rad), by the adapter."""

    def __init__(self) -> None:
        from scipy.spatial.transform import Rotation

        self.robot = BaxterAdapter("empty")
        self.robot.reset()
        self.q = self.robot.joint_positions()  # (14,) right arm first (baxter_model.ARMS)
        t, quat = self.robot.base_transform()
        self.t_world_base, self.R_world_base = t, Rotation.from_quat(quat).as_matrix()

    def __call__(self, q_arm: np.ndarray) -> np.ndarray:
        self.q[:7] = q_arm
        self.robot.set_joint_positions(self.q)
        p_world = self.robot.eef_pose("right")[0]
        return self.R_world_base.T @ (p_world - self.t_world_base)


def run_reaches(
    model: object,
    mode: str,
    operators: int,
    layout: str,
    seed: int,
    horizon: int | None,
    log: object = None,
    threshold: float | None = None,
    hand: BaxterHand | None = None,
    repeats: int = 1,
) -> list[dict]:
    """``repeats`` reaches per operator × goal with assistance ``mode``; per-reach results."""
    from tqdm import tqdm

    src = PointingSource(PointingConfig(layout_seed=seed, operators=operators))
    goals, q_goals = src.layouts[layout], src.goal_joints[layout]
    pred = GoalPredictor(model, goals, horizon)  # type: ignore[arg-type]
    results = []
    cfg = src.config
    assist = cfg.assist
    if threshold is not None:
        assist = dataclasses.replace(assist, step_threshold=threshold, sigmoid_centre=threshold)
    for k in tqdm(
        range(operators * len(goals) * repeats), desc=f"teleop pointing ({mode})", unit="reach",
        dynamic_ncols=True,
    ):  # fmt: skip
        op, g = divmod(k // repeats, len(goals))
        pred.reset()
        ep = simulate_episode(
            src.operator(op), src.correspondence, goals, g, q_goals, mode, np.random.default_rng([seed, k]),
            fps=cfg.fps, reach_tol_m=cfg.reach_tol_m, max_s=cfg.max_s, assist=assist, smoothing=cfg.smoothing,
            predictor=pred, hand=hand,
        )  # fmt: skip
        path = float(np.linalg.norm(np.diff(ep.eef_pos, axis=0), axis=1).sum())
        results.append({"operator": op, "goal": g, "reached": ep.reached, "time_s": len(ep.eef_pos) / cfg.fps,
                        "path_m": path, "corrections": ep.corrections})  # fmt: skip
        if log is not None:
            log.set_time(frame=k)  # type: ignore[attr-defined]
            log.line_strip(f"world/{mode}/path", ep.eef_pos)  # type: ignore[attr-defined]
            log.scalars(f"teleop/{mode}", {"time_s": results[-1]["time_s"], "path_m": path})  # type: ignore[attr-defined]
    return results


KEYS = {
    "reach_time_s": "time_s",
    "path_length_m": "path_m",
    "success": "reached",
    "corrections": "corrections",
}


def summarise(results: list[dict], seed: int = 0, n_boot: int = 2000) -> dict[str, float | list[float]]:
    """Means over reaches and their bootstrap 95 % intervals (``<key>_ci``)."""
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(results), (n_boot, len(results)))
    out: dict[str, float | list[float]] = {}
    for key, field in KEYS.items():
        v = np.array([float(r[field]) for r in results])
        out[key] = float(v.mean())
        out[f"{key}_ci"] = np.percentile(v[idx].mean(1), [2.5, 97.5]).tolist()
    return out


def paired_difference(
    a: list[dict], b: list[dict], seed: int = 0, n_boot: int = 2000
) -> dict[str, list[float]]:
    """``a − b`` per reach (same operator, goal and seed): mean and 95 % interval of time and reach rate."""
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(a), (n_boot, len(a)))
    out = {}
    for key, field in (("reach_time_s", "time_s"), ("success", "reached")):
        d = np.array([float(x[field]) - float(y[field]) for x, y in zip(a, b, strict=True)])
        out[key] = [float(d.mean()), *np.percentile(d[idx].mean(1), [2.5, 97.5]).tolist()]
    return out


def run(args: argparse.Namespace) -> int:
    with threadpool_limits(limits=1):  # small matrices: BLAS threads only contend
        return _run(args)


def _check_options(args: argparse.Namespace) -> None:
    """A clear error for bad sizes, before the checkpoint is read."""
    if args.operators < 1:
        raise ConfigError(f"--operators must be >= 1, got {args.operators}")
    if args.repeats < 1:
        raise ConfigError(f"--repeats must be >= 1, got {args.repeats}")
    if args.threshold is not None and not 0 < args.threshold < 1:
        raise ConfigError(f"--threshold must be in (0, 1), got {args.threshold}")


def _check_modes(args: argparse.Namespace, model: object) -> list[str]:
    """The modes to run (the chosen ones, then ``none``); assistance needs the predictor's goal layout."""
    modes = [m for m in dict.fromkeys(args.assist) if m != "none"]
    if modes and not getattr(model, "goal_layouts", None):
        raise CheckpointError(
            f"{args.predictor}: assistance mode {modes[0]!r} needs a predictor trained on a ball layout, but "
            "this checkpoint has no goal layout (its training goals changed from trajectory to trajectory, "
            "e.g. CAD-120, or it predates goal layouts); train one on a pointing dataset "
            "(mimic train goal-ioc --dataset <pointing dataset>) or use --assist none"
        )
    return [*modes, "none"]


def _run(args: argparse.Namespace) -> int:
    _check_options(args)
    model = GoalIOCPolicy.from_pretrained(args.predictor).model
    modes = _check_modes(args, model)
    t0 = time.perf_counter()
    config = {
        "predictor": str(args.predictor),
        "assist": modes[:-1],
        "operators": args.operators,
        "repeats": args.repeats,
        "layout": args.layout,
    }
    with RunLog("teleop-pointing", config=config, seed=args.seed) as log:
        goals = PointingSource(PointingConfig(layout_seed=args.seed, operators=args.operators)).layouts[
            args.layout
        ]
        log.points("world/goals", goals, radii=np.full(len(goals), 0.04))
        hand = BaxterHand()
        runs = {
            m: run_reaches(model, m, args.operators, args.layout, args.seed, args.horizon, log, args.threshold, hand,
                           args.repeats)
            for m in modes
        }  # fmt: skip
        stats = {m: summarise(r, args.seed) for m, r in runs.items()}
        diffs = {m: paired_difference(runs[m], runs["none"], args.seed) for m in modes[:-1]}
        log.summary(**{f"{m}_{k}": v for m, s in stats.items() for k, v in s.items()}, robot="baxter adapter",
                    paired=diffs)  # fmt: skip
    _print_table(stats, diffs)
    n = args.operators * len(goals) * args.repeats
    print(f"teleop pointing (Baxter robot adapter, kinematic path): {n} reaches per mode, modes "
          f"{', '.join(modes)} ({time.perf_counter() - t0:.1f} s); run log {log.dir}")  # fmt: skip
    return 0


def _print_table(stats: dict[str, dict], diffs: dict[str, dict[str, list[float]]]) -> None:
    print("| assistance | reach time (s) | path length (m) | reached | corrections |")
    print("|---|---|---|---|---|")
    for m, s in stats.items():
        ci = {k: cast(list[float], s[f"{k}_ci"]) for k in KEYS}
        print(f"| {m} | {s['reach_time_s']:.2f} [{ci['reach_time_s'][0]:.2f}, {ci['reach_time_s'][1]:.2f}] | "
              f"{s['path_length_m']:.3f} [{ci['path_length_m'][0]:.3f}, {ci['path_length_m'][1]:.3f}] | "
              f"{100 * s['success']:.0f} % [{100 * ci['success'][0]:.0f}, {100 * ci['success'][1]:.0f}] | "
              f"{s['corrections']:.2f} |")  # fmt: skip
    for m, diff in diffs.items():
        t, r = diff["reach_time_s"], diff["success"]
        verdict = "faster" if t[2] < 0 else "slower" if t[1] > 0 else "a tie in time"
        print(f"paired {m} − none: reach time {t[0]:+.2f} s [{t[1]:+.2f}, {t[2]:+.2f}] ({verdict}), "
              f"reached {100 * r[0]:+.1f} points [{100 * r[1]:+.1f}, {100 * r[2]:+.1f}] (95 % bootstrap over reaches)")  # fmt: skip
