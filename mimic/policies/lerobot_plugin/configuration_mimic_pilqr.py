"""``mimic_pilqr``: the LeRobot config of the PILQR mop controller."""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.configs import PreTrainedConfig
from lerobot.configs.types import NormalizationMode
from lerobot.optim import AdamConfig

from mimic.policies.lerobot_plugin.common import require_feature
from mimic.policies.pilqr.mop import LAYOUT


@PreTrainedConfig.register_subclass("mimic_pilqr")
@dataclass
class MimicPilqrConfig(PreTrainedConfig):
    """The time-varying linear-Gaussian controller of ``mimic train pilqr`` (thesis ch. 4)."""

    horizon: int = 30  # control steps T of the controller
    mimic_config: str = "{}"  # the mimic checkpoint's config.json document (JSON), kept whole
    # accepted and ignored: `lerobot-eval --policy.path=DIR --policy.discover_packages_path=...` hands
    # every --policy.* option to the loaded config (LeRobot 0.6.1 filters it only from the top level)
    discover_packages_path: str | None = None
    model_sha256: str | None = None  # SHA-256 of model.safetensors, set when saved
    normalization_mapping: dict[str, NormalizationMode] = field(
        default_factory=lambda: {"STATE": NormalizationMode.IDENTITY, "ACTION": NormalizationMode.IDENTITY}
    )

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.horizon < 1:
            raise ValueError(f"mimic_pilqr horizon must be >= 1, got {self.horizon}")

    def get_optimizer_preset(self) -> AdamConfig:
        return AdamConfig(lr=0.0)  # nothing to optimise: PILQR is trained by `mimic train pilqr`

    def get_scheduler_preset(self) -> None:
        return None

    def validate_features(self) -> None:
        require_feature(self.input_features, "observation.state", (LAYOUT.dim,), self.type)
        require_feature(self.output_features, "action", (LAYOUT.n_joints,), self.type)

    @property
    def observation_delta_indices(self) -> None:
        return None

    @property
    def action_delta_indices(self) -> None:
        return None

    @property
    def reward_delta_indices(self) -> None:
        return None
