"""``mimic replay DIR --episode K``: replay a recorded episode on the simulated robot.

``--mode kinematic`` writes the recorded joint positions and recomputes the poses (fast, exact);
``--mode dynamic`` (default) restores the episode's recorded initial simulator state and steps the
physics with the recorded joint targets. Every frame is compared with the recorded state (joint
RMS in rad, end-effector position in mm; max and mean are reported) and logged to the run log:
link poses of the robot (with its collision geometry, logged once), joint plots commanded vs
achieved, the divergence, and the ``--camera`` image rendered from the replay.

A dataset that ``mimic dataset validate`` rejects (NaN values, an edited ``fps``, missing files) is
refused before anything is replayed, with validate's problems (exit status 2).

Exit status: 0 when ``max joint RMS <= --threshold-joint-rad`` (default 0.01 rad) and ``max
end-effector error <= --threshold-eef-mm`` (default 10 mm), 1 otherwise. Replaying on the same
model and MuJoCo build is deterministic (divergence ~0); the thresholds leave room for another
MuJoCo build or platform (last-bit differences grow chaotically through contacts), and flag a
dataset whose states the recorded actions do not reproduce (another controller, another model).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from mimic.data.io import episode_frames, episode_video_frames, read_info
from mimic.data.spec import DatasetSpec, read_episode_meta, read_spec
from mimic.data.validate import check_dataset
from mimic.errors import DatasetError, EpisodeIndexError, UnknownNameError
from mimic.plugins import ROBOTS
from mimic.robots.adapter import RobotAdapter
from mimic.robots.baxter_scene import ROBOT_PREFIX
from mimic.robots.replay import StepHook, divergence, replay_dynamic, replay_kinematic
from mimic.robots.rerun_geometry import log_collision_geometry
from mimic.runlog import RunLog
from mimic.runlog.blueprints import replay_blueprint

LIMIT_TOL_RAD = 1e-6  # slack of the joint-limit check (float32 storage of on-limit targets)


def add_arguments(parser: argparse.ArgumentParser, argv: Sequence[str]) -> None:
    parser.add_argument("dir", type=Path, help="dataset folder (a LeRobot dataset written by mimic)")
    parser.add_argument("--episode", type=int, required=True, help="episode index to replay")
    parser.add_argument(
        "--mode", choices=("kinematic", "dynamic"), default="dynamic", help="default: dynamic"
    )
    parser.add_argument("--camera", default=None, help="render this camera from the replay into the run log")
    parser.add_argument(
        "--threshold-joint-rad", type=float, default=0.01, help="max joint RMS divergence (rad)"
    )
    parser.add_argument(
        "--threshold-eef-mm", type=float, default=10.0, help="max end-effector divergence (mm)"
    )
    parser.add_argument(
        "--clamp", action="store_true", help="clamp actions outside the joint limits (with a warning)"
    )
    parser.add_argument(
        "--allow-model-mismatch",
        action="store_true",
        help="replay even if the dataset's model XML hash differs from this model's",
    )


@dataclass
class Episode:
    """What a replay needs from one dataset episode (arrays frame-first)."""

    q_rad: np.ndarray  # (T, n) recorded joint positions
    actions: np.ndarray | None  # (T, n) recorded joint targets
    eef: dict[str, np.ndarray]  # {arm: (T, 7)} recorded end-effector poses
    initial_state: np.ndarray | None  # recorded simulator state at the episode start
    fps: int
    meta: dict[str, Any]  # the dataset spec's meta (adapter serialize() + recipe)


def _names_problem(spec: DatasetSpec, key: str, expected: list[str]) -> str | None:
    got = spec.names(key)
    if got != expected:
        return f"feature {key!r} has names {got[:3]}...; this robot needs {expected[:3]}... ({len(expected)} values)"
    return None


def read_replay_spec(root: Path, k: int) -> DatasetSpec:
    """The spec of ``root`` if episode ``k`` of it can be replayed on a registered robot."""
    info = read_info(root)
    spec = read_spec(root)
    if spec is None:
        raise DatasetError(
            f"{root}: meta/mimic.json is missing; replay needs the robot and simulator metadata mimic "
            f"stores (`mimic dataset repair {root}` rebuilds it after a stock LeRobot edit)"
        )
    if spec.robot is None:
        raise DatasetError(
            f"{root} is a {spec.kind!r} dataset recorded without a simulated robot, so there is nothing "
            f"to replay it on; mimic replay replays datasets recorded on: {', '.join(ROBOTS.names())}"
        )
    if spec.robot not in ROBOTS:
        raise UnknownNameError("robot", str(spec.robot), ROBOTS.names())
    n = int(info.get("total_episodes", 0))
    if not 0 <= k < n:
        raise EpisodeIndexError(k, n, root)
    return spec


def load_episode(root: Path, k: int, mode: str, adapter: RobotAdapter) -> Episode:
    """Read and check episode ``k`` of ``root``: every missing feature or metadata in one error."""
    spec = read_replay_spec(root, k)
    joint_names, effectors = list(adapter.joint_names), adapter.end_effectors
    needed = ["observation.state", *[f"observation.eef.{a}" for a in effectors]] + (
        ["action"] if mode == "dynamic" else []
    )
    problems = [f"feature {key!r} is missing" for key in needed if key not in spec.features]
    q_names = [f"{n}.pos" for n in joint_names]
    if "observation.state" in spec.features and spec.names("observation.state")[: len(q_names)] != q_names:
        problems.append(
            f"feature 'observation.state' does not start with the joint positions {q_names[0]}..{q_names[-1]}"
        )
    if "action" in spec.features and mode == "dynamic":
        problems.append(_names_problem(spec, "action", joint_names) or "")
    joint_actions = "action" in spec.features and spec.names("action") == joint_names
    metas = {m.get("episode_index"): m for m in read_episode_meta(root)}
    init = metas.get(k, {}).get("initial_state")
    if mode == "dynamic" and init is None:
        problems.append(
            f"episode {k} has no initial_state in meta/mimic_episodes.jsonl (needed for --mode dynamic)"
        )
    problems = [p for p in problems if p]
    if problems:
        raise DatasetError(f"{root} cannot be replayed ({mode}): " + "; ".join(problems))
    cols = episode_frames(root, k)
    n = len(joint_names)
    return Episode(
        q_rad=cols["observation.state"][:, :n].astype(float),
        # joint-target actions only (a pick-place action also holds the gripper: replayed kinematically)
        actions=cols["action"].astype(float) if "action" in cols and joint_actions else None,
        eef={a: cols[f"observation.eef.{a}"].astype(float) for a in effectors},
        initial_state=None if init is None else np.asarray(init, dtype=float),
        fps=spec.fps,
        meta=spec.meta,
    )


def check_actions(
    actions: np.ndarray, lower: np.ndarray, upper: np.ndarray, names: Sequence[str], clamp: bool, where: str
) -> tuple[np.ndarray, int]:
    """Refuse (or with ``clamp`` clip) actions outside ``[lower, upper]``; return (actions, n clipped).

    ``LIMIT_TOL_RAD`` (1e-6 rad) of slack absorbs float32 storage of targets that sit exactly on a limit.
    """
    bad = (actions < lower - LIMIT_TOL_RAD) | (actions > upper + LIMIT_TOL_RAD)
    if not bad.any():
        return np.clip(actions, lower, upper), 0
    t, j = map(int, np.argwhere(bad)[0])
    msg = (
        f"{where}: {int(bad.sum())} action value(s) outside the joint limits, first at frame {t} "
        f"{names[j]} = {actions[t, j]:.4f} rad (limits [{lower[j]:.4f}, {upper[j]:.4f}])"
    )
    if not clamp:
        raise DatasetError(msg + "; pass --clamp to clip them")
    print(f"mimic replay: warning: {msg}; clamped", file=sys.stderr)
    return np.clip(actions, lower, upper), int(bad.sum())


MODEL_HASH_KEYS = ("model_xml_sha256", "model_sha256_16")  # what serialize() calls the model's hash


def make_adapter(spec: DatasetSpec, camera: str | None, allow_mismatch: bool, where: str) -> RobotAdapter:
    """The adapter of the dataset's robot, built from its stored ``serialize()`` metadata."""
    cls = ROBOTS.load(str(spec.robot))
    adapter: RobotAdapter = cls.from_serialized(spec.meta)
    if camera is not None and camera not in adapter.cameras():
        adapter.close()
        raise UnknownNameError("camera", camera, adapter.cameras())
    ours = adapter.serialize()
    for key in MODEL_HASH_KEYS:
        recorded = spec.meta.get(key)
        if recorded and key in ours and recorded != ours[key] and not allow_mismatch:
            adapter.close()
            raise DatasetError(
                f"{where} was recorded with another {spec.robot} model ({key} {recorded[:12]}..., this model "
                f"{ours[key][:12]}...; robosuite {spec.meta.get('robosuite_version', spec.meta.get('robosuite'))} "
                f"vs {ours.get('robosuite_version', ours.get('robosuite'))}); pass --allow-model-mismatch to replay anyway"
            )
    return adapter


