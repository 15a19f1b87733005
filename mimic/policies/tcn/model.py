"""The TCN network: backbone → 2 conv layers → spatial softmax → fully connected → embedding.

Input: frames (B, 3, H, W) float in [0, 1] (RGB). Output: embeddings (B, embed_dim), unit-norm when
``l2_normalize``. The backbone is either a small CNN trained from scratch (the CPU default) or
torchvision's InceptionV3 up to ``Mixed_5d`` (thesis Fig. 12, Sermanet et al. 2018) with its ImageNet
weights read from a local safetensors file (never downloaded).

Spatial softmax (Levine et al. 2016): for each of the C feature maps ``a_c(i, j)``,
``s_c = softmax_ij(a_c / τ)`` and the keypoint is ``(Σ s_c x_j, Σ s_c y_i)`` with x, y in [-1, 1];
``τ`` is learned.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from torch import nn

from mimic.errors import CheckpointError
from mimic.policies.tcn.config import TcnConfig

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


class SpatialSoftmax(nn.Module):
    """(B, C, H, W) feature maps → (B, 2C) expected image coordinates ``[x_1..x_C, y_1..y_C]``."""

    def __init__(self, temperature: float = 0.05) -> None:
        super().__init__()
        # a sharp initial softmax: with τ = 1 the near-uniform initial feature maps put every keypoint
        # at the image centre, all embeddings coincide and the triplet hinge has no gradient
        self.log_temperature = nn.Parameter(torch.full((1,), float(np.log(temperature))))

    def forward(self, a: torch.Tensor) -> torch.Tensor:
        B, C, H, W = a.shape
        s = torch.softmax(a.reshape(B, C, H * W) / self.log_temperature.exp(), dim=-1).reshape(B, C, H, W)
        xs = torch.linspace(-1.0, 1.0, W, device=a.device, dtype=a.dtype)
        ys = torch.linspace(-1.0, 1.0, H, device=a.device, dtype=a.dtype)
        x = (s.sum(dim=2) * xs).sum(dim=-1)
        y = (s.sum(dim=3) * ys).sum(dim=-1)
        return torch.cat([x, y], dim=1)


def small_backbone() -> tuple[nn.Module, int]:
    """A 3-layer CNN (stride 4 overall, ~2.4 M multiply-adds per 32x32 frame) from scratch; (module, channels)."""
    layers = [
        nn.Conv2d(3, 16, 5, stride=2, padding=2), nn.ReLU(),
        nn.Conv2d(16, 32, 3, stride=2, padding=1), nn.ReLU(),
        nn.Conv2d(32, 32, 3, padding=1), nn.ReLU(),
    ]  # fmt: skip
    return nn.Sequential(*layers), 32


class InceptionTrunk(nn.Module):
    """torchvision InceptionV3 from ``Conv2d_1a_3x3`` to ``Mixed_5d`` (288 channels)."""

    NAMES = (
        "Conv2d_1a_3x3", "Conv2d_2a_3x3", "Conv2d_2b_3x3", "maxpool1", "Conv2d_3b_1x1", "Conv2d_4a_3x3",
        "maxpool2", "Mixed_5b", "Mixed_5c", "Mixed_5d",
    )  # fmt: skip

    mean: torch.Tensor  # buffers (register_buffer), (1, 3, 1, 1)
    std: torch.Tensor

    def __init__(self, net: nn.Module) -> None:
        super().__init__()
        self.layers = nn.Sequential(*[getattr(net, n) for n in self.NAMES])
        self.register_buffer("mean", torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1))
        self.register_buffer("std", torch.tensor(IMAGENET_STD).view(1, 3, 1, 1))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.layers((x - self.mean) / self.std)


def inception_backbone(weights_file: str | Path | None) -> tuple[nn.Module, int]:
    """InceptionV3 trunk; ``weights_file``: a safetensors ``state_dict`` of ``torchvision.models.inception_v3``."""
    from torchvision.models import inception_v3

    net = inception_v3(weights=None, aux_logits=True, init_weights=weights_file is None)
    if weights_file is not None:
        from safetensors.torch import load_file

        path = Path(weights_file)
        if not path.is_file():
            raise CheckpointError(f"--backbone-weights {path}: file does not exist")
        try:
            state = load_file(str(path))
        except Exception as e:  # safetensors raises its own error types
            raise CheckpointError(f"{path}: not a readable safetensors file: {e}") from e
        missing, unexpected = net.load_state_dict(state, strict=False)
        trunk_missing = [k for k in missing if k.split(".")[0] in InceptionTrunk.NAMES]
        if trunk_missing or unexpected:
            raise CheckpointError(
                f"{path}: not an InceptionV3 state_dict: missing {trunk_missing[:5]}, unexpected {list(unexpected)[:5]}"
            )
    return InceptionTrunk(net), 288


class TCN(nn.Module):
    """``f(x)``: frames (B, 3, H, W) in [0, 1] → embeddings (B, embed_dim)."""

    def __init__(self, cfg: TcnConfig, backbone_weights: str | Path | None = None) -> None:
        super().__init__()
        self.cfg = cfg
        if cfg.backbone == "inception":
            self.backbone, ch = inception_backbone(backbone_weights)
            if cfg.freeze_backbone:
                self.backbone.requires_grad_(False)
        else:
            self.backbone, ch = small_backbone()
        width = 32 if cfg.backbone == "small" else 64
        self.head = nn.Sequential(
            nn.Conv2d(ch, width, 3, padding=1), nn.ReLU(), nn.Conv2d(width, cfg.keypoints, 3, padding=1)
        )
        self.spatial_softmax = SpatialSoftmax()
        self.fc = nn.Linear(2 * cfg.keypoints, cfg.embed_dim)
        nn.init.zeros_(self.fc.bias)  # a large bias would make every normalised embedding the same

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self.cfg.backbone == "small":
            x = (x - 0.5) / 0.25
        e = self.fc(self.spatial_softmax(self.head(self.backbone(x))))
        return nn.functional.normalize(e, dim=1) if self.cfg.l2_normalize else e


def triplet_loss(
    a: torch.Tensor, p: torch.Tensor, n: torch.Tensor, margin: float, positive_weight: float = 0.0
) -> torch.Tensor:
    """Hinge on eq. 4.1: ``mean(max(0, ‖f(a) − f(p)‖² − ‖f(a) − f(n)‖² + α))``, plus
    ``positive_weight · mean(‖f(a) − f(p)‖²)`` (``TcnConfig.positive_weight``; 0 is eq. 4.1)."""
    d_ap = (a - p).pow(2).sum(dim=1)
    d_an = (a - n).pow(2).sum(dim=1)
    loss = torch.relu(d_ap - d_an + margin).mean()
    return loss + positive_weight * d_ap.mean() if positive_weight else loss
