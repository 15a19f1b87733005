"""``mimic_correspondence``: the LeRobot config of the correspondence models."""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.configs import PreTrainedConfig
from lerobot.configs.types import NormalizationMode
from lerobot.optim import AdamConfig

from mimic.policies.correspondence.config import MODELS, N_IN, N_OUT, MLPConfig
from mimic.policies.lerobot_plugin.common import require_feature

TRAINABLE = ("mlp", "linear")  # fit by gradient descent; kernel ridge / SVR are closed-form fits


@PreTrainedConfig.register_subclass("mimic_correspondence")
@dataclass
class MimicCorrespondenceConfig(PreTrainedConfig):
    """Vive → Baxter joint correspondence (thesis ch. 2) as a LeRobot policy."""

    model: str = "mlp"  # one of mimic's MODELS; lerobot-train fits mlp and linear
    arm: str = "right"  # the arm whose joints ``action`` holds (mimic's teleop checks it)
    depth: int = MLPConfig.depth  # mlp: sigmoid hidden layers (thesis: 5)
    width: int = MLPConfig.width  # mlp: units per hidden layer (thesis: 64)
    n_support: int = 0  # kernel / svr: support points (set when exported from mimic)
    gamma: float = 1.0 / N_IN  # kernel / svr: kernel scale on standardised inputs
    coef0: float = 1.0  # kernel / svr: polynomial offset
    optimizer_lr: float = MLPConfig.lr  # Adam, as mimic train correspondence
    # z-scores are computed inside the model from the dataset stats: the processors pass through
    dataset_root: str | None = None  # the training dataset (set by lerobot-train from its metadata)
    # accepted and ignored: `lerobot-eval --policy.path=DIR --policy.discover_packages_path=...` hands
    # every --policy.* option to the loaded config (LeRobot 0.6.1 filters it only from the top level)
    discover_packages_path: str | None = None
    model_sha256: str | None = None  # SHA-256 of model.safetensors, set when saved
    normalization_mapping: dict[str, NormalizationMode] = field(
        default_factory=lambda: {
            "STATE": NormalizationMode.IDENTITY,
            "ACTION": NormalizationMode.IDENTITY,
            "VISUAL": NormalizationMode.IDENTITY,
            "ENV": NormalizationMode.IDENTITY,
        }
    )

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.model not in MODELS:
            raise ValueError(
                f"mimic_correspondence model must be one of {', '.join(MODELS)}, got {self.model!r}"
            )
        if self.arm not in ("right", "left"):
            raise ValueError(f"mimic_correspondence arm must be right or left, got {self.arm!r}")
        if not 0 <= self.depth <= 20 or self.width < 1:
            raise ValueError(
                f"mimic_correspondence depth must be in 0..20 and width >= 1, got {self.depth}, {self.width}"
            )

    def get_optimizer_preset(self) -> AdamConfig:
        return AdamConfig(lr=self.optimizer_lr, weight_decay=0.0)

    def get_scheduler_preset(self) -> None:
        return None

    def validate_features(self) -> None:
        require_feature(self.input_features, "observation.state", (N_IN,), self.type)
        require_feature(self.output_features, "action", (N_OUT,), self.type)

    @property
    def observation_delta_indices(self) -> None:
        return None

    @property
    def action_delta_indices(self) -> None:
        return None

    @property
    def reward_delta_indices(self) -> None:
        return None
