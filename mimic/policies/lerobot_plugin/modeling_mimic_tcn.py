"""``MimicTcnRewardModel``: mimic's TCN reward (thesis eq. 4.2) as a LeRobot ``PreTrainedRewardModel``.

Built from a ``mimic train tcn`` checkpoint (``tcn_path``: its weights become this model's) and a
human reference (``reference_dataset`` / ``reference_episode``: the third-person video embedded by
:func:`mimic.policies.pilqr.mop.human_embeddings`, as ``mimic train pilqr`` does), or loaded from a
saved reward model folder (``model.safetensors`` holds the TCN and the reference). The reward is
computed by mimic's own cost (:func:`mimic.policies.pilqr.rollout.make_cost`, its ``tcn`` term), on
frames embedded by mimic's own :func:`mimic.policies.tcn.embed.embed_frames`, so it equals the
reward PILQR optimises (tested to 1e-5).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

import numpy as np
import torch
from lerobot.rewards.pretrained import PreTrainedRewardModel
from torch import Tensor

from mimic.config import from_dict, to_dict
from mimic.policies.checkpoint import read_config
from mimic.policies.lerobot_plugin.configuration_mimic_tcn import MimicTcnConfig, missing_view_message
from mimic.policies.pilqr.config import MopCostConfig, PilqrConfig
from mimic.policies.pilqr.mop import LAYOUT, human_embeddings
from mimic.policies.pilqr.rollout import make_cost
from mimic.policies.tcn.config import TcnConfig
from mimic.policies.tcn.embed import embed_frames, load_tcn
from mimic.policies.tcn.model import TCN

FRAME_INDEX = "frame_index"  # the control step t of each observation (LeRobot's per-episode index)


def frames_uint8(images: Tensor) -> np.ndarray:
    """LeRobot camera batch (B, 3, H, W) float in [0, 1] (or uint8) → (B, H, W, 3) uint8, as rendered."""
    x = images.detach().cpu()
    if x.dtype != torch.uint8:
        x = (x.float() * 255.0).round().clamp(0, 255).to(torch.uint8)
    return x.permute(0, 2, 3, 1).numpy()


class MimicTcnRewardModel(PreTrainedRewardModel):
    config_class = MimicTcnConfig
    name = "mimic_tcn"

    def __init__(self, config: MimicTcnConfig, **kwargs: Any) -> None:
        super().__init__(config)
        self.config: MimicTcnConfig = config
        config.validate_features()
        if config.tcn_path:
            self.tcn = load_tcn(config.tcn_path)
            config.tcn_config = json.dumps(read_config(config.tcn_path)["config"])
        elif config.tcn_config:
            self.tcn = TCN(from_dict(TcnConfig, json.loads(config.tcn_config), source="mimic_tcn tcn_config"))
        else:
            raise ValueError("mimic_tcn needs --reward_model.tcn_path (a `mimic train tcn` checkpoint)")
        self.tcn.eval()
        reference = np.zeros((config.horizon, self.tcn.cfg.embed_dim), np.float32)
        if config.reference_dataset:
            demo = human_embeddings(
                config.reference_dataset,
                config.reference_episode,
                self.tcn,
                config.horizon,
                config.control_hz,
            )
            reference = demo.v.astype(np.float32)
        self.register_buffer("reference", torch.as_tensor(reference))

    def pilqr_config(self) -> PilqrConfig:
        c = self.config
        base = PilqrConfig()
        cost = from_dict(
            MopCostConfig, {**to_dict(base.cost), "alpha": c.alpha, "beta": c.beta, "gamma": c.gamma}
        )
        return from_dict(PilqrConfig, {**to_dict(base), "cost": to_dict(cost)}, source="mimic_tcn")

    def embed(self, batch: Mapping[str, Tensor]) -> np.ndarray:
        """(B, embed_dim) TCN embeddings of the batch's ``observation.images.<view>``."""
        key = self.config.image_key
        if key not in batch:
            raise KeyError(missing_view_message(key, batch.keys()))
        return embed_frames(self.tcn, frames_uint8(batch[key]))

    @torch.no_grad()
    def compute_reward(self, batch: dict[str, Tensor]) -> Tensor:
        """``(B,)`` rewards ``−(α r² + β √(γ + r²))`` (eq. 4.2) of each frame against ``v_t``."""
        w = self.embed(batch)
        if FRAME_INDEX not in batch:
            raise KeyError(
                f"reward model 'mimic_tcn' needs {FRAME_INDEX!r} (the control step t of each frame)"
            )
        t = np.asarray(batch[FRAME_INDEX].detach().cpu()).reshape(-1).astype(int)
        v = self.reference.cpu().numpy().astype(float)[np.clip(t, 0, len(self.reference) - 1)]
        X = np.zeros((1, len(w), LAYOUT.dim))
        X[0, :, LAYOUT.w] = w  # one pseudo-rollout whose step b is frame b: cost term b uses v[b]
        cost = make_cost(self.pilqr_config(), v).terms(X)["tcn"][0]
        return torch.as_tensor(-cost, dtype=torch.float32, device=batch[self.config.image_key].device)

    def forward(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict[str, Any]]:
        raise ValueError(
            "mimic_tcn is not trained by lerobot-train: train the TCN with `mimic train tcn` and pass it "
            "as --reward_model.tcn_path"
        )
