"""The PILQR controller as an action policy (type ``pilqr``), in mimic's and LeRobot's layout.

``select_action({"observation.state": (B, 45)}) -> (B, 6)``: the mean action of the time-varying
linear-Gaussian controller, ``u_t = K_t x_t + k_t`` (no exploration noise), for the PILQR state
``x_t = [q (6, rad), qd (6, rad/s), w (32, TCN embedding), z (1, m)]``
(:data:`~.mop.LAYOUT`) and joint targets ``u_t`` (rad). ``t`` counts calls since :meth:`reset`;
after the horizon ``T`` the last step's gains are kept.

The LeRobot layout (type ``mimic_pilqr``, :mod:`mimic.policies.lerobot_plugin`) holds the same
tensors under the same names and the mimic ``config.json`` document as a JSON string, so
:meth:`PilqrPolicy.from_pretrained` reads both.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import torch

from mimic.errors import CheckpointError
from mimic.policies.base import as_action, observation_array
from mimic.policies.checkpoint import check_type, read_json, read_tensors
from mimic.policies.pilqr.config import PilqrConfig
from mimic.policies.pilqr.mop import LAYOUT
from mimic.policies.pilqr.rollout import MopPolicy, load_controller, policy_from_arrays, save_policy

STATE = "observation.state"
LEROBOT_TYPE = "mimic_pilqr"


@dataclass
class PilqrPolicy:
    """A trained :class:`~.rollout.MopPolicy` stepped one observation at a time."""

    type: ClassVar[str] = "pilqr"
    input_features: ClassVar[tuple[str, ...]] = (STATE,)

    mop: MopPolicy
    t: int = field(default=0)

    @property
    def config(self) -> PilqrConfig:
        return self.mop.config

    def reset(self) -> None:
        self.t = 0

    def select_action(self, observation: Mapping[str, torch.Tensor]) -> torch.Tensor:
        x = observation_array(observation, STATE, (LAYOUT.dim,), self.type)
        pol = self.mop.controller
        tau = min(self.t, pol.T - 1)
        self.t += 1
        return as_action(x @ pol.K[tau].T + pol.k[tau], observation)

    def save_pretrained(self, out_dir: str | Path) -> Path:
        return save_policy(out_dir, self.mop)

    @classmethod
    def from_pretrained(cls, ckpt_dir: str | Path) -> PilqrPolicy:
        if check_type(ckpt_dir, (cls.type, LEROBOT_TYPE)) != LEROBOT_TYPE:
            return cls(load_controller(ckpt_dir))
        cfg = read_json(ckpt_dir)
        try:
            doc = json.loads(str(cfg["mimic_config"]))
        except (KeyError, json.JSONDecodeError) as e:
            raise CheckpointError(
                f"{ckpt_dir}: mimic_pilqr config.json lacks a valid 'mimic_config': {e}"
            ) from e
        _, tensors = read_tensors(ckpt_dir, cfg.get("model_sha256"))
        return cls(policy_from_arrays(doc, tensors, ckpt_dir))
