"""Trained TCNs: checkpoint save/load, batch embedding, and the cross-view alignment metric.

Alignment accuracy (TCN quality on held-out demonstrators): for every third-person frame ``t`` of a
take, retrieve the first-person frame ``s* = argmin_s ‖f(third_t) − f(first_s)‖`` of the same take;
the retrieval is correct when ``|s* − t| ≤ k``. Chance is the same fraction for a uniformly random
``s``: ``1/T² Σ_t |{s : |s − t| ≤ k}|``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch

from mimic.config import from_dict, to_dict
from mimic.errors import CheckpointError, SimulationError
from mimic.policies.checkpoint import load_checkpoint, read_config, save_checkpoint
from mimic.policies.tcn.config import TcnConfig
from mimic.policies.tcn.data import Take, resize_frames, to_tensor
from mimic.policies.tcn.model import TCN

KIND = "tcn"


def save_tcn(out: str | Path, model: TCN, extra: dict[str, Any]) -> Path:
    tensors = {k: v.detach().cpu().numpy() for k, v in model.state_dict().items()}
    return save_checkpoint(out, KIND, to_dict(model.cfg), tensors, extra)


def load_tcn(ckpt_dir: str | Path, *, image_size: int | None = None) -> TCN:
    """The TCN of a ``mimic train tcn`` checkpoint folder, in eval mode (every tensor shape checked).

    ``image_size``: the size of the frames the caller renders for it (the PILQR reward renders the
    robot's first-person camera at its ``image_size``); a TCN trained at another size is refused,
    since its embedding of frames scaled up or down is not the one it learned.
    A checkpoint whose ``views`` are not a view set the TCN knows is refused by its config.
    """
    cfg = tcn_config(ckpt_dir, image_size=image_size)
    model = TCN(cfg)
    expected = {k: tuple(v.shape) for k, v in model.state_dict().items()}
    _, tensors = load_checkpoint(ckpt_dir, KIND, expected)
    model.load_state_dict({k: torch.from_numpy(np.array(v)) for k, v in tensors.items()})
    return model.eval()


def tcn_config(ckpt_dir: str | Path, *, image_size: int | None = None) -> TcnConfig:
    """The checkpoint's :class:`TcnConfig` (validated), refusing another ``image_size`` (see :func:`load_tcn`)."""

    cfg = from_dict(TcnConfig, read_config(ckpt_dir)["config"], source=f"{ckpt_dir}/config.json")
    if image_size is not None and image_size != cfg.image_size:
        raise CheckpointError(
            f"{ckpt_dir}/config.json: the TCN was trained on {cfg.image_size}x{cfg.image_size} frames "
            f"(image_size = {cfg.image_size}), but its input here is rendered at {image_size}x{image_size}; "
            f"train the TCN with image_size = {image_size} or render at {cfg.image_size}"
        )
    return cfg


@torch.no_grad()
def embed_frames(model: TCN, frames: np.ndarray, batch: int = 64) -> np.ndarray:
    """(N, H, W, 3) uint8 frames (any size; resized to the TCN's) → (N, embed_dim) float32."""
    size = model.cfg.image_size
    out = []
    for i in range(0, len(frames), batch):
        chunk = resize_frames(np.asarray(frames[i : i + batch]), size)
        out.append(model(to_tensor(chunk)).numpy())
    return np.concatenate(out) if out else np.zeros((0, model.cfg.embed_dim), np.float32)


def embed_batch(model: TCN, frames: np.ndarray) -> np.ndarray:
    """(B, S, S, 3) uint8 frames at the TCN's size → (B, embed_dim) float32, in one forward pass.

    The fast path of :func:`embed_frames` for frames already at ``image_size`` (PILQR's robot views,
    rendered at that size): no resize, no copy to NCHW (the permuted view of the NHWC frames is
    channels-last memory, which the convolutions take as it is), under ``torch.inference_mode``.
    Equal to :func:`embed_frames` to float32 rounding (batched convolutions sum in another order).
    """
    size = model.cfg.image_size
    if frames.ndim != 4 or frames.shape[1:] != (size, size, 3) or frames.dtype != np.uint8:
        raise SimulationError(
            f"embed_batch: the TCN takes (B, {size}, {size}, 3) uint8 frames, got {frames.shape} {frames.dtype}"
        )
    with torch.inference_mode():
        x = torch.from_numpy(frames).permute(0, 3, 1, 2).float().div_(255.0)
        return model(x).numpy()


def alignment(e_third: np.ndarray, e_first: np.ndarray, k: int) -> tuple[float, float]:
    """(accuracy, chance) of nearest-neighbour retrieval third → first within ±k frames."""
    T = len(e_third)
    d = ((e_third[:, None, :] - e_first[None, :, :]) ** 2).sum(-1)
    s = d.argmin(axis=1)
    t = np.arange(T)
    acc = float(np.mean(np.abs(s - t) <= k))
    window = np.minimum(t + k, T - 1) - np.maximum(t - k, 0) + 1
    return acc, float(window.sum() / T**2)


def takes_alignment(model: TCN, takes: list[Take], k: int) -> tuple[float, float]:
    """Frame-weighted mean (accuracy, chance) of :func:`alignment` over takes."""
    accs, chances, n = 0.0, 0.0, 0
    for take in takes:
        acc, chance = alignment(embed_frames(model, take.third), embed_frames(model, take.first), k)
        accs, chances, n = (
            accs + acc * len(take.third),
            chances + chance * len(take.third),
            n + len(take.third),
        )
    return accs / max(n, 1), chances / max(n, 1)
