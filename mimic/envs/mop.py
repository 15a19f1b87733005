"""``mimic/UR10eMop-v0``: the chapter-4 mopping task (thesis §4.3.7) as a gymnasium environment.

The robot is the UR10e with a mop (:class:`~mimic.robots.ur10e_mop.UR10eMopAdapter`, through the
:class:`~mimic.robots.adapter.RobotAdapter` protocol) in the yellow-box scene. Each episode has a
*reference*: the mop-head path of a human demonstration in the box frame ``(u, v)`` (m; u forward
from the box's near edge, v left; :mod:`mimic.data.kinds.mop`). ``reset(seed=s)`` draws one
person's speed and stroke and a take style from ``np.random.default_rng(s)`` from the ranges the
simulated footage uses (:func:`mimic.data.kinds.mop.sample_reference`), or
``options={"reference_uv_m": (T, 2)}`` hands in a path (e.g. one tracked in real footage, or a
dataset episode's ``observation.environment_state``). The episode lasts as many steps as the reference has frames.

* **action** (6,): UR10e joint targets (rad); one step = ``1 / fps`` s (the adapter's PD loop).
* **observation**: ``agent_pos`` (12,) = joint positions (rad) and velocities (rad/s);
  ``eef.mop_joint`` (the handle's joint centre, world); ``pixels/<camera>`` (default ``third_person``).
* **info**: ``distance_m`` = Table VII's distance so far, the mean over frames of
  ``‖p_reference(t) − p_robot(t)‖`` (box frame, floor plane; :mod:`mimic.eval.mop_metrics`),
  ``frame_distance_m`` (this frame's), ``contact_force_n`` (pad on floor), and at the last step
  ``is_success`` = ``distance_m <= success_distance_m``. The default success distance, 0.10 m, is
  the pad's half length: a robot whose pad covers the demonstrated path on average.
* **reward** (default): ``−frame_distance_m``; hand in another one (a TCN embedding distance).

The vectors are also given under their dataset keys (``observation.state``,
``observation.eef.mop_joint``; :func:`~mimic.envs.base.with_dataset_keys`), so a
``lerobot-eval --eval.recording=true`` rollout stores mimic's keys, and the env writes mimic's
metadata into it (:mod:`mimic.envs.rollouts`: kind ``mop-rollout``, robot ``ur10e-mop``; per episode
the seed, the initial simulator state and the reference path): it validates and replays (dynamically:
the action is the joint targets) like a dataset mimic recorded.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from mimic.data.kinds.mop import MOTIONS, ROLLOUT_KIND, sample_reference
from mimic.data.spec import DatasetSpec
from mimic.envs.base import RewardFn, dataset_features, observation_space, with_dataset_keys
from mimic.envs.rollouts import RolloutMeta
from mimic.errors import ConfigError
from mimic.robots.render_env import setup_rendering
from mimic.robots.ur10e_mop import UR10eMopAdapter
from mimic.robots.ur10e_scene import BOX_NEAR_X_M

ENV_ID = "mimic/UR10eMop-v0"
TASK = "mop the floor along the demonstrated path"
SUCCESS_DISTANCE_M = 0.10  # half the mop pad's length


def world_to_box_uv(xy_world_m: np.ndarray) -> np.ndarray:
    """Robot-scene world ``(x, y)`` → box frame ``(u, v)`` (m): the box's near edge is at x = BOX_NEAR_X_M."""
    xy = np.asarray(xy_world_m, dtype=float)
    return np.stack([xy[..., 0] - BOX_NEAR_X_M, xy[..., 1]], axis=-1)


def distance_reward(observation: dict[str, Any], info: dict[str, Any]) -> float:
    """The default hand-in: minus this frame's distance to the reference (m)."""
    return -float(info["frame_distance_m"])


