"""``mimic/BaxterPickPlace-v0``: the chapter-2 pick-and-place (thesis §2.4.6.2) as a gymnasium environment.

The scene is :mod:`mimic.robots.baxter_pick_place` (Baxter with grippers, a table, a 4 cm white box
at A, a target B 0.2-0.35 m to its left), reached through the Baxter
:class:`~mimic.robots.adapter.RobotAdapter`. ``reset(seed=s)`` draws the layout from
``np.random.default_rng(s)`` exactly as ``mimic teleop pick-place`` does for trial seed ``s``.

* **action** (8,): right-arm joint targets ``right_s0 .. right_w2`` (rad) and ``right_gripper``
  in ``[-1 (open), 1 (closed)]`` (robosuite's convention); the left arm holds its neutral pose. One
  step lasts ``1 / fps`` s of physics (the adapter's computed-torque ramp toward the targets).
* **observation**: ``agent_pos`` (17,) = the 14 joint positions (rad), the right gripper's
  opening (``l − r`` finger joint, m) and the target B's ``(x, y)`` (world, m: the scene has no
  marker at B, so the goal is given as the operator is told it); ``eef.right`` / ``eef.left`` hand
  poses; ``pixels/<camera>`` (default ``teleop_view``, the operator's viewpoint; the box is seen,
  not given). With ``box_state=True`` the box is also given: ``environment_state`` (3,) = the box
  centre ``(x, y, z)`` (world, m), LeRobot's ``observation.environment_state`` (as gym-pusht gives
  its keypoints), so a state-only policy can be trained and evaluated. See :mod:`mimic.envs.base`.
* **success** (``info["is_success"]``, ends the episode): the box rests on the table within
  ``TOLERANCE_M`` = 4 cm (horizontal) of B and the gripper has let go of it (grip site > 3 cm from
  the box centre) — the thesis' criterion, as ``mimic teleop pick-place`` scores Table IV.
  ``info["box_error_m"]`` is the horizontal distance box → B.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import gymnasium as gym
import numpy as np

from mimic.data.kinds.pick_place import ACTION_NAMES, BOX_STATE_NAMES, GOAL_STATE_NAMES, KIND, TASK
from mimic.data.spec import DatasetSpec
from mimic.envs.base import (
    RewardFn,
    dataset_features,
    observation_space,
    success_reward,
    with_dataset_keys,
)
from mimic.envs.rollouts import RolloutMeta
from mimic.errors import ConfigError
from mimic.robots import baxter_pick_place as scene
from mimic.robots.baxter import BaxterAdapter
from mimic.robots.baxter_model import joint_names, neutral_q
from mimic.robots.render_env import setup_rendering

ENV_ID = "mimic/BaxterPickPlace-v0"
TOLERANCE_M = 0.04  # thesis §2.4.6.2: the box must end within 4 cm of B
RELEASED_M = 0.03  # grip site at least this far from the box centre: the gripper has let go
RESTING_M = 0.01  # box centre at most this far above its resting height: it is on the table
RIGHT = tuple(joint_names("right"))
FINGERS = ("gripper0_right_l_finger_joint", "gripper0_right_r_finger_joint")


class PickPlaceEnv(gym.Env[dict[str, Any], np.ndarray]):
    """Baxter's right arm moves a box from A to B (module docstring)."""

    # gym.Env declares ``metadata`` as an instance attribute; each env copies it with its own fps
    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 20}  # noqa: RUF012
    action_space: gym.spaces.Box  # joint targets (rad), within the joint limits
    observation_space: gym.spaces.Dict  # mimic.envs.base.observation_space

    def __init__(
        self,
        fps: int = 20,
        cameras: tuple[str, ...] = (scene.VIEW_CAMERA,),
        image_size: int = 96,
        reward_fn: RewardFn | None = None,
        render_mode: str | None = "rgb_array",
        box_state: bool = False,
        rollout_root: str | None = None,
    ) -> None:
        if not 16 <= image_size <= 512:
            raise ConfigError(f"image_size must be in 16..512, got {image_size}")
        setup_rendering()
        self.fps, self.cameras, self.image_size = int(fps), tuple(cameras), int(image_size)
        self.render_mode, self.box_state = render_mode, bool(box_state)
        self.metadata = {**self.metadata, "render_fps": self.fps}
        self.reward_fn = reward_fn or success_reward
        self.layout = scene.sample_layout(np.random.default_rng(0))
        spec = replace(scene.pick_place_scene(self.layout), on_reset=self._place_box)
        self.adapter = BaxterAdapter(scene=spec, control_freq_hz=float(self.fps))
        for cam in self.cameras:
            if cam not in self.adapter.cameras():
                raise ConfigError(
                    f"{ENV_ID} has no camera {cam!r} (observation.images.{cam}); "
                    f"its cameras: {', '.join(self.adapter.cameras())}"
                )
        names = self.adapter.joint_names
        self.right_index = np.array([names.index(n) for n in RIGHT])
        lo, hi = self.adapter.joint_limits()
        self._q_hold = neutral_q().astype(float)
        self.action_space = gym.spaces.Box(
            np.append(lo[self.right_index], -1.0).astype(np.float32),
            np.append(hi[self.right_index], 1.0).astype(np.float32),
        )
        self.observation_space = observation_space(
            len(self.state_names()),
            self.cameras,
            self.image_size,
            self.adapter.end_effectors,
            len(self.environment_names()),
            dataset_keys=True,
        )
        self.task = self.task_description = TASK
        self.rollouts = RolloutMeta(rollout_root)  # mimic's metadata of a lerobot-eval recording

    # -- the task's layout ------------------------------------------------------------------

    def _place_box(self, model: Any, data: Any, rng: np.random.Generator) -> None:
        """``SceneSpec.on_reset``: draw this episode's A and B and put the box at A."""
        self.layout = scene.sample_layout(rng)
        adr = model.jnt_qposadr[model.joint(scene.BOX_JOINT).id]
        data.qpos[adr : adr + 7] = [*self.layout.A_m, 1.0, 0.0, 0.0, 0.0]

    def state_names(self) -> list[str]:
        return state_names(self.adapter)

    def environment_names(self) -> list[str]:
        """Names of ``environment_state`` (empty unless ``box_state``)."""
        return list(BOX_STATE_NAMES) if self.box_state else []

    def features(self) -> dict[str, dict[str, Any]]:
        """LeRobot features of a dataset recorded in this environment."""
        return features(self.adapter, self.cameras, self.image_size, self.box_state)

    # -- gymnasium --------------------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        super().reset(seed=seed)
        if seed is None:
            seed = int(self.np_random.integers(2**31))
        self.adapter.reset(seed)  # calls _place_box with default_rng(seed)
        self.adapter.set_gripper("right", -1.0)
        self._q_hold = self.adapter.joint_positions()
        obs = self._observe()
        self.rollouts.note_reset(options, obs["agent_pos"], self.episode_meta(seed))
        return obs, self._info()

    def step(self, action: np.ndarray) -> tuple[dict[str, Any], float, bool, bool, dict[str, Any]]:
        given: np.ndarray = np.asarray(action, dtype=float).reshape(-1)
        if given.shape != (len(ACTION_NAMES),) or not np.all(np.isfinite(given)):
            raise ConfigError(
                f"{ENV_ID} action must be {len(ACTION_NAMES)} finite values {ACTION_NAMES}, got {given}"
            )
        a = np.clip(given, self.action_space.low, self.action_space.high)
        q = self._q_hold.copy()
        q[self.right_index] = a[:7]
        self.adapter.set_gripper("right", float(a[7]))
        self.adapter.apply_joint_targets(q)
        obs, info = self._observe(), self._info()
        reward = self.reward_fn(obs, info)
        self.rollouts.note_step(reward)
        return obs, reward, bool(info["is_success"]), False, info

    def render(self) -> np.ndarray:
        return self.adapter.render(scene.VIEW_CAMERA, 256, 256)

    def close(self) -> None:
        self.rollouts.write(self.dataset_spec())
        self.adapter.close()

    def dataset_spec(self) -> DatasetSpec:
        """The mimic spec of a dataset recorded in this environment."""
        a = self.adapter
        return DatasetSpec(KIND, self.fps, self.features(), robot=a.name, meta=a.serialize())

    def episode_meta(self, seed: int) -> dict[str, Any]:
        """This episode's metadata (call after reset): seed, initial simulator state, layout."""
        return {
            "seed": int(seed),
            "initial_state": self.adapter.get_state().tolist(),
            "A_m": self.layout.A_m.tolist(),
            "B_m": self.layout.B_m.tolist(),
        }

    # -- observation and success ------------------------------------------------------------

    def _observe(self) -> dict[str, Any]:
        return observe(self.adapter, self.layout.B_m, self.cameras, self.image_size, self.box_state)

    def _info(self) -> dict[str, Any]:
        box = scene.box_position(self.adapter)
        grip, _ = scene.grip_site(self.adapter)
        error = float(np.linalg.norm((box - self.layout.B_m)[:2]))
        resting = box[2] < scene.TABLE_TOP_Z_M + scene.BOX_HALF_M + RESTING_M
        released = float(np.linalg.norm(grip - box)) > RELEASED_M
        return {"is_success": bool(resting and released and error < TOLERANCE_M), "box_error_m": error}


