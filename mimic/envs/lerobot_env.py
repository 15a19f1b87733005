"""mimic's environments as LeRobot env types: ``lerobot-eval --env.type=mimic_pick_place|mimic_mop``.

Each config is an ``EnvConfig`` registered by name (``@EnvConfig.register_subclass``) over a
gymnasium id of :mod:`mimic.envs`; ``features`` / ``features_map`` declare the observation and
action under the dataset feature keys a policy trained on a mimic dataset expects
(``observation.state``, ``observation.images.<camera>``, ``action``). Stock CLIs find them with
``--env.discover_packages_path=mimic.envs``::

    lerobot-eval --policy.path=outputs/train/act/checkpoints/last/pretrained_model \\
        --env.discover_packages_path=mimic.envs --env.type=mimic_pick_place \\
        --eval.n_episodes=10 --eval.batch_size=1 --policy.device=cpu
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

from lerobot.configs import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig

from mimic.envs import MOP_ID, MOP_MAX_STEPS, PICK_PLACE_ID, PICK_PLACE_MAX_STEPS, PICK_PLACE_TELEOP_ID
from mimic.envs.rollouts import policy_path, recording_root

PICK_PLACE_STATE, PICK_PLACE_ACTION = 17, 8  # mimic.envs.pick_place: 14 joints, gripper, B; 7 + gripper
TELEOP_STATE, TELEOP_ACTION = 14, 7  # mimic.teleop.pick_place_env: the Vive state; right-arm joints
MOP_STATE, MOP_ACTION = 12, 6
BAXTER_EFFECTORS = ("right", "left")  # BaxterAdapter.end_effectors
MOP_EFFECTORS = ("mop_joint",)  # UR10eMopAdapter.end_effectors
STATE, ENV_STATE, IMAGES = (
    "observation.state",
    "observation.environment_state",
    "observation.images",
)  # mimic.envs.mop: 6 joints pos + vel; 6 joint targets


def _features(
    n_state: int,
    n_action: int,
    cameras: tuple[str, ...],
    size: int,
    n_environment: int = 0,
    effectors: tuple[str, ...] = (),
) -> tuple[dict[str, PolicyFeature], dict[str, str]]:
    """Env features under their dataset keys (the gymnasium observation carries them: see
    :func:`mimic.envs.base.with_dataset_keys`), so ``--eval.recording`` stores mimic's keys."""
    feats = {
        "action": PolicyFeature(type=FeatureType.ACTION, shape=(n_action,)),
        STATE: PolicyFeature(type=FeatureType.STATE, shape=(n_state,)),
    }
    if n_environment:
        feats[ENV_STATE] = PolicyFeature(type=FeatureType.ENV, shape=(n_environment,))
    for e in effectors:  # hand poses [x y z qx qy qz qw]: recorded, so a rollout replays in mimic
        feats[f"observation.eef.{e}"] = PolicyFeature(type=FeatureType.STATE, shape=(7,))
    for cam in cameras:
        feats[f"{IMAGES}.{cam}"] = PolicyFeature(type=FeatureType.VISUAL, shape=(size, size, 3))
    return feats, {k: k for k in feats}


CHECKED = ("observation.state", "observation.environment_state", "observation.images.")


def feature_mismatches(policy_features: dict[str, Any], env_features: dict[str, PolicyFeature]) -> list[str]:
    """The policy's inputs (``config.json`` ``input_features``) that the env does not give as they are."""
    have = {
        k: tuple(ft.shape[2:] + ft.shape[:2]) if ft.type is FeatureType.VISUAL else tuple(ft.shape)
        for k, ft in env_features.items()
    }
    out = []
    for key, ft in policy_features.items():
        if not key.startswith(CHECKED):
            continue
        want = tuple(ft["shape"])
        if key not in have:
            out.append(f"{key} {list(want)} (the env has none)")
        elif have[key] != want:
            out.append(f"{key} {list(want)} (the env gives {list(have[key])})")
    return out


def check_policy(env_type: str, policy_path: str | None, env_features: dict[str, PolicyFeature]) -> None:
    """Refuse, naming each feature, a ``--policy.path`` checkpoint whose inputs this env does not give."""
    if not policy_path or not (Path(policy_path) / "config.json").is_file():
        return
    doc = json.loads((Path(policy_path) / "config.json").read_text())
    bad = feature_mismatches(doc.get("input_features") or {}, env_features)
    if bad:
        raise ValueError(
            f"policy {policy_path} (type {doc.get('type')!r}) takes inputs that env {env_type!r} does not "
            f"give as they are: {'; '.join(bad)}. The env gives: "
            f"{', '.join(f'{k} {list(v.shape)}' for k, v in env_features.items() if k != 'action')}. "
            "Options that change them: --env.cameras, --env.image_size, --env.box_state (the box in "
            "observation.environment_state), --env.operator (a correspondence model's Vive state)"
        )


