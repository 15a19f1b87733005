"""The correspondence models as a policy (type ``correspondence``), in mimic's and LeRobot's layout.

``select_action({"observation.state": (B, 14)}) -> (B, 7)`` joint angles (rad) of the trained arm,
for any of the seven models. :meth:`CorrespondencePolicy.from_pretrained` reads

* mimic's layout (``mimic train correspondence``; type ``correspondence``): ``config.json`` holds
  ``{"model", "params", "train"}`` and ``model.safetensors`` the model's arrays
  (:mod:`.model`);
* LeRobot's layout (``lerobot-train --policy.type=mimic_correspondence``; type
  ``mimic_correspondence``): ``config.json`` is the LeRobot policy config and ``model.safetensors``
  the torch state dict of :mod:`mimic.policies.lerobot_plugin` — named by :func:`state_dict_shapes`
  and turned into the same numpy model by :func:`model_from_state_dict`, so both layouts predict
  with the same code.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import torch

from mimic.config import from_dict, to_dict
from mimic.data.kinds.vive_baxter import CALIBRATION_NAMES
from mimic.errors import CheckpointError
from mimic.policies.base import as_action, observation_array
from mimic.policies.checkpoint import (
    CONFIG_FILE,
    check_tensors,
    check_type,
    read_config,
    read_json,
    read_tensors,
)
from mimic.policies.correspondence.config import MODELS, N_IN, N_OUT, CorrespondenceConfig
from mimic.policies.correspondence.data import CALIBRATION, model_inputs
from mimic.policies.correspondence.kernels import KERNELS, KernelExpansionModel, LinearModel
from mimic.policies.correspondence.mapping import CorrespondenceMap, thesis_map
from mimic.policies.correspondence.mlp import MLPModel
from mimic.policies.correspondence.model import CorrespondenceModel, Standardiser, load_model, save_model
from mimic.policies.lerobot_plugin.provenance import lerobot_provenance

STATE = "observation.state"
LEROBOT_TYPE = "mimic_correspondence"


@dataclass
class CorrespondencePolicy:
    """One fitted correspondence model with the config it was trained with."""

    type: ClassVar[str] = "correspondence"
    input_features: ClassVar[tuple[str, ...]] = (STATE,)

    model: CorrespondenceMap  # a bare regressor is wrapped (its shapes say its layout: thesis_map)
    config: CorrespondenceConfig = field(default_factory=CorrespondenceConfig)
    extra: dict[str, Any] = field(default_factory=dict)  # provenance: dataset, arm, demonstrators

    def __post_init__(self) -> None:
        if not isinstance(self.model, CorrespondenceMap):
            self.model = thesis_map(self.model, self.config.model, self.arm)
            m = self.model
            self.config = dataclasses.replace(self.config, inputs=m.inputs, target=m.target)
        m = self.model
        if (m.inputs, m.target) != (self.config.inputs, self.config.target) or (
            m.target == "task" and m.posture != self.config.posture
        ):
            raise CheckpointError(
                f"correspondence model trained as inputs = {m.inputs!r}, target = {m.target!r}, posture = "
                f"{m.posture!r} is configured as inputs = {self.config.inputs!r}, target = "
                f"{self.config.target!r}, posture = {self.config.posture!r}"
            )

    @property
    def arm(self) -> str:
        return str(self.extra.get("arm", self.config.arm))

    @property
    def label(self) -> str:
        """The row name of this model (family plus its layout/target suffix, e.g. ``linear-joint``)."""
        return self.config.label

    def reset(self) -> None:
        """A new episode: a task-space model forgets its IK warm start (joint-space: memoryless)."""
        self.model.reset()

    @property
    def input_keys(self) -> tuple[str, ...]:
        """The observation keys this model reads: a ``--calibrated`` model also needs the session's
        ``observation.calibration`` (its inputs are body-normalised)."""
        return (STATE, CALIBRATION) if self.config.calibrated else (STATE,)

    def select_action(self, observation: Mapping[str, torch.Tensor]) -> torch.Tensor:
        X = observation_array(observation, STATE, (N_IN,), self.type)
        if self.config.calibrated:
            C = observation_array(observation, CALIBRATION, (len(CALIBRATION_NAMES),), self.type)
            X = model_inputs(self.config, X, C)
        return as_action(self.model.predict(X), observation)

    def save_pretrained(self, out_dir: str | Path) -> Path:
        return save_model(self.model, out_dir, to_dict(self.config), self.extra)

    @classmethod
    def from_pretrained(cls, ckpt_dir: str | Path) -> CorrespondencePolicy:
        if check_type(ckpt_dir, (cls.type, LEROBOT_TYPE)) == LEROBOT_TYPE:
            return _from_lerobot(ckpt_dir)
        model = load_model(ckpt_dir)
        doc = read_config(ckpt_dir)
        train = dict(doc["config"].get("train", {}))
        # a checkpoint written before the layouts existed is the thesis's layout (both → joints)
        train.setdefault("inputs", model.inputs)
        train.setdefault("target", model.target)
        cfg = from_dict(
            CorrespondenceConfig, {**train, "model": model.family}, source=f"{ckpt_dir}/{CONFIG_FILE}"
        )
        try:
            return cls(model, cfg, dict(doc["extra"]))
        except CheckpointError as e:
            raise CheckpointError(f"{ckpt_dir}: {e}") from None


def state_dict_shapes(model: str, depth: int, width: int, n_support: int) -> dict[str, tuple[int, ...]]:
    """Tensor names and shapes of the LeRobot module of ``model``: the standardiser ``x_mean``,
    ``x_std``, ``y_mean``, ``y_std``; MLP: ``net.{2i}.weight/bias`` of the torch ``nn.Sequential``
    (:func:`~.mlp.build_torch`); linear: ``net.0`` (7, 14) on standardised inputs and targets;
    kernel / SVR: support points ``S`` (m, 14), dual coefficients ``A`` (m, 7), intercepts ``c``."""
    shapes: dict[str, tuple[int, ...]] = {
        "x_mean": (N_IN,),
        "x_std": (N_IN,),
        "y_mean": (N_OUT,),
        "y_std": (N_OUT,),
    }
    if model == "mlp":
        dims = [N_IN] + [width] * (depth + 1) + [N_OUT]
        for i in range(depth + 2):
            shapes[f"net.{2 * i}.weight"] = (dims[i + 1], dims[i])
            shapes[f"net.{2 * i}.bias"] = (dims[i + 1],)
    elif model == "linear":
        shapes |= {"net.0.weight": (N_OUT, N_IN), "net.0.bias": (N_OUT,)}
    else:
        shapes |= {"S": (n_support, N_IN), "A": (n_support, N_OUT), "c": (N_OUT,)}
    return shapes


def model_from_state_dict(
    cfg: Mapping[str, Any], t: Mapping[str, np.ndarray], where: object
) -> CorrespondenceModel:
    """The numpy model of a LeRobot-layout state dict (``cfg``: its ``config.json``)."""
    name = str(cfg.get("model"))
    if name not in MODELS:
        raise CheckpointError(f"{where}: unknown correspondence model {name!r}; known: {', '.join(MODELS)}")
    depth, width, m = int(cfg.get("depth", 5)), int(cfg.get("width", 64)), int(cfg.get("n_support", 0))
    t = {k: np.asarray(v, dtype=np.float64) for k, v in t.items()}
    check_tensors(where, t, state_dict_shapes(name, depth, width, m))
    std = Standardiser.from_tensors(t)
    if name == "mlp":
        W = [t[f"net.{2 * i}.weight"] for i in range(depth + 2)]
        b = [t[f"net.{2 * i}.bias"] for i in range(depth + 2)]
        return MLPModel(depth, width, W, b, std)
    if name == "linear":  # ŷ = σ_y (W' (x − μ_x)/σ_x + b') + μ_y = W x + b
        Wz, bz = t["net.0.weight"], t["net.0.bias"]
        W = std.y_std[:, None] * Wz / std.x_std[None, :]
        return LinearModel(W, std.y_std * (bz - Wz @ (std.x_mean / std.x_std)) + std.y_mean)
    kind, degree = KERNELS[name]
    gamma, coef0 = float(cfg.get("gamma", 1.0 / N_IN)), float(cfg.get("coef0", 1.0))
    return KernelExpansionModel(name, kind, gamma, degree, coef0, t["S"], t["A"], t["c"], std)


def state_dict_of(model: CorrespondenceModel) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """``(config fields, tensors)`` of a mimic model in the LeRobot layout (inverse of
    :func:`model_from_state_dict`). The LeRobot layout holds the thesis's models (both controllers →
    joints); any other layout is a clear error."""
    if isinstance(model, CorrespondenceMap):
        if (model.inputs, model.target) != ("both", "joint") or model.regressor is None:
            raise CheckpointError(
                f"the LeRobot layout (mimic_correspondence) holds models with inputs = 'both', target = "
                f"'joint'; this {model.family} model has inputs = {model.inputs!r}, target = {model.target!r}"
            )
        model = model.regressor
    if isinstance(model, MLPModel):
        t = {f"net.{2 * i}.weight": W for i, W in enumerate(model.W)}
        t |= {f"net.{2 * i}.bias": b for i, b in enumerate(model.b)}
        return {"model": "mlp", "depth": model.depth, "width": model.width}, t | model.std.tensors()
    if isinstance(model, LinearModel):  # identity standardiser: the raw-space W, b are the layer
        ident = Standardiser(np.zeros(N_IN), np.ones(N_IN), np.zeros(N_OUT), np.ones(N_OUT))
        return {"model": "linear"}, {"net.0.weight": model.W, "net.0.bias": model.b} | ident.tensors()
    if isinstance(model, KernelExpansionModel):
        fields = {"model": model.name, "n_support": len(model.S), "gamma": model.gamma, "coef0": model.coef0}
        return fields, {"S": model.S, "A": model.A, "c": model.c} | model.std.tensors()
    raise CheckpointError(f"no LeRobot layout for correspondence model {type(model).__name__}")


def _from_lerobot(ckpt_dir: str | Path) -> CorrespondencePolicy:
    cfg = read_json(ckpt_dir)
    path, tensors = read_tensors(ckpt_dir, cfg.get("model_sha256"))
    model = model_from_state_dict(cfg, tensors, path)
    extra = lerobot_provenance(ckpt_dir, cfg)  # dataset, arm, demonstrators (lerobot-train's record)
    arm = str(extra["arm"])
    return CorrespondencePolicy(
        thesis_map(model, model.name, arm),
        CorrespondenceConfig(model=model.name, arm=arm, inputs="both", target="joint"),
        {**extra, "arm": arm, "layout": "lerobot"},
    )
