"""``mimic record pick-place``: the oracle operator teleoperating the pick-and-place, as a LeRobot dataset.

Demonstrations for stock imitation learners (ACT, diffusion): the simulated VR teleoperator of
``mimic teleop pick-place`` (:class:`mimic.teleop.operator.Operator`: 200 ms visual delay, visual
servo, task phases) drives Baxter through the true-IK oracle correspondence
(:func:`mimic.teleop.pick_place.true_ik_policy`: no model error) inside the gymnasium environment
:class:`mimic.envs.pick_place.PickPlaceEnv`, at the environment's rate (``fps``, default 20 Hz).
Each frame stores what the environment observes (``observation.state``, ``observation.eef.*``,
``observation.images.<camera>``) and the action it was given (7 right-arm joint targets, moved at
most at Baxter's joint speed limits, and the gripper command), so a policy trained on the dataset
runs unchanged in ``lerobot-eval --env.type=mimic_pick_place``.

A demonstration is kept only when the trial succeeds (the thesis' criterion, see the env); a failed
trial is retried with the next layout, at most ``max_attempts`` times. The episode's metadata holds
the trial seed, the layout A/B, attempts, completion time and the initial simulator state.
"""

from __future__ import annotations

import argparse
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from mimic.config import load_with_overrides, require, to_dict
from mimic.data.kinds.pick_place import KIND, TASK
from mimic.data.spec import DatasetSpec
from mimic.envs.base import to_features
from mimic.envs.pick_place import PickPlaceEnv
from mimic.errors import MimicError
from mimic.robots import baxter_pick_place as scene
from mimic.sources.vive_body import OperatorBody
from mimic.teleop import pick_place as teleop
from mimic.teleop.pick_place_env import OperatorDriver, rate_limited


@dataclass(frozen=True)
class PickPlaceRecordConfig:
    """Recipe of a ``pick-place`` dataset (``[pick-place]`` table of a TOML file)."""

    fps: int = 20  # frames per second = the environment's control rate (Hz)
    cameras: tuple[str, ...] = (scene.VIEW_CAMERA,)  # cameras stored as observation.images.<name>
    image_size: int = 96  # square image side (pixels)
    operators: int = 4  # distinct operator bodies, used in turn (ids 100, 101, ...)
    max_seconds: float = 30.0  # time limit of one trial (s)
    max_attempts: int = 5  # trials (new layouts) per episode before giving up
    hold_s: float = 0.5  # frames kept after success (the arm retreating), so a policy sees the end
    box_state: bool = False  # also store the box centre as observation.environment_state (x, y, z; m)

    def __post_init__(self) -> None:
        require(5 <= self.fps <= 100, f"fps must be in 5..100, got {self.fps}")
        require(
            len(self.cameras) >= 1 or self.box_state,
            "cameras must name at least one camera unless box_state = true (a policy must see the box)",
        )
        require(16 <= self.image_size <= 512, f"image_size must be in 16..512, got {self.image_size}")
        require(self.operators >= 1, f"operators must be >= 1, got {self.operators}")
        require(self.max_seconds > 0, f"max_seconds must be > 0, got {self.max_seconds}")
        require(self.max_attempts >= 1, f"max_attempts must be >= 1, got {self.max_attempts}")
        require(self.hold_s >= 0, f"hold_s must be >= 0, got {self.hold_s}")