@dataclass
class _MimicEnv(EnvConfig):
    """What both mimic env types share: cameras, image size, episode length, the gymnasium id."""

    cameras: tuple[str, ...] = ()  # observation.images.<camera>
    image_size: int = 96  # square image side (pixels)
    episode_length: int = 0  # steps before lerobot-eval stops an episode
    n_state: ClassVar[int] = 0  # observation.state size
    n_action: ClassVar[int] = 0  # action size
    env_id: ClassVar[str] = ""  # the gymnasium id

    def __post_init__(self) -> None:
        self.features, self.features_map = _features(
            self.n_state, self.n_action, self.cameras, self.image_size
        )

    @property
    def package_name(self) -> str:
        return "mimic.envs"

    def get_env_processors(self) -> Any:
        """LeRobot's identity pipelines, after checking ``--policy.path``'s inputs against this env's
        features (``lerobot-eval`` builds them once, before the first episode)."""
        check_policy(self.type, policy_path(sys.argv[1:]), self.features)
        return super().get_env_processors()

    @property
    def gym_id(self) -> str:
        return self.env_id

    @property
    def gym_kwargs(self) -> dict[str, Any]:
        return {
            "fps": self.fps,
            "cameras": tuple(self.cameras),
            "image_size": self.image_size,
            "max_episode_steps": self.episode_length,
        }


@EnvConfig.register_subclass("mimic_pick_place")
@dataclass
class PickPlaceEnvConfig(_MimicEnv):
    """``mimic/BaxterPickPlace-v0``; ``operator=true``: ``mimic/BaxterPickPlaceTeleop-v0`` (a correspondence
    model in the loop: ``observation.state`` = the operator's Vive state (14), ``action`` = 7 joints)."""

    task: str | None = "BaxterPickPlace-v0"
    fps: int = 20
    cameras: tuple[str, ...] = ("teleop_view",)
    episode_length: int = PICK_PLACE_MAX_STEPS
    box_state: bool = (
        False  # observation.environment_state = the box centre (x, y, z), for state-only policies
    )
    operator: bool = (
        False  # the simulated VR operator drives: evaluate a correspondence model (mimic_correspondence)
    )
    n_state: ClassVar[int] = PICK_PLACE_STATE
    n_action: ClassVar[int] = PICK_PLACE_ACTION
    env_id: ClassVar[str] = PICK_PLACE_ID
    features: dict[str, PolicyFeature] = field(default_factory=dict)
    features_map: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.operator and self.box_state:
            raise ValueError(
                "mimic_pick_place: --env.operator=true takes no --env.box_state (the operator sees the box)"
            )
        n_state, n_action = (TELEOP_STATE, TELEOP_ACTION) if self.operator else (self.n_state, self.n_action)
        self.features, self.features_map = _features(
            n_state, n_action, self.cameras, self.image_size, 3 if self.box_state else 0, BAXTER_EFFECTORS
        )

    @property
    def gym_id(self) -> str:
        return PICK_PLACE_TELEOP_ID if self.operator else self.env_id

    @property
    def gym_kwargs(self) -> dict[str, Any]:
        if self.operator:
            return super().gym_kwargs
        root = recording_root(sys.argv[1:])  # lerobot-eval --eval.recording=true --output_dir=OUT
        return {**super().gym_kwargs, "box_state": self.box_state, "rollout_root": root}


@EnvConfig.register_subclass("mimic_mop")
@dataclass
class MopEnvConfig(_MimicEnv):
    task: str | None = "UR10eMop-v0"
    fps: int = 30
    cameras: tuple[str, ...] = ("third_person",)
    episode_length: int = MOP_MAX_STEPS
    n_state: ClassVar[int] = MOP_STATE
    n_action: ClassVar[int] = MOP_ACTION
    env_id: ClassVar[str] = MOP_ID
    motion: str | None = None  # one of mimic.data.kinds.mop.MOTIONS, or drawn per episode
    features: dict[str, PolicyFeature] = field(default_factory=dict)
    features_map: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.features, self.features_map = _features(
            self.n_state, self.n_action, self.cameras, self.image_size, effectors=MOP_EFFECTORS
        )

    @property
    def gym_kwargs(self) -> dict[str, Any]:
        root = recording_root(sys.argv[1:])  # lerobot-eval --eval.recording=true --output_dir=OUT
        return {**super().gym_kwargs, "motion": self.motion, "rollout_root": root}
