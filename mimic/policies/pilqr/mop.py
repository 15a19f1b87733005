"""The mopping task for PILQR: the UR10e + mop simulator seen through the TCN, and its torchrl env.

State (thesis §4.2.2.2; layout :class:`~mimic.policies.pilqr.cost.MopState`):
``x_t = [q_t (6, rad), qd_t (6, rad/s), w_t (32: TCN embedding of the robot's first-person frame),
z_t (1, m: the mop pad's height)]``. Action ``u_t`` = the six joint targets (rad), one per control
step of ``1 / control_hz`` s (:meth:`UR10eMopAdapter.apply_joint_targets`).

The human side of the cost is ``v_t``: the TCN embeddings of the human's third-person video at the
control rate (:func:`human_embeddings`).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mimic.data.io import episode_frames, episode_video_frames, load_dataset
from mimic.data.spec import read_episode_meta
from mimic.errors import DatasetError
from mimic.policies.pilqr.cost import MopState
from mimic.policies.pilqr.envs import StepEnv
from mimic.policies.tcn.data import THIRD
from mimic.policies.tcn.embed import embed_frames, load_tcn, tcn_config
from mimic.robots.ur10e_mop import UR10eMopAdapter
from mimic.robots.ur10e_scene import HOME_Q_RAD
from mimic.robots.ur10e_start import start_q_or_home, start_state

LAYOUT = MopState(n_joints=6, embed_dim=32)


class MopSim:
    """UR10e + mop stepped at ``control_hz``; every state carries the TCN embedding of the first-person view.

    ``timing`` accumulates seconds spent in physics (``physics``) and in rendering + embedding
    (``render``) since construction. Every rollout starts where every mop run of the take starts:
    after the lead-in from home to ``start_q`` (the take's first pose; None: home), step 0 is the
    state at its end (:mod:`mimic.robots.ur10e_start`).
    """

    def __init__(self, tcn_dir: str | Path, control_hz: float, image_size: int, start_q: Any = None) -> None:
        import torch

        torch.set_num_threads(1)
        self.robot = UR10eMopAdapter(control_freq_hz=control_hz)
        self.start_q = start_q_or_home(start_q)
        self._start = start_state(self.start_q)
        self.tcn = load_tcn(tcn_dir, image_size=image_size)  # the TCN must embed frames of this size
        self.image_size = image_size
        self.timing = {"physics": 0.0, "render": 0.0}
        self.steps = 0

    def set_start(self, start_q: Any) -> None:
        """Start later rollouts after the lead-in to ``start_q`` (None: home)."""
        self.start_q = start_q_or_home(start_q)
        self._start = start_state(self.start_q)

    @property
    def q_home(self) -> np.ndarray:

        return HOME_Q_RAD.copy()

    def _state(self, obs: dict[str, np.ndarray]) -> np.ndarray:

        t0 = time.perf_counter()
        frame = self.robot.render("first_person", self.image_size, self.image_size)
        w = embed_frames(self.tcn, frame[None])[0]
        self.timing["render"] += time.perf_counter() - t0
        return np.concatenate([obs["q_rad"], obs["qd_rad_s"], w.astype(float), obs["mop_height_m"]])

    def reset(self, rng: np.random.Generator | None = None) -> np.ndarray:
        self.robot.reset()
        return self._state(self.robot.reset_to(self._start))

    def step(self, u: np.ndarray, rng: np.random.Generator | None = None) -> np.ndarray:
        t0 = time.perf_counter()
        obs = self.robot.apply_joint_targets(np.asarray(u, float))
        self.timing["physics"] += time.perf_counter() - t0
        self.steps += 1
        return self._state(obs)

    def close(self) -> None:
        self.robot.close()


@dataclass(frozen=True)
class MopEnvFactory:
    """A picklable constructor of the mop env (torchrl collectors build one per worker process)."""

    tcn_dir: str
    horizon: int
    control_hz: float
    image_size: int
    seed: int = 0  # the env's exploration-noise seed (worker i gets seed + i)
    start_q: tuple[float, ...] | None = None  # the take's first pose (end of the lead-in); None: home

    def with_seed(self, seed: int) -> MopEnvFactory:
        return dataclasses.replace(self, seed=seed)

    def __post_init__(self) -> None:

        tcn_config(self.tcn_dir, image_size=self.image_size)  # refuse a mismatch here, not in a worker

    def __call__(self):  # -> StepEnv

        sim = MopSim(self.tcn_dir, self.control_hz, self.image_size, self.start_q)
        return StepEnv(sim, LAYOUT.dim, LAYOUT.n_joints, self.horizon, seed=self.seed)


@dataclass(frozen=True)
class HumanDemo:
    """The human reference: ``v`` (T, 32) TCN embeddings at the control rate, and where it came from."""

    v: np.ndarray
    episode: int
    demonstrator: str
    task: str
    frame_index: np.ndarray  # source video frame of each step, (T,)
    mop_box_uvz_m: np.ndarray | None = (
        None  # ground-truth mop head (box frame u, v, z) per step, if stored (T, 3)
    )
    meta: dict[str, Any] = field(default_factory=dict)


def pick_human_episode(root: str | Path, task: str, prefer_demonstrators: list[str]) -> int:
    """An episode of ``task``, preferring the TCN's held-out demonstrators (the thesis used the test set)."""

    ds = load_dataset(root)
    metas = read_episode_meta(root)
    names = [str(x) for x in ds.meta.tasks.index]
    candidates = []
    for k in range(int(ds.meta.total_episodes)):
        ti = int(np.asarray(episode_frames(ds, k)["task_index"]).reshape(-1)[0])
        if names[ti] == task:
            person = str(metas[k].get("demonstrator", "")) if k < len(metas) else ""
            candidates.append((person not in prefer_demonstrators, k))
    if not candidates:
        raise DatasetError(f"{root}: no episode with task {task!r} (tasks: {', '.join(names)})")
    return min(candidates)[1]


def human_embeddings(root: str | Path, episode: int, tcn: Any, horizon: int, control_hz: float) -> HumanDemo:
    """Embed episode ``episode``'s third-person video sampled at ``control_hz`` (``horizon`` steps)."""

    ds = load_dataset(root)
    frames = episode_video_frames(ds, episode, THIRD)
    idx = np.round(np.arange(horizon) * ds.meta.fps / control_hz).astype(int)
    if idx[-1] >= len(frames):
        raise DatasetError(
            f"{root}: episode {episode} has {len(frames)} frames ({len(frames) / ds.meta.fps:.1f} s); "
            f"horizon {horizon} at {control_hz} Hz needs {horizon / control_hz:.1f} s"
        )
    cols = episode_frames(ds, episode)
    state = cols.get("observation.environment_state")
    mop = np.asarray(state)[idx, :3].astype(float) if state is not None and np.ndim(state) == 2 else None
    metas = read_episode_meta(root)
    meta = metas[episode] if episode < len(metas) else {}
    names = [str(x) for x in ds.meta.tasks.index]
    task = names[int(np.asarray(cols["task_index"]).reshape(-1)[0])]
    v = embed_frames(tcn, frames[idx]).astype(float)
    return HumanDemo(v, episode, str(meta.get("demonstrator", "")), task, idx, mop, dict(meta))
