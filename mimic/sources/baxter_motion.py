"""``baxter-motion``: smooth random joint-space motions of both Baxter arms, recorded through MuJoCo.

Each episode is a chain of minimum-jerk segments between random via-points (Flash & Hogan 1985):

    q(t) = q_a + (q_b − q_a) · (10 s³ − 15 s⁴ + 6 s⁵),   s = t / T ∈ [0, 1]

Via-points are drawn uniformly in the joint limits shrunk by ``margin_rad`` and pulled toward the
current one until the segment fits in ``max_segment_s`` at the speed limit; a segment's duration
``T = max(min_segment_s, 1.875 ‖Δq‖_∞ / max_speed_rad_s)`` makes its fastest joint peak at
``max_speed_rad_s`` at most (the peak of the profile is ``1.875 Δq / T``). A candidate via-point is rejected when the
straight joint-space path to it brings the robot into contact with itself or the scene (checked at
``collision_checks`` points with MuJoCo's collision detection), so the arms don't bang into each
other or the pedestal. Why this is a realistic stand-in: it is the kind of exploratory "motor
babbling" data a real Baxter would log under its joint position controller (bounded speed,
smooth, collision-free), and every frame comes from the simulator — the *targets* are the
trajectory, the recorded *state* is what the controlled physics achieved.

The features (:mod:`mimic.data.kinds.baxter_motion`): ``observation.state`` = ``[q (14), q̇ (14)]``
observed before action ``t``, ``observation.eef.right|left`` = world poses (7), ``action`` = joint
targets (14), optional ``observation.images.<camera>`` 128x128.
"""

from __future__ import annotations

import argparse
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from mimic.config import load_with_overrides, require, to_dict
from mimic.data.kinds.baxter_motion import ACTION, ARMS, KIND, STATE, TASK, camera_key, eef_key, features
from mimic.data.spec import DatasetSpec
from mimic.robots.baxter import BaxterAdapter
from mimic.robots.render_env import setup_rendering
from mimic.sources.base import DemonstrationSource


@dataclass(frozen=True)
class BaxterMotionConfig:
    """Recipe of a ``baxter-motion`` dataset (``[baxter-motion]`` table of a TOML file)."""

    episode_s: float = 10.0  # episode length (s)
    fps: int = 20  # frames per second = control rate (Hz)
    margin_rad: float = 0.15  # via-points stay this far inside every joint limit (rad)
    max_speed_rad_s: float = 0.8  # peak joint speed of a segment (rad/s)
    min_segment_s: float = 1.0  # shortest segment (s)
    max_segment_s: float = 4.0  # longest segment (s)
    collision_checks: int = 12  # contact checks along each candidate segment
    max_tries: int = 50  # candidate via-points before holding still for one segment
    cameras: tuple[str, ...] = ()  # cameras to render into observation.images.<name>
    image_size: int = 128  # square image side (pixels)

    def __post_init__(self) -> None:
        require(self.episode_s > 0, f"episode_s must be > 0, got {self.episode_s}")
        require(1 <= self.fps <= 500, f"fps must be in 1..500, got {self.fps}")
        require(0 <= self.margin_rad < 0.5, f"margin_rad must be in [0, 0.5), got {self.margin_rad}")
        require(self.max_speed_rad_s > 0, f"max_speed_rad_s must be > 0, got {self.max_speed_rad_s}")
        require(
            0 < self.min_segment_s <= self.max_segment_s,
            f"need 0 < min_segment_s <= max_segment_s, got {self.min_segment_s}, {self.max_segment_s}",
        )
        require(self.collision_checks >= 2, f"collision_checks must be >= 2, got {self.collision_checks}")
        require(self.max_tries >= 1, f"max_tries must be >= 1, got {self.max_tries}")
        require(16 <= self.image_size <= 1024, f"image_size must be in 16..1024, got {self.image_size}")


