"""A supervised bound on where the mop is in the human's frames: the TCN's network trained with labels.

The TCN reward compares the robot's embedding with the human's third-person embedding ``v_t``, so
the reward can rank paths a few cm apart only if ``v_t`` carries the mop's position to that
precision. This probe asks how well the TCN's own network (same backbone, head and spatial
softmax, at the same image size) locates the mop head in a camera's frames when it is trained
*with* the true box-frame position (u, v) as its target: a regression, not a triplet loss. Trained
on some people and scored on people it never saw, its error is what the frames at that size, that
architecture and that many people can tell; a label-free embedding is not expected to do better.

Per take it reports the per-frame error and the **bias**, the mean error over the take: a
constant offset of the robot's path (the 2–20 cm perturbations of
:mod:`mimic.policies.pilqr.perturb`) can only be told from the human's path where the bias is
below the offset.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from mimic.errors import DatasetError
from mimic.policies.tcn.config import TcnConfig
from mimic.policies.tcn.data import to_tensor
from mimic.policies.tcn.model import TCN


@dataclass(frozen=True)
class LabelledFrames:
    """One take's frames (n, S, S, 3) uint8 and the mop head's box-frame position (n, 2) in m."""

    frames: np.ndarray
    uv_m: np.ndarray
    person: str


def _check(name: str, t: LabelledFrames, size: int) -> None:
    if t.frames.ndim != 4 or t.frames.shape[1:] != (size, size, 3) or t.frames.dtype != np.uint8:
        raise DatasetError(
            f"{name}: frames must be (n, {size}, {size}, 3) uint8, got {t.frames.shape} {t.frames.dtype}"
        )
    if t.uv_m.shape != (len(t.frames), 2) or not np.isfinite(t.uv_m).all():
        raise DatasetError(f"{name}: uv_m must be finite, shape ({len(t.frames)}, 2), got {t.uv_m.shape}")


def fit_probe(
    train: Mapping[str, LabelledFrames],
    size: int,
    steps: int = 4000,
    batch: int = 32,
    lr: float = 1e-3,
    seed: int = 0,
    cfg: TcnConfig | None = None,
    colour_jitter: float = 0.0,
    progress: bool = False,
) -> tuple[Any, np.ndarray, np.ndarray]:
    """The TCN network of ``cfg`` (default recipe) with a 2-d, unnormalised output, fitted by mean
    squared error to the standardised positions of ``train``. Returns (net, label mean, label std).

    ``colour_jitter`` j > 0 multiplies each training frame's channels by gains drawn from
    [1 − j, 1 + j] (clothing and skin of other colours); geometry is never augmented, since the
    target is where the mop is in the image.
    """
    import torch

    if not train:
        raise DatasetError("the probe needs at least one training take")
    if steps < 1 or batch < 1:
        raise DatasetError(f"steps and batch must be >= 1, got steps {steps}, batch {batch}")
    if not 0.0 <= colour_jitter < 1.0:
        raise DatasetError(f"colour_jitter must be in [0, 1), got {colour_jitter}")
    for name, t in train.items():
        _check(name, t, size)
    X = np.concatenate([t.frames for t in train.values()])
    Y = np.concatenate([t.uv_m for t in train.values()]).astype(np.float32)
    mu, sd = Y.mean(0), np.maximum(Y.std(0), 1e-6)
    Yn = torch.from_numpy((Y - mu) / sd)
    base = cfg or TcnConfig()
    torch.manual_seed(seed)
    net = TCN(dataclasses.replace(base, image_size=size, embed_dim=2, l2_normalize=False))
    opt = torch.optim.Adam(net.parameters(), lr=lr)
    rng = np.random.default_rng(seed)
    t0 = time.time()
    for s in range(steps):
        i = rng.integers(0, len(X), batch)
        x = to_tensor(X[i])
        if colour_jitter > 0:
            gains = rng.uniform(1 - colour_jitter, 1 + colour_jitter, size=(batch, 3, 1, 1))
            x = (x * torch.from_numpy(gains.astype(np.float32))).clamp_(0.0, 1.0)
        loss = ((net(x) - Yn[i]) ** 2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        if progress and (s % 500 == 0 or s == steps - 1):
            print(
                f"probe: step {s + 1}/{steps}, loss {loss.item():.4f}, {time.time() - t0:.0f} s", flush=True
            )
    net.eval()
    return net, mu, sd


def predict(net: Any, frames: np.ndarray, mu: np.ndarray, sd: np.ndarray) -> np.ndarray:
    """The probe's box-frame positions (n, 2) in m for frames (n, S, S, 3) uint8."""
    import torch

    with torch.inference_mode():
        out = [net(to_tensor(frames[j : j + 256])).numpy() for j in range(0, len(frames), 256)]
    return np.concatenate(out).astype(float) * sd + mu


def take_errors(pred_uv: np.ndarray, uv_m: np.ndarray) -> dict[str, list[float]]:
    """Per axis (u, v), in cm: the per-frame RMS error, the median absolute error and the bias
    (mean error) of one take."""
    e = (np.asarray(pred_uv, float) - np.asarray(uv_m, float)) * 100.0
    return {
        "rms_cm": np.sqrt((e**2).mean(0)).round(3).tolist(),
        "median_abs_cm": np.median(np.abs(e), 0).round(3).tolist(),
        "bias_cm": e.mean(0).round(3).tolist(),
    }


def summarise(rows: Mapping[str, Mapping[str, Any]]) -> dict[str, Any]:
    """Over takes: the RMS of the per-take biases and the median per-frame RMS, per axis (cm), and
    the share of takes whose |bias| is below 1, 2 and 5 cm on both axes."""
    b = np.array([r["bias_cm"] for r in rows.values()], float)
    rms = np.array([r["rms_cm"] for r in rows.values()], float)
    worst = np.abs(b).max(axis=1)
    return {
        "takes": len(b),
        "bias_rms_cm": np.sqrt((b**2).mean(0)).round(3).tolist(),
        "frame_rms_median_cm": np.median(rms, 0).round(3).tolist(),
        "bias_below": {f"{d} cm": float(np.mean(worst < d)) for d in (1, 2, 5)},
    }


def run_probe(
    train: Mapping[str, LabelledFrames],
    test: Mapping[str, LabelledFrames],
    size: int,
    **fit: Any,
) -> dict[str, Any]:
    """Fit on ``train``, score every take of ``train`` and ``test``: per-take errors and summaries."""
    if not test:
        raise DatasetError("the probe needs at least one test take")
    for name, t in test.items():
        _check(name, t, size)
    overlap = {t.person for t in train.values()} & {t.person for t in test.values()}
    if overlap:
        raise DatasetError(f"people {sorted(overlap)} are in both the probe's training and test takes")
    net, mu, sd = fit_probe(train, size, **fit)
    out: dict[str, Any] = {"size": size, "train_frames": int(sum(len(t.frames) for t in train.values()))}
    for split, takes in (("train", train), ("test", test)):
        rows = {
            k: {"person": t.person, **take_errors(predict(net, t.frames, mu, sd), t.uv_m)}
            for k, t in takes.items()
        }
        out[split] = {"summary": summarise(rows), "takes": rows}
    return out
