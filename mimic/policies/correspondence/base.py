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

    x_mean: np.ndarray  # (n_in,): 14 for both controllers, 6 for one arm's features
    x_std: np.ndarray  # (n_in,)
    y_mean: np.ndarray  # (n_out,): 7 joints, or 6 for a hand pose
    y_std: np.ndarray  # (n_out,)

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


STANDARDISER_SHAPES = {"x_mean": (14,), "x_std": (14,), "y_mean": (7,), "y_std": (7,)}  # the thesis layout


def standardiser_shapes(n_in: int, n_out: int) -> dict[str, tuple[int, ...]]:
    """Tensor shapes of a :class:`Standardiser` for ``n_in`` inputs and ``n_out`` targets."""
    return {"x_mean": (n_in,), "x_std": (n_in,), "y_mean": (n_out,), "y_std": (n_out,)}


def dims_of(t: dict[str, np.ndarray], where: object) -> tuple[int, int]:
    """``(n_in, n_out)`` of a checkpoint's standardiser tensors (a clear error when they are absent)."""
    if "x_mean" not in t or "y_mean" not in t:
        raise CheckpointError(f"{where}: missing tensors 'x_mean' / 'y_mean' (the standardiser)")
    return int(np.size(t["x_mean"])), int(np.size(t["y_mean"]))


class CorrespondenceModel(Protocol):
    """``predict(inputs) -> outputs``; ``tensors()``/``params()`` are what a checkpoint stores.

    A regressor (linear, kernel, SVR, MLP) maps ``(n, n_in)`` to ``(n, n_out)``; the policy's model
    (:class:`~.mapping.CorrespondenceMap`) maps ``observation.state`` ``(n, 14)`` to joints ``(n, 7)``.
    """

    @property
    def name(self) -> str: ...  # a name of config.MODELS (a map: its row label)

    def predict(self, X: np.ndarray) -> np.ndarray: ...

    def tensors(self) -> dict[str, np.ndarray]: ...

    def params(self) -> dict[str, Any]: ...


def as_batch(X: np.ndarray, n_in: int = 14) -> tuple[np.ndarray, bool]:
    """``(n, n_in)`` float64 view of ``X`` and whether it was a single sample."""
    X = np.asarray(X, dtype=np.float64)
    if X.ndim == 1 and X.shape[0] == n_in:
        return X[None, :], True
    if X.ndim != 2 or X.shape[1] != n_in:
        raise CheckpointError(
            f"this correspondence model takes (n, {n_in}) or ({n_in},) inputs, got shape {list(X.shape)}"
        )
    return X, False
