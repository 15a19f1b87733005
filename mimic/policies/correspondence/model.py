"""The one inference interface of every correspondence model, and their checkpoints.

Every model maps ``observation.state`` to the arm's joints: ``predict(X)`` with ``X`` of shape
``(n, 14)`` or ``(14,)`` returns ``(n, 7)`` or ``(7,)`` radians (a
:class:`~.mapping.CorrespondenceMap`: the regressor, its input layout and target space, and the IK of
a task-space model). Prediction is numpy code over the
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
from mimic.policies.correspondence.config import MODELS
from mimic.policies.correspondence.mapping import CorrespondenceMap, regressor_from_checkpoint, thesis_map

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
    name = model.family if isinstance(model, CorrespondenceMap) else model.name
    doc = {"model": name, "params": model.params(), "train": config}
    return save_checkpoint(out_dir, KIND, doc, model.tensors(), extra)


def load_model(ckpt_dir: str | Path) -> CorrespondenceMap:
    """Load any correspondence checkpoint; the model class comes from ``config.json``.

    A checkpoint written before the input layouts existed holds a bare regressor: it is the thesis's
    layout (both controllers → joints)."""
    doc, tensors = load_checkpoint(ckpt_dir, KIND)
    cfg = doc["config"]
    name = str(cfg.get("model"))
    params = cfg.get("params", {})
    if name not in MODELS:
        raise CheckpointError(f"{ckpt_dir}: unknown correspondence model {name!r} in config.json")
    if "map" in params:
        return CorrespondenceMap.from_checkpoint(name, params, tensors, ckpt_dir)
    arm = str(cfg.get("train", {}).get("arm", "right"))
    return thesis_map(regressor_from_checkpoint(name, params, tensors, ckpt_dir), name, arm)


def checkpoint_info(ckpt_dir: str | Path) -> dict[str, Any]:
    """``config.json`` of a checkpoint: ``config`` (model, params, train) and ``extra`` (provenance)."""
    return read_config(ckpt_dir)