def _logger(
    log: RunLog, adapter: RobotAdapter, ep: Episode, camera: str | None, recorded: np.ndarray | None
) -> StepHook:
    """The per-frame logging hook: link poses, joints commanded vs achieved, error, camera images."""
    names = list(adapter.joint_names)

    def hook(t: int, q: np.ndarray, q_cmd: np.ndarray | None) -> None:
        log.set_time(frame=t, sim_time=t / ep.fps)
        log.poses("world/robot", *adapter.link_pose_arrays())
        commanded = q_cmd if q_cmd is not None else (None if ep.actions is None else ep.actions[t])
        log.joints("robot/joints", names, commanded=commanded, achieved=q)
        log.scalars("replay/joint_error_rad", float(np.sqrt(np.mean((q - ep.q_rad[t]) ** 2))))
        if camera is not None:
            log.image(f"camera/{camera}", adapter.render(camera))
            if recorded is not None and t < len(recorded):
                log.image(f"camera/{camera}_recorded", recorded[t])

    return hook


def _recorded_video(root: Path, k: int, camera: str | None) -> np.ndarray | None:
    """The episode's recorded frames of ``camera`` (T, H, W, 3) when the dataset has that camera."""
    key = f"observation.images.{camera}"
    spec = read_spec(root)
    if camera is None or spec is None or key not in spec.features:
        return None
    return episode_video_frames(root, k, key)