class MopEnv(gym.Env[dict[str, Any], np.ndarray]):
    """The UR10e mops along a human demonstration's path (module docstring)."""

    # gym.Env declares ``metadata`` as an instance attribute; each env copies it with its own fps
    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 30}  # noqa: RUF012
    action_space: gym.spaces.Box  # joint targets (rad), within the joint limits

    def __init__(
        self,
        fps: int = 30,
        cameras: tuple[str, ...] = ("third_person",),
        image_size: int = 96,
        motion: str | None = None,
        success_distance_m: float = SUCCESS_DISTANCE_M,
        reward_fn: RewardFn | None = None,
        render_mode: str | None = "rgb_array",
        rollout_root: str | None = None,
    ) -> None:
        if motion is not None and motion not in MOTIONS:
            raise ConfigError(f"unknown mop motion {motion!r}; known: {', '.join(MOTIONS)}")
        if not 16 <= image_size <= 512:
            raise ConfigError(f"image_size must be in 16..512, got {image_size}")
        setup_rendering()
        self.adapter = UR10eMopAdapter(control_freq_hz=float(fps))
        for cam in cameras:
            if cam not in self.adapter.cameras():
                raise ConfigError(f"unknown camera {cam!r}; known: {', '.join(self.adapter.cameras())}")
        self.fps, self.cameras, self.image_size = int(fps), tuple(cameras), int(image_size)
        self.motion, self.success_distance_m = motion, float(success_distance_m)
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": self.fps}
        self.reward_fn = reward_fn or distance_reward
        lo, hi = self.adapter.joint_limits()
        self.action_space = gym.spaces.Box(lo.astype(np.float32), hi.astype(np.float32))
        self.observation_space = observation_space(
            len(self.state_names()),
            self.cameras,
            self.image_size,
            self.adapter.end_effectors,
            dataset_keys=True,
        )
        self.reference_uv_m: np.ndarray = np.zeros((1, 2))
        self._t, self._distances = 0, list[float]()
        self.task = self.task_description = TASK
        self.rollouts = RolloutMeta(rollout_root)  # mimic's metadata of a lerobot-eval recording

    def state_names(self) -> list[str]:
        names = self.adapter.joint_names
        return [f"{n}.pos" for n in names] + [f"{n}.vel" for n in names]

    def features(self) -> dict[str, dict[str, Any]]:
        """LeRobot features of a dataset recorded in this environment."""
        return dataset_features(
            self.state_names(),
            list(self.adapter.joint_names),
            self.cameras,
            self.image_size,
            self.adapter.end_effectors,
        )

    def sample_reference(self, rng: np.random.Generator) -> np.ndarray:
        """A demonstration's mop-head path ``(T, 2)`` (box frame, m) sampled at ``fps``
        (:func:`mimic.data.kinds.mop.sample_reference`)."""
        return sample_reference(self.motion, rng, self.fps)

    # -- gymnasium --------------------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        super().reset(seed=seed)
        given = (options or {}).get("reference_uv_m")
        if given is not None:
            ref = np.asarray(given, dtype=float)
            if ref.ndim != 2 or ref.shape[1] != 2 or len(ref) < 2 or not np.all(np.isfinite(ref)):
                raise ConfigError(f"reference_uv_m must be a finite (T >= 2, 2) array, got shape {ref.shape}")
            self.reference_uv_m = ref
        else:
            rng = np.random.default_rng(seed) if seed is not None else self.np_random
            self.reference_uv_m = self.sample_reference(rng)
        self.adapter.reset(seed)
        self._t, self._distances = 0, []
        obs = self._observe()
        self.rollouts.note_reset(options, obs["agent_pos"], self.episode_meta(seed))
        return obs, self._info(final=False)

    @property
    def max_steps(self) -> int:
        return len(self.reference_uv_m) - 1

    def step(self, action: np.ndarray) -> tuple[dict[str, Any], float, bool, bool, dict[str, Any]]:
        a = np.asarray(action, dtype=float).reshape(-1)
        if a.shape != (6,) or not np.all(np.isfinite(a)):
            raise ConfigError(f"{ENV_ID} action must be 6 finite joint targets (rad), got {a}")
        self.adapter.apply_joint_targets(np.clip(a, self.action_space.low, self.action_space.high))
        self._t += 1
        done = self._t >= self.max_steps
        obs, info = self._observe(), self._info(final=done)
        reward = self.reward_fn(obs, info)
        self.rollouts.note_step(reward)
        return obs, reward, done, False, info

    def render(self) -> np.ndarray:
        return self.adapter.render("third_person", 256, 256)

    def close(self) -> None:
        self.rollouts.write(self.dataset_spec())
        self.adapter.close()

    def dataset_spec(self) -> DatasetSpec:
        """The mimic spec of a dataset recorded in this environment."""
        a = self.adapter
        return DatasetSpec(ROLLOUT_KIND, self.fps, self.features(), robot=a.name, meta=a.serialize())

    def episode_meta(self, seed: int | None) -> dict[str, Any]:
        """This episode's metadata (call after reset): seed, initial simulator state, the reference path."""
        return {
            "seed": None if seed is None else int(seed),
            "initial_state": self.adapter.get_state().tolist(),
            "reference_uv_m": self.reference_uv_m.tolist(),
        }

    # -- observation and Table VII distance --------------------------------------------------

    def _observe(self) -> dict[str, Any]:
        o = self.adapter.observe()
        obs: dict[str, Any] = {
            "agent_pos": np.concatenate([o["q_rad"], o["qd_rad_s"]]).astype(np.float32),
            "eef.mop_joint": o["eef.mop_joint"].astype(np.float32),
        }
        if self.cameras:
            obs["pixels"] = {
                c: self.adapter.render(c, self.image_size, self.image_size) for c in self.cameras
            }
        self._head_uv = world_to_box_uv(o["mop_head_pos"][:2])
        self._force = float(o["mop_contact_force_n"][0])
        return with_dataset_keys(obs)

    def _info(self, final: bool) -> dict[str, Any]:
        ref = self.reference_uv_m[min(self._t, len(self.reference_uv_m) - 1)]
        d = float(np.linalg.norm(self._head_uv - ref))
        self._distances.append(d)
        mean = float(np.mean(self._distances))
        return {
            "distance_m": mean,
            "frame_distance_m": d,
            "contact_force_n": self._force,
            "is_success": bool(final and mean <= self.success_distance_m),
        }
