"""What every correspondence model shares: the z-score standardiser, the inference protocol and
the batch convention (``(n, 14)`` or ``(14,)`` states). The model families (:mod:`.kernels`,
:mod:`.mlp`) build on it and :mod:`.model` saves and loads them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from mimic.errors import CheckpointError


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