# -- the observation and features of any Baxter in the pick-and-place scene (the env's, and
# the teleop trials' of ``mimic teleop pick-place --record``) ----------------------------------


def state_names(adapter: BaxterAdapter) -> list[str]:
    """Names of ``observation.state``: the 14 joint positions, the gripper opening, B's (x, y)."""
    return [f"{n}.pos" for n in adapter.joint_names] + GOAL_STATE_NAMES


def features(
    adapter: BaxterAdapter, cameras: tuple[str, ...], image_size: int, box_state: bool
) -> dict[str, dict[str, Any]]:
    """LeRobot features of a ``pick-place`` dataset recorded with ``adapter`` (module docstring)."""
    env_names = list(BOX_STATE_NAMES) if box_state else []
    return dataset_features(
        state_names(adapter), ACTION_NAMES, cameras, image_size, adapter.end_effectors, env_names
    )


def observe(
    adapter: BaxterAdapter, B_m: np.ndarray, cameras: tuple[str, ...], image_size: int, box_state: bool
) -> dict[str, Any]:
    """The env's observation of ``adapter``'s scene with target ``B_m`` (module docstring), vectors also
    under their dataset keys (:func:`~mimic.envs.base.with_dataset_keys`)."""
    o = adapter.observe()
    qpos = adapter.data.qpos
    left, right = (adapter.model.joint(j).qposadr[0] for j in FINGERS)
    obs: dict[str, Any] = {
        "agent_pos": np.concatenate([o["q_rad"], [qpos[left] - qpos[right]], B_m[:2]]).astype(np.float32),
        **{f"eef.{e}": o[f"eef.{e}"].astype(np.float32) for e in adapter.end_effectors},
    }
    if box_state:
        obs["environment_state"] = scene.box_position(adapter).astype(np.float32)
    if cameras:
        obs["pixels"] = {c: adapter.render(c, image_size, image_size) for c in cameras}
    return with_dataset_keys(obs)