def replay(args: argparse.Namespace, log: RunLog) -> dict[str, float]:
    """Run the replay described by ``args`` into ``log``; return the divergence summary."""
    root: Path = args.dir
    spec = read_replay_spec(root, args.episode)
    adapter = make_adapter(spec, args.camera, args.allow_model_mismatch, str(root))
    try:
        return _replay(args, log, adapter)
    finally:
        adapter.close()


def _replay(args: argparse.Namespace, log: RunLog, adapter: RobotAdapter) -> dict[str, float]:
    root: Path = args.dir
    names = list(adapter.joint_names)
    ep = load_episode(root, args.episode, args.mode, adapter)
    clipped = 0
    if ep.actions is not None:
        lo, hi = adapter.joint_limits()
        ep.actions, clipped = check_actions(
            ep.actions, lo, hi, names, args.clamp, f"{root} episode {args.episode}"
        )
    adapter.reset()  # a defined state before anything reads it (replay then sets or restores its own)
    _log_static(log, adapter, args.camera)
    recorded = _recorded_video(root, args.episode, args.camera)
    bar = tqdm(total=len(ep.q_rad), desc=f"replay {args.mode}", unit="frame", leave=False)
    inner = _logger(log, adapter, ep, args.camera, recorded)

    def hook(t: int, q: np.ndarray, q_cmd: np.ndarray | None) -> None:
        inner(t, q, q_cmd)
        bar.update()

    effectors = tuple(ep.eef)
    if args.mode == "kinematic":
        eef = replay_kinematic(adapter, ep.q_rad, effectors, hook)
        q = ep.q_rad
    else:
        if ep.initial_state is None or ep.actions is None:  # load_episode refuses this for dynamic
            raise DatasetError(f"{root} episode {args.episode}: no initial_state or action to replay")
        q, eef = replay_dynamic(adapter, ep.initial_state, ep.actions, effectors, hook)
    bar.close()
    div = divergence(q, ep.q_rad, eef, ep.eef)
    for t in range(len(q)):
        log.set_time(frame=t, sim_time=t / ep.fps)
        log.scalars("replay/divergence", {"joint_rms_rad": div.joint_rms_rad[t], "eef_mm": div.eef_mm[t]})
    return {**div.summary(), "frames": len(q), "clamped_values": clipped}


def _log_static(log: RunLog, adapter: RobotAdapter, camera: str | None) -> None:
    links = set(adapter.link_poses())
    prefix = "" if any(n.startswith(ROBOT_PREFIX) for n in links) else ROBOT_PREFIX
    log_collision_geometry(log.rec, adapter.model, "world/robot", prefix, bodies=links)
    cams = [f"camera/{camera}", f"camera/{camera}_recorded"] if camera else []
    log.send_blueprint(replay_blueprint(cameras=cams, joint_groups=["robot/joints", "replay/divergence"]))


def refuse_invalid(root: Path) -> None:
    """Replay only what ``mimic dataset validate`` accepts: its problems otherwise, as one error."""
    report = check_dataset(root, load=False)
    if report.fatal:
        raise DatasetError(report.problems[0])
    if report.problems:
        lines = "\n".join(f"  - {p}" for p in report.problems)
        raise DatasetError(
            f"{root} does not validate, so a replay of it would compare against broken data "
            f"({len(report.problems)} problem(s)):\n{lines}\n`mimic dataset validate {root}` says the same; "
            f"`mimic dataset repair {root}` restores a crashed dataset"
        )


def run(args: argparse.Namespace) -> int:
    refuse_invalid(args.dir)
    config = {k: str(v) if isinstance(v, Path) else v for k, v in vars(args).items() if not k.startswith("_")}
    with RunLog("replay", config=config) as log:
        s = replay(args, log)
        ok = s["joint_rms_rad_max"] <= args.threshold_joint_rad and s["eef_mm_max"] <= args.threshold_eef_mm
        log.summary(
            **s,
            passed=ok,
            threshold_joint_rad=args.threshold_joint_rad,
            threshold_eef_mm=args.threshold_eef_mm,
        )
    verdict = "within" if ok else "PAST"
    print(
        f"replay {args.mode} of {args.dir} episode {args.episode}: {s['frames']} frames, joint RMS max "
        f"{s['joint_rms_rad_max']:.3g} rad (mean {s['joint_rms_rad_mean']:.3g}), end effector max "
        f"{s['eef_mm_max']:.3g} mm (mean {s['eef_mm_mean']:.3g}) — {verdict} thresholds "
        f"({args.threshold_joint_rad} rad, {args.threshold_eef_mm} mm); run log {log.dir}"
    )
    return 0 if ok else 1
