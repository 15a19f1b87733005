"""The one inference interface of every correspondence model, and their checkpoints.

Every model maps ``observation.state`` to the arm's joints: ``predict(X)`` with ``X`` of shape
``(n, 14)`` or ``(14,)`` returns ``(n, 7)`` or ``(7,)`` radians. Prediction is numpy code over the
saved arrays (for the MLP there is also the torch module it was trained as), so a loaded model
never needs scikit-learn and loading never unpickles: ``model.safetensors`` holds the arrays and
``config.json`` the model name, its hyper-parameters and what it was trained on.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from mimic.errors import CheckpointError
from mimic.policies.checkpoint import load_checkpoint, save_checkpoint

KIND = "correspondence"


@dataclass(frozen=True)
class Standardiser:
    """z-scores of inputs and targets: ``z = (x − μ) / σ`` (σ floored at 1e-8)."""

    x_mean: np.ndarray  # (14,)
    x_std: np.ndarray  # (14,)
    y_mean: np.ndarray  # (7,)
    y_std: np.ndarray  # (7,)

    @classmethod
    def fit(cls, X: np.ndarray, Y: np.ndarray) -> Standardiser:
        return cls(X.mean(0), np.maximum(X.std(0), 1e-8), Y.mean(0), np.maximum(Y.std(0), 1e-8))

    def zx(self, X: np.ndarray) -> np.ndarray:
        return (X - self.x_mean) / self.x_std

    def zy(self, Y: np.ndarray) -> np.ndarray:
        return (Y - self.y_mean) / self.y_std

    def unzy(self, Z: np.ndarray) -> np.ndarray:
        return Z * self.y_std + self.y_mean

    def tensors(self) -> dict[str, np.ndarray]:
        return {"x_mean": self.x_mean, "x_std": self.x_std, "y_mean": self.y_mean, "y_std": self.y_std}

    @classmethod
    def from_tensors(cls, t: dict[str, np.ndarray]) -> Standardiser:
        return cls(*(t[k].astype(np.float64) for k in ("x_mean", "x_std", "y_mean", "y_std")))


STANDARDISER_SHAPES = {"x_mean": (14,), "x_std": (14,), "y_mean": (7,), "y_std": (7,)}


class CorrespondenceModel(Protocol):
    """``predict(state) -> joints``; ``tensors()``/``params()`` are what a checkpoint stores."""

    name: str  # a name of mimic.policies.correspondence.config.MODELS

    def predict(self, X: np.ndarray) -> np.ndarray: ...

    def tensors(self) -> dict[str, np.ndarray]: ...

    def params(self) -> dict[str, Any]: ...


def as_batch(X: np.ndarray) -> tuple[np.ndarray, bool]:
    """``(n, 14)`` float64 view of ``X`` and whether it was a single sample."""
    X = np.asarray(X, dtype=np.float64)
    if X.ndim == 1:
        return X[None, :], True
    if X.ndim != 2 or X.shape[1] != 14:
        raise CheckpointError(
            f"correspondence models take (n, 14) or (14,) states, got shape {list(X.shape)}"
        )
    return X, False


def save_model(
    model: CorrespondenceModel, out_dir: str | Path, config: dict[str, Any], extra: dict[str, Any]
) -> Path:
    """Write ``model`` with its training config (``config``) and provenance (``extra``)."""
    doc = {"model": model.name, "params": model.params(), "train": config}
    return save_checkpoint(out_dir, KIND, doc, model.tensors(), extra)


def load_model(ckpt_dir: str | Path) -> CorrespondenceModel:
    """Load any correspondence checkpoint; the model class comes from ``config.json``."""
    from mimic.policies.correspondence.kernels import KernelExpansionModel, LinearModel
    from mimic.policies.correspondence.mlp import MLPModel

    doc, tensors = load_checkpoint(ckpt_dir, KIND)
    cfg = doc["config"]
    name = cfg.get("model")
    classes = {"linear": LinearModel, "mlp": MLPModel}
    cls = classes.get(name, KernelExpansionModel if str(name).startswith(("kernel-", "svr-")) else None)
    if cls is None:
        raise CheckpointError(f"{ckpt_dir}: unknown correspondence model {name!r} in config.json")
    return cls.from_checkpoint(name, cfg.get("params", {}), tensors, ckpt_dir)


def checkpoint_info(ckpt_dir: str | Path) -> dict[str, Any]:
    """``config.json`` of a checkpoint: ``config`` (model, params, train) and ``extra`` (provenance)."""
    from mimic.policies.checkpoint import read_config

    return read_config(ckpt_dir)
