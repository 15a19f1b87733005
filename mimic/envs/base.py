"""What every mimic gymnasium environment shares: the observation layout, the reward hand-in, frames.

Observations follow the convention of LeRobot's own simulation environments (gym-aloha, gym-pusht),
which ``lerobot-eval`` maps to dataset feature keys (``lerobot.envs.utils.preprocess_observation``):

=====================  ===================================  =========================================
gymnasium key          LeRobot feature key                  content
=====================  ===================================  =========================================
``agent_pos``          ``observation.state``                float32 vector, names in ``state_names``
``pixels/<camera>``    ``observation.images.<camera>``      uint8 ``(H, W, 3)`` image
``eef.<name>``         ``observation.eef.<name>``           float32 ``[x y z qx qy qz qw]`` (world, m)
``environment_state``  ``observation.environment_state``    float32 vector of object state (optional,
                                                            names in ``environment_names``)
=====================  ===================================  =========================================

:func:`to_features` gives the same observation as one LeRobot frame (dataset keys, numpy), which
is what the recorder stores, so a dataset recorded in an environment and the environment itself
agree on every key, shape and name.

Rewards are *handed in* (``reward_fn(observation, info) -> float``): a task defines success and its
measurements in ``info``; what a learner is paid is the caller's choice (a TCN embedding distance,
a sparse success bonus, ...), never imported from ``mimic.policies``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

from mimic.data.spec import image, pose_names, vector

RewardFn = Callable[[dict[str, Any], dict[str, Any]], float]  # (observation, info) -> reward


def success_reward(observation: dict[str, Any], info: dict[str, Any]) -> float:
    """1 on the step the task succeeds, else 0 (the default hand-in: a sparse task reward)."""
    return float(bool(info.get("is_success", False)))


def observation_space(
    n_state: int,
    cameras: tuple[str, ...],
    size: int,
    effectors: tuple[str, ...],
    n_environment: int = 0,
    dataset_keys: bool = False,
) -> gym.spaces.Dict:
    """The gymnasium space of :func:`to_features`' layout (see the module table); ``dataset_keys``:
    the vectors also under their dataset keys (:func:`with_dataset_keys`)."""
    spaces: dict[str, gym.spaces.Space[Any]] = {
        "agent_pos": gym.spaces.Box(-np.inf, np.inf, (n_state,), np.float32),
        **{f"eef.{e}": gym.spaces.Box(-np.inf, np.inf, (7,), np.float32) for e in effectors},
    }
    if n_environment:
        spaces["environment_state"] = gym.spaces.Box(-np.inf, np.inf, (n_environment,), np.float32)
    if dataset_keys:
        spaces |= {dataset_key(k): sp for k, sp in list(spaces.items()) if dataset_key(k) != k}
    if cameras:
        spaces["pixels"] = gym.spaces.Dict(
            {c: gym.spaces.Box(0, 255, (size, size, 3), np.uint8) for c in cameras}
        )
    return gym.spaces.Dict(spaces)


# `lerobot-eval --eval.recording=true` stores an env feature from the raw observation under the
# feature's own key (images only from ``pixels``), so the vectors are also given under the dataset
# keys: a rollout dataset then has mimic's keys (observation.state, ...) and replays in mimic.
DATASET_KEYS = {"agent_pos": "observation.state", "environment_state": "observation.environment_state"}


def dataset_key(key: str) -> str:
    """The dataset key of a vector of the observation (``eef.<name>`` → ``observation.eef.<name>``)."""
    if key.startswith("eef."):
        return f"observation.{key}"
    return DATASET_KEYS.get(key, key)


def with_dataset_keys(observation: dict[str, Any]) -> dict[str, Any]:
    """``observation`` plus each vector under its dataset key (:func:`dataset_key`; the same array)."""
    extra = {dataset_key(k): v for k, v in observation.items() if k != "pixels" and dataset_key(k) != k}
    return {**observation, **extra}


def dataset_features(
    state_names: list[str],
    action_names: list[str],
    cameras: tuple[str, ...],
    size: int,
    effectors: tuple[str, ...],
    environment_names: list[str] | None = None,
) -> dict[str, dict[str, Any]]:
    """The LeRobot features of a dataset recorded in an environment (every dimension named)."""
    feats = {
        "observation.state": vector(state_names),
        "action": vector(action_names),
        **{f"observation.eef.{e}": vector(pose_names(f"{e}.")) for e in effectors},
    }
    if environment_names:
        feats["observation.environment_state"] = vector(environment_names)
    for cam in cameras:
        feats[f"observation.images.{cam}"] = image(size, size)
    return feats


def to_features(observation: dict[str, Any]) -> dict[str, np.ndarray]:
    """One environment observation under the LeRobot dataset keys (the module table)."""
    out: dict[str, np.ndarray] = {"observation.state": np.asarray(observation["agent_pos"], np.float32)}
    if "environment_state" in observation:
        out["observation.environment_state"] = np.asarray(observation["environment_state"], np.float32)
    for key, value in observation.items():
        if key.startswith("eef."):
            out[f"observation.{key}"] = np.asarray(value, np.float32)
    for cam, img in observation.get("pixels", {}).items():
        out[f"observation.images.{cam}"] = np.asarray(img, np.uint8)
    return out
