"""``MimicPilqrPolicy``: the PILQR controller as a LeRobot ``PreTrainedPolicy``.

``select_action`` returns the mean action ``u_t = K_t x_t + k_t`` of step ``t`` (calls since
``reset``; the last step's gains after the horizon), as
:class:`mimic.policies.pilqr.policy.PilqrPolicy`. The buffers carry the mimic checkpoint's
tensor names (``K``, ``k``, ``Sigma``, ``human_embedding``, ``human_frame_index``).
"""

from __future__ import annotations

from typing import Any

import torch
from lerobot.policies.pretrained import PreTrainedPolicy
from torch import Tensor

from mimic.policies.lerobot_plugin.common import HashedWeights
from mimic.policies.lerobot_plugin.configuration_mimic_pilqr import MimicPilqrConfig
from mimic.policies.pilqr.mop import LAYOUT


class MimicPilqrPolicy(HashedWeights, PreTrainedPolicy):
    config_class = MimicPilqrConfig
    name = "mimic_pilqr"

    def __init__(self, config: MimicPilqrConfig, **kwargs: Any) -> None:
        super().__init__(config)
        config.validate_features()
        self.config: MimicPilqrConfig = config
        T, dX, dU = config.horizon, LAYOUT.dim, LAYOUT.n_joints
        self.register_buffer("K", torch.zeros(T, dU, dX, dtype=torch.float64))
        self.register_buffer("k", torch.zeros(T, dU, dtype=torch.float64))
        self.register_buffer("Sigma", torch.eye(dU, dtype=torch.float64).repeat(T, 1, 1))
        self.register_buffer("human_embedding", torch.zeros(T, LAYOUT.embed_dim, dtype=torch.float64))
        self.register_buffer("human_frame_index", torch.zeros(T, dtype=torch.int64))
        self.t = 0

    def forward(self, batch: dict[str, Tensor], reduction: str = "mean") -> tuple[Tensor, dict[str, Any]]:
        raise ValueError(
            "mimic_pilqr is trained by `mimic train pilqr` (PILQR needs the simulator), not by lerobot-train"
        )

    @torch.no_grad()
    def select_action(self, batch: dict[str, Tensor], **kwargs: Any) -> Tensor:
        tau = min(self.t, self.config.horizon - 1)
        self.t += 1
        x = batch["observation.state"].to(torch.float64)
        return (x @ self.K[tau].T + self.k[tau]).float()

    @torch.no_grad()
    def predict_action_chunk(self, batch: dict[str, Tensor], **kwargs: Any) -> Tensor:
        return self.select_action(batch)[:, None, :]

    def reset(self) -> None:
        self.t = 0

    def get_optim_params(self) -> dict:
        return self.parameters()  # none: the controller has only buffers