class PickPlaceSource:
    """A :class:`DemonstrationSource` of successful oracle pick-and-place trials."""

    def __init__(self, config: PickPlaceRecordConfig, seed: int = 0) -> None:
        self.config = config
        self.env = PickPlaceEnv(
            fps=config.fps,
            cameras=config.cameras,
            image_size=config.image_size,
            box_state=config.box_state,
        )
        self.bodies = teleop.operator_bodies(config.operators, seed)
        self._meta: dict[str, Any] = {}

    def spec(self) -> DatasetSpec:
        a = self.env.adapter
        return DatasetSpec(
            KIND,
            self.config.fps,
            self.env.features(),
            robot=a.name,
            meta={**a.serialize(), "config": to_dict(self.config)},
        )

    def episode(self, index: int, rng: np.random.Generator) -> Iterator[dict[str, Any]]:
        body = self.bodies[index % len(self.bodies)]
        attempt = 0
        for attempt in range(1, self.config.max_attempts + 1):  # noqa: B007 (stored below)
            seed = int(rng.integers(2**31))
            frames, success, t_s = self._trial(body, seed, rng)
            if success:
                break
        else:
            raise MimicError(
                f"pick-place episode {index}: the oracle operator failed {self.config.max_attempts} trials "
                f"(last seed {seed}); raise max_attempts or max_seconds in the recipe"
            )
        self._meta = {
            **self._meta,
            "seed": seed,
            "operator": index % len(self.bodies),
            "attempts": attempt,
            "success_time_s": t_s,
            "n_frames": len(frames),
        }
        yield from frames

    def _trial(
        self, body: OperatorBody, seed: int, rng: np.random.Generator
    ) -> tuple[list[dict[str, Any]], bool, float]:
        """One trial in the env: the frames (observation before each action) and whether it succeeded."""
        env, dt = self.env, 1.0 / self.config.fps
        obs, _ = env.reset(seed=seed)
        meta = env.episode_meta(seed)
        self._meta = {k: meta[k] for k in ("initial_state", "A_m", "B_m")}
        driver = OperatorDriver(env, body, seed)
        oracle = teleop.true_ik_policy()
        q_cmd = env.adapter.joint_positions()[env.right_index]
        frames: list[dict[str, Any]] = []
        success_at: int | None = None
        hold = round(self.config.hold_s * self.config.fps)
        lo, hi = env.action_space.low[:7].astype(float), env.action_space.high[:7].astype(float)
        for k in range(round(self.config.max_seconds * self.config.fps)):
            vive = driver.update()
            q_cmd = rate_limited(q_cmd, np.clip(oracle(vive, driver.op), lo, hi), dt)
            gripper = driver.gripper
            action = np.append(q_cmd, gripper).astype(np.float32)
            frames.append({**to_features(obs), "action": action, "task": TASK})
            obs, _, done, _, _ = env.step(action)
            if done and success_at is None:
                success_at = k
            if success_at is not None and k - success_at >= hold:
                break
        t_s = (success_at + 1) / self.config.fps if success_at is not None else float("nan")
        return frames, success_at is not None, t_s

    def episode_meta(self) -> dict[str, Any]:
        return dict(self._meta)

    def close(self) -> None:
        self.env.close()


# -- plug-in interface of `mimic record pick-place` -------------------------------------------


def add_arguments(parser: argparse.ArgumentParser, argv: Sequence[str]) -> None:
    parser.add_argument(
        "--camera",
        action="append",
        default=None,
        metavar="NAME",
        help="store this camera as observation.images.NAME (repeatable; default teleop_view)",
    )
    parser.add_argument(
        "--no-cameras", action="store_true", help="store no camera (needs --box-state: a state-only dataset)"
    )
    parser.add_argument("--image-size", type=int, default=None, help="square image side (pixels)")
    parser.add_argument(
        "--box-state",
        action="store_true",
        default=None,
        help="also store the box centre as observation.environment_state (for state-only policies)",
    )


def make_source(args: argparse.Namespace) -> PickPlaceSource:
    camera = getattr(args, "camera", None)
    cameras = () if getattr(args, "no_cameras", False) else (tuple(camera) if camera else None)
    overrides = {
        "cameras": cameras,
        "image_size": getattr(args, "image_size", None),
        "box_state": getattr(args, "box_state", None),
    }
    cfg = load_with_overrides(PickPlaceRecordConfig, getattr(args, "config", None), overrides, table=KIND)
    return PickPlaceSource(cfg, seed=int(getattr(args, "seed", 0)))