def min_jerk(q_a: np.ndarray, q_b: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Minimum-jerk interpolation, ``s`` (n,) in [0, 1] → (n, dof)."""
    s = np.clip(np.asarray(s, dtype=float), 0.0, 1.0)[:, None]
    return q_a + (q_b - q_a) * (10 * s**3 - 15 * s**4 + 6 * s**5)


class BaxterMotionSource(DemonstrationSource):
    """A :class:`~mimic.sources.base.DemonstrationSource` of random smooth Baxter motions."""

    def __init__(self, config: BaxterMotionConfig, adapter: BaxterAdapter | None = None) -> None:
        setup_rendering()  # before mujoco is first imported
        import mujoco

        self.config = config
        self.adapter = adapter or BaxterAdapter(cameras=config.cameras or None, control_freq_hz=config.fps)
        self._mj = mujoco
        self._scratch = mujoco.MjData(self.adapter.model)  # collision checks, never stepped
        lo, hi = self.adapter.joint_limits()
        self._lo, self._hi = lo + config.margin_rad, hi - config.margin_rad
        self._meta: dict[str, Any] = {}

    def spec(self) -> DatasetSpec:
        a, c = self.adapter, self.config
        return DatasetSpec(
            KIND,
            c.fps,
            features(a.joint_names, c.cameras, c.image_size),
            robot=a.name,
            meta={**a.serialize(), "config": _config_dict(c)},
        )

    # -- trajectory ------------------------------------------------------------------------

    def _in_contact(self, q: np.ndarray) -> bool:
        d = self._scratch
        d.qpos[:] = self.adapter.data.qpos
        d.qpos[self.adapter._qadr] = q
        self._mj.mj_kinematics(self.adapter.model, d)
        self._mj.mj_collision(self.adapter.model, d)
        return d.ncon > 0

    def _segment_time(self, q_a: np.ndarray, q_b: np.ndarray) -> float:
        c = self.config
        return max(c.min_segment_s, 1.875 * float(np.max(np.abs(q_b - q_a))) / c.max_speed_rad_s)

    def _candidate(self, q_a: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        c = self.config
        q_b = rng.uniform(self._lo, self._hi)
        reach = c.max_speed_rad_s * c.max_segment_s / 1.875  # largest ‖Δq‖_∞ that fits max_segment_s
        return q_a + (q_b - q_a) * min(1.0, reach / max(float(np.max(np.abs(q_b - q_a))), 1e-12))

    def _next_via(self, q_a: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        s = np.linspace(0.0, 1.0, self.config.collision_checks)[1:]
        for _ in range(self.config.max_tries):
            q_b = self._candidate(q_a, rng)
            if not any(self._in_contact(q) for q in min_jerk(q_a, q_b, s)):
                return q_b
        return q_a.copy()  # hold still: no collision-free via-point found this time

    def targets(self, q_start: np.ndarray, n_frames: int, rng: np.random.Generator) -> np.ndarray:
        """``(n_frames, 14)`` joint targets: min-jerk segments, sampled at the control rate."""
        dt = 1.0 / self.config.fps
        out: list[np.ndarray] = []
        q_a = q_start.copy()
        while sum(len(o) for o in out) < n_frames:
            q_b = self._next_via(q_a, rng)
            T = self._segment_time(q_a, q_b)
            n = max(1, round(T / dt))
            out.append(min_jerk(q_a, q_b, np.arange(1, n + 1) / n))
            q_a = q_b
        return np.concatenate(out)[:n_frames]

    # -- DemonstrationSource ---------------------------------------------------------------

    def episode(self, index: int, rng: np.random.Generator) -> Iterator[dict[str, Any]]:
        a, c = self.adapter, self.config
        seed = int(rng.integers(2**31))
        obs = a.reset(seed=seed)
        n_frames = round(c.episode_s * c.fps)
        self._meta = {"seed": seed, "initial_state": a.get_state().tolist(), "n_frames": n_frames}
        q_targets = self.targets(obs["q_rad"], n_frames, np.random.default_rng(seed))
        for q_star in q_targets:
            frame = {
                STATE: np.concatenate([obs["q_rad"], obs["qd_rad_s"]]).astype(np.float32),
                ACTION: q_star.astype(np.float32),
                **{eef_key(arm): obs[f"eef.{arm}"].astype(np.float32) for arm in ARMS},
                "task": TASK,
            }
            for cam in c.cameras:
                frame[camera_key(cam)] = a.render(cam, c.image_size, c.image_size)
            yield frame
            obs = a.apply_joint_targets(q_star.astype(np.float32).astype(float))

    def episode_meta(self) -> dict[str, Any]:
        return dict(self._meta)

    def close(self) -> None:
        self.adapter.close()


def _config_dict(c: BaxterMotionConfig) -> dict[str, Any]:
    return to_dict(c)


# -- plug-in interface of `mimic record baxter-motion` ----------------------------------------


def add_arguments(parser: argparse.ArgumentParser, argv: Sequence[str]) -> None:
    parser.add_argument(
        "--camera",
        action="append",
        default=None,
        metavar="NAME",
        help="render this camera into observation.images.NAME (repeatable), e.g. frontview",
    )
    parser.add_argument("--episode-seconds", type=float, default=None, help="episode length (s)")


def make_source(args: argparse.Namespace) -> BaxterMotionSource:
    camera = getattr(args, "camera", None)
    overrides = {
        "cameras": tuple(camera) if camera else None,
        "episode_s": getattr(args, "episode_seconds", None),
    }
    cfg = load_with_overrides(BaxterMotionConfig, getattr(args, "config", None), overrides, table=KIND)
    return BaxterMotionSource(cfg)
