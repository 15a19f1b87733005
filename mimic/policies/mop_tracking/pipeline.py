"""Method 1 end to end: human video → tracked mop positions → robot waypoints → IK → UR10e run.

1. :func:`track_human` — the human third-person frames of one dataset episode; the yellow box's
   corners by colour (or given); the orthographic warp; MIL tracking of the mop head; its box
   coordinates ``(u, v)`` per frame (thesis §4.2.1).
2. :func:`waypoints_world` — ``(u, v)`` in the robot's own yellow box: ``x = BOX_NEAR_X_M + u``,
   ``y = v`` (world frame of the robot scene, m).
3. :func:`~mimic.policies.mop_tracking.ik.solve_waypoints` — the joint trajectory.
4. :func:`execute` — the UR10e follows it, one waypoint per video frame (30 Hz), after the lead-in
   from the home posture to the first waypoint that every mop run shares
   (:mod:`mimic.robots.ur10e_start`); the robot's third-person video and its simulated mop-head
   positions are recorded for evaluation, frame t paired with human frame t.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from mimic.data.io import read_info, repo_id_for
from mimic.errors import DatasetError, EpisodeIndexError
from mimic.policies.mop_tracking.ik import solve_waypoints
from mimic.robots.render_env import setup_rendering
from mimic.robots.ur10e_models import scene_xml
from mimic.robots.ur10e_mop import UR10eMopAdapter
from mimic.robots.ur10e_scene import BOX_CORNERS_WORLD_M, BOX_NEAR_X_M, HOME_Q_RAD
from mimic.robots.ur10e_start import LEAD_IN_S, lead_in
from mimic.vision.track import find_mop_box, track_mil
from mimic.vision.warp import (
    CORNER_UV_RIGHT_SIDE_CAMERA,
    BoxWarp,
    detect_box_corners,
    make_warp,
    project_points,
)

THIRD = "observation.images.third_person"
ENV = "observation.environment_state"


@dataclass(frozen=True)
class HumanTrack:
    frames: np.ndarray  # (T, H, W, 3) third-person frames of the episode
    corners_px: np.ndarray  # (4, 2) box corners in the image (bottom-left, bottom-right, top-right, top-left)
    corner_uv: np.ndarray  # (4, 2) their box coordinates (m)
    uv_m: np.ndarray  # (T, 2) tracked mop head, box frame (m)
    ok: np.ndarray  # (T,) tracker success per frame
    truth_uv_m: np.ndarray  # (T, 2) ground truth (NaN for real footage): evaluation only
    task: str
    fps: int


@dataclass(frozen=True)
class RobotRun:
    frames: np.ndarray  # (T, S, S, 3) robot third-person video
    mop_head_world_m: np.ndarray  # (T, 3) simulated mop head (pad bottom centre)
    q_rad: np.ndarray  # (T, 6) achieved joints
    q_target_rad: np.ndarray  # (T, 6) commanded targets
    contact_n: np.ndarray  # (T,) pad normal force
    link_poses: list[dict[str, tuple[np.ndarray, np.ndarray]]] | None = None  # per frame, for the viewer


def load_episode(root: Path, episode: int) -> tuple[np.ndarray, np.ndarray, str, int]:
    """Third-person frames ``(T, H, W, 3)``, environment state ``(T, 3)`` (NaN without ground
    truth), task and fps of an episode.

    Reads LeRobot's metadata and decodes the episode's video span sequentially with OpenCV
    (much faster on 2 cores than per-timestamp seeking).
    """
    import cv2
    import pyarrow.parquet as pq
    from lerobot.datasets.dataset_metadata import LeRobotDatasetMetadata

    n_eps = int(read_info(root)["total_episodes"])
    if not 0 <= episode < n_eps:
        raise EpisodeIndexError(episode, n_eps, root)
    meta = LeRobotDatasetMetadata(repo_id_for(root), root=root)
    if THIRD not in meta.video_keys:
        raise DatasetError(f"{root} has no {THIRD!r} video; is it a mop-video dataset?")
    ep = meta.episodes[episode]
    n, fps = int(ep["length"]), int(meta.fps)
    cap = cv2.VideoCapture(str(Path(root) / meta.get_video_file_path(episode, THIRD)))
    cap.set(cv2.CAP_PROP_POS_FRAMES, round(float(ep[f"videos/{THIRD}/from_timestamp"]) * fps))
    frames = []
    for _ in range(n):
        ok, bgr = cap.read()
        if not ok:
            break
        frames.append(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
    cap.release()
    if len(frames) != n:
        raise DatasetError(f"{root} episode {episode}: decoded {len(frames)} of {n} third-person frames")
    env = np.full((n, 3), np.nan)  # real footage: no ground truth
    if ENV in meta.features:
        table = pq.read_table(Path(root) / meta.get_data_file_path(episode), columns=["episode_index", ENV])
        rows = np.flatnonzero(table.column("episode_index").to_numpy() == episode)
        env = np.array(table.column(ENV).take(rows).to_pylist(), dtype=float).reshape(-1, 3)
    return np.array(frames), env, str(ep["tasks"][0]), fps


def track_human(
    root: Path,
    episode: int,
    *,
    corners_px: np.ndarray | None = None,
    corner_uv: npt.ArrayLike | None = None,
    init_box: tuple[int, int, int, int] | None = None,
    px_per_m: float = 100.0,
) -> HumanTrack:
    """Track the mop head through one episode's third-person video (see the module doc)."""

    frames, env, task, fps = load_episode(root, episode)
    corners = (
        detect_box_corners(list(frames), f"{root} episode {episode}")
        if corners_px is None
        else np.asarray(corners_px, float)
    )
    warp = make_warp(corners, CORNER_UV_RIGHT_SIDE_CAMERA if corner_uv is None else corner_uv, px_per_m)
    ortho = [warp.warp(f) for f in frames]
    box = init_box or find_mop_box(ortho[0])
    centres, ok = track_mil(ortho, box)
    return HumanTrack(frames, corners, warp.corner_uv, warp.ortho_to_uv(centres), ok, env[:, :2], task, fps)


