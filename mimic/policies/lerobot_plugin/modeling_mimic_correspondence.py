"""``MimicCorrespondencePolicy``: the correspondence models as a LeRobot ``PreTrainedPolicy``.

On standardised inputs ``z = (x − μ_x) / σ_x`` and targets (the dataset's mean/std, kept as
buffers): mlp = mimic's network (:func:`~mimic.policies.correspondence.mlp.build_torch`, thesis
§2.3.3), linear = one ``Linear(14, 7)``, kernel ridge / SVR = ``K(z, S) A + c`` over the support
points of a mimic fit. ``forward`` is the MSE of eq. 2.4 on standardised targets, the loss of
``mimic train correspondence``; ``select_action`` returns ``σ_y ẑ + μ_y`` (rad).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import torch
from lerobot.policies.pretrained import PreTrainedPolicy
from torch import Tensor, nn

from mimic.policies.correspondence.config import N_IN, N_OUT
from mimic.policies.correspondence.kernels import KERNELS
from mimic.policies.correspondence.mlp import build_torch
from mimic.policies.lerobot_plugin.common import HashedWeights
from mimic.policies.lerobot_plugin.configuration_mimic_correspondence import (
    TRAINABLE,
    MimicCorrespondenceConfig,
)

STATE, ACTION = "observation.state", "action"


def _stat(stats: Mapping[str, Any] | None, key: str, which: str, n: int, default: float) -> Tensor:
    value = (stats or {}).get(key, {}).get(which)
    if value is None:
        return torch.full((n,), default, dtype=torch.float32)
    return torch.as_tensor(np.asarray(value, dtype=np.float32).reshape(n))


class MimicCorrespondencePolicy(HashedWeights, PreTrainedPolicy):
    config_class = MimicCorrespondenceConfig
    name = "mimic_correspondence"

    def __init__(
        self, config: MimicCorrespondenceConfig, dataset_stats: Mapping[str, Any] | None = None, **kwargs: Any
    ) -> None:
        super().__init__(config)
        config.validate_features()
        self.config: MimicCorrespondenceConfig = config
        meta = kwargs.get("dataset_meta")  # lerobot-train's LeRobotDatasetMetadata (make_policy)
        root = getattr(meta, "root", None)
        if config.dataset_root is None and root is not None:
            config.dataset_root = str(root)
        self.register_buffer("x_mean", _stat(dataset_stats, STATE, "mean", N_IN, 0.0))
        self.register_buffer("x_std", _stat(dataset_stats, STATE, "std", N_IN, 1.0).clamp_min(1e-8))
        self.register_buffer("y_mean", _stat(dataset_stats, ACTION, "mean", N_OUT, 0.0))
        self.register_buffer("y_std", _stat(dataset_stats, ACTION, "std", N_OUT, 1.0).clamp_min(1e-8))
        if config.model == "mlp":
            self.net = build_torch(config.depth, config.width)
        elif config.model == "linear":
            self.net = nn.Sequential(nn.Linear(N_IN, N_OUT))
        else:
            m = config.n_support
            self.register_buffer("S", torch.zeros(m, N_IN))
            self.register_buffer("A", torch.zeros(m, N_OUT))
            self.register_buffer("c", torch.zeros(N_OUT))

    def _z_pred(self, x: Tensor) -> Tensor:
        z = (x.float() - self.x_mean) / self.x_std
        if self.config.model in TRAINABLE:
            return self.net(z)
        kind, degree = KERNELS[self.config.model]
        if kind == "rbf":
            K = torch.exp(-self.config.gamma * torch.cdist(z, self.S).square())
        else:
            K = (self.config.gamma * z @ self.S.T + self.config.coef0) ** degree
        return K @ self.A + self.c

    def forward(self, batch: dict[str, Tensor], reduction: str = "mean") -> tuple[Tensor, dict[str, Any]]:
        if self.config.model not in TRAINABLE:
            raise ValueError(
                f"mimic_correspondence model {self.config.model!r} is a closed-form fit: train it with "
                "`mimic train correspondence` and export it (lerobot-train fits mlp and linear)"
            )
        target = (batch[ACTION].float() - self.y_mean) / self.y_std
        err = (self._z_pred(batch[STATE]) - target) ** 2
        loss = err.mean() if reduction == "mean" else err.mean(dim=-1)
        return loss, {"mse_standardised": float(err.mean().detach())}

    @torch.no_grad()
    def select_action(self, batch: dict[str, Tensor], **kwargs: Any) -> Tensor:
        return self._z_pred(batch[STATE]) * self.y_std + self.y_mean

    @torch.no_grad()
    def predict_action_chunk(self, batch: dict[str, Tensor], **kwargs: Any) -> Tensor:
        return self.select_action(batch)[:, None, :]

    def reset(self) -> None:
        """Memoryless: nothing to reset."""

    def get_optim_params(self) -> dict:
        return self.parameters()  # lerobot annotates dict; its optimisers take an iterable
