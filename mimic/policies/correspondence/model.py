"""The one inference interface of every correspondence model, and their checkpoints.

Every model maps ``observation.state`` to the arm's joints: ``predict(X)`` with ``X`` of shape
``(n, 14)`` or ``(14,)`` returns ``(n, 7)`` or ``(7,)`` radians. Prediction is numpy code over the
saved arrays (for the MLP there is also the torch module it was trained as), so a loaded model
never needs scikit-learn and loading never unpickles: ``model.safetensors`` holds the arrays and
``config.json`` the model name, its hyper-parameters and what it was trained on.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from mimic.errors import CheckpointError
from mimic.policies.checkpoint import load_checkpoint, read_config, save_checkpoint
from mimic.policies.correspondence.base import (
    STANDARDISER_SHAPES,
    CorrespondenceModel,
    Standardiser,
    as_batch,
)
from mimic.policies.correspondence.kernels import KernelExpansionModel, LinearModel
from mimic.policies.correspondence.mlp import MLPModel

__all__ = [  # the shared pieces are re-exported: this module is where users find the models
    "KIND",
    "STANDARDISER_SHAPES",
    "CorrespondenceModel",
    "Standardiser",
    "as_batch",
    "checkpoint_info",
    "load_model",
    "save_model",
]

KIND = "correspondence"


def save_model(
    model: CorrespondenceModel, out_dir: str | Path, config: dict[str, Any], extra: dict[str, Any]
) -> Path:
    """Write ``model`` with its training config (``config``) and provenance (``extra``)."""
    doc = {"model": model.name, "params": model.params(), "train": config}
    return save_checkpoint(out_dir, KIND, doc, model.tensors(), extra)


def load_model(ckpt_dir: str | Path) -> CorrespondenceModel:
    """Load any correspondence checkpoint; the model class comes from ``config.json``."""
    doc, tensors = load_checkpoint(ckpt_dir, KIND)
    cfg = doc["config"]
    name = cfg.get("model")
    classes: dict[str, type[LinearModel | MLPModel | KernelExpansionModel]] = {
        "linear": LinearModel,
        "mlp": MLPModel,
    }
    cls = classes.get(name, KernelExpansionModel if str(name).startswith(("kernel-", "svr-")) else None)
    if cls is None:
        raise CheckpointError(f"{ckpt_dir}: unknown correspondence model {name!r} in config.json")
    return cls.from_checkpoint(name, cfg.get("params", {}), tensors, ckpt_dir)


def checkpoint_info(ckpt_dir: str | Path) -> dict[str, Any]:
    """``config.json`` of a checkpoint: ``config`` (model, params, train) and ``extra`` (provenance)."""
    return read_config(ckpt_dir)