def smooth_path(uv_m: np.ndarray, sigma_s: float, fps: float) -> np.ndarray:
    """Zero-phase Gaussian low-pass of a tracked path ``(T, 2)``; ``sigma_s`` (s) = 0 returns it unchanged.

    Not in the thesis (its waypoints were the raw tracker output): an option that separates the
    tracker's frame-to-frame jitter (~3 cm/frame at 128 px, faster than the UR10e's joints allow)
    from the human's motion (strokes of ~1 s). ``sigma_s = 0.05`` keeps what is slower than ~3 Hz.
    """
    uv = np.asarray(uv_m, dtype=float)
    if sigma_s < 0:
        raise ValueError(f"sigma_s must be >= 0, got {sigma_s}")
    if sigma_s == 0 or len(uv) < 2:
        return uv.copy()
    from scipy.ndimage import gaussian_filter1d

    return gaussian_filter1d(uv, sigma=sigma_s * fps, axis=0, mode="nearest")


def waypoints_world(uv_m: np.ndarray) -> np.ndarray:
    """Box coordinates ``(T, 2)`` → robot-scene world ``(x, y)`` (T, 2) in m."""

    uv = np.asarray(uv_m, dtype=float)
    return np.stack([BOX_NEAR_X_M + uv[:, 0], uv[:, 1]], axis=1)


def world_to_uv(xy_world_m: np.ndarray) -> np.ndarray:

    xy = np.asarray(xy_world_m, dtype=float)
    return np.stack([xy[..., 0] - BOX_NEAR_X_M, xy[..., 1]], axis=-1)


def execute(
    q_traj_rad: np.ndarray,
    *,
    size: int = 128,
    lead_in_s: float = LEAD_IN_S,
    robot: UR10eMopAdapter | None = None,
    camera: str = "third_person",
) -> RobotRun:
    """Run the UR10e through ``q_traj_rad`` (T, 6) at 30 Hz; record its ``camera`` video (default:
    the third-person one Table VII scores; ``first_person`` for the TCN's robot view).

    One start and one clock (:mod:`mimic.robots.ur10e_start`, docs/mop.md): the robot is led in from
    home to ``q_traj_rad[0]`` for ``lead_in_s`` (not recorded); frame 0 is the state at the end of the
    lead-in, and frame ``t`` the state after the control step that commanded ``q_traj_rad[t]`` — the
    target of a step is the pose wanted at its end, so robot frame ``t`` pairs with human frame ``t``.
    """

    own = robot is None
    r = robot if robot is not None else UR10eMopAdapter()
    try:
        obs = lead_in(r, q_traj_rad[0], lead_in_s)
        frames, heads, qs, forces = [], [], [], []
        for t, q in enumerate(q_traj_rad):
            if t > 0:
                obs = r.apply_joint_targets(q)
            frames.append(r.render(camera, size, size))
            heads.append(obs["mop_head_pos"])
            qs.append(obs["q_rad"])
            forces.append(obs["mop_contact_force_n"][0])
        return RobotRun(
            np.array(frames), np.array(heads), np.array(qs), np.asarray(q_traj_rad), np.array(forces)
        )
    finally:
        if own:
            r.close()


def first_pose(root: Path, episode: int) -> np.ndarray:
    """The take's first joint pose as method 1 sees it: the IK of the mop head found in its first
    frame (the MIL tracker's start box), ``(6,)`` rad — the end of the lead-in of every run of it."""

    frames, _, _, _ = load_episode(root, episode)
    corners = detect_box_corners(list(frames), f"{root} episode {episode}")
    warp = make_warp(corners, CORNER_UV_RIGHT_SIDE_CAMERA, 100.0)
    x, y, w, h = find_mop_box(warp.warp(frames[0]))
    uv = warp.ortho_to_uv(np.array([[x + w / 2, y + h / 2]]))
    return solve_waypoints(waypoints_world(uv), HOME_Q_RAD).q_rad[0]


def robot_box_warp(size: int, px_per_m: float = 100.0) -> BoxWarp:
    """The robot scene's third-person image → box warp, from the camera's exact projection."""

    setup_rendering()
    import mujoco

    model = mujoco.MjModel.from_xml_string(scene_xml())
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    px = project_points(model, data, "third_person", BOX_CORNERS_WORLD_M, size, size)
    return make_warp(px, world_to_uv(BOX_CORNERS_WORLD_M[:, :2]), px_per_m)
