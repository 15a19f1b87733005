"""``mimic_tcn``: the chapter-4 TCN reward as a LeRobot reward model (``--reward_model.type=mimic_tcn``).

The reward of frame ``t`` is minus the TCN term of the PILQR cost (thesis eq. 4.2), computed by
mimic's own cost (:func:`mimic.policies.pilqr.rollout.make_cost`):
``r_t = −(α ‖w_t − v_t‖² + β √(γ + ‖w_t − v_t‖²))``, where ``w_t`` is the TCN embedding of the robot's
camera frame (``observation.images.<view>``, the first-person view as in PILQR) and ``v_t`` the
embedding of the human's third-person video at control step ``t`` (``frame_index``).
"""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.configs.rewards import RewardModelConfig

from mimic.policies.pilqr.config import MopCostConfig, PilqrConfig

_COST, _PILQR = MopCostConfig(), PilqrConfig()


@RewardModelConfig.register_subclass("mimic_tcn")
@dataclass
class MimicTcnConfig(RewardModelConfig):
    """A ``mimic train tcn`` checkpoint and a human reference, as a LeRobot reward model."""

    tcn_path: str | None = None  # a `mimic train tcn` checkpoint folder (its weights are copied in)
    tcn_config: str | None = None  # its config.json "config" (JSON), kept so the model loads without it
    view: str = "first_person"  # the robot camera the TCN embeds: observation.images.<view>
    reference_dataset: str | None = None  # a mop-video dataset: the human's third-person video
    reference_episode: int = 0  # its episode whose embeddings are v_t
    horizon: int = _PILQR.horizon  # control steps of the reference (v has this many rows)
    control_hz: float = _PILQR.control_hz  # control rate the reference is sampled at
    alpha: float = _COST.alpha  # eq. 4.2 weights (mimic's PILQR defaults)
    beta: float = _COST.beta
    gamma: float = _COST.gamma

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.horizon < 1 or self.control_hz <= 0:
            raise ValueError(
                f"mimic_tcn: horizon must be >= 1 and control_hz > 0, got {self.horizon}, {self.control_hz}"
            )

    @property
    def image_key(self) -> str:
        return f"observation.images.{self.view}"

    def validate_features(self) -> None:
        """A dataset (``input_features``) without the view the TCN embeds is refused, naming it."""
        if self.input_features and self.image_key not in self.input_features:
            raise ValueError(missing_view_message(self.image_key, self.input_features))


def missing_view_message(key: str, have: object) -> str:
    names = ", ".join(sorted(str(k) for k in have)) if have else "(none)"  # type: ignore[attr-defined]
    return (
        f"reward model 'mimic_tcn' embeds the camera feature {key!r} (the robot view its TCN reward "
        f"is computed on), which this input does not have; it has: {names}"
    )
