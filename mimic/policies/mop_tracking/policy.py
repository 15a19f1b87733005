"""Tracking + IK as an action policy (type ``mop-tracking``): the demonstration's IK joint
trajectory, played back one waypoint per control step.

``select_action({"observation.state": (B, 6)}) -> (B, 6)``: the joint targets ``q_rad[t]`` (rad)
of step ``t`` (calls since :meth:`TrackingPolicy.reset`; the last waypoint is held after the end).
The trajectory is open loop: the observation gives the batch size and device and is checked, not
fed back. Tensors (all from ``mimic train mop-tracking``): ``uv_m`` (T, 2) tracked mop head (box
frame, m); ``track_ok`` (T,); ``waypoints_world_m`` (T, 2); ``q_rad`` (T, 6); ``ik_success`` (T,);
``ik_pos_err_m`` (T,); ``corners_px`` (4, 2); ``corner_uv_m`` (4, 2).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import torch

from mimic.config import from_dict, require, to_dict
from mimic.errors import CheckpointError
from mimic.policies.base import as_action, observation_array
from mimic.policies.checkpoint import CONFIG_FILE, load_checkpoint, save_checkpoint

KIND = "mop-tracking"
STATE = "observation.state"
N_JOINTS = 6


@dataclass(frozen=True)
class TrackingConfig:
    """What a tracking + IK checkpoint was extracted from."""

    dataset: str = ""  # the mop-video dataset folder
    episode: int = 0  # the demonstration episode imitated
    px_per_m: float = 100.0  # orthographic view resolution (px/m)
    init_box: list[float] | None = None  # initial mop box (x, y, w, h px), None: found by colour
    corners: list[float] | None = None  # box corners (8 px values), None: found by colour
    smooth_s: float = 0.0  # Gaussian low-pass sigma of the tracked path (s; 0: raw, as the thesis)

    def __post_init__(self) -> None:
        require(self.px_per_m > 0, f"px_per_m must be > 0, got {self.px_per_m}")
        require(0.0 <= self.smooth_s <= 1.0, f"smooth_s must be in 0..1 s, got {self.smooth_s}")


def expected_shapes(T: int) -> dict[str, tuple[int, ...]]:
    return {
        "uv_m": (T, 2),
        "track_ok": (T,),
        "waypoints_world_m": (T, 2),
        "q_rad": (T, N_JOINTS),
        "ik_success": (T,),
        "ik_pos_err_m": (T,),
        "corners_px": (4, 2),
        "corner_uv_m": (4, 2),
    }


@dataclass
class TrackingPolicy:
    """The extracted demonstration: tensors (see the module docstring) and its summary."""

    type: ClassVar[str] = KIND
    input_features: ClassVar[tuple[str, ...]] = (STATE,)

    config: TrackingConfig
    tensors: dict[str, np.ndarray]
    summary: dict[str, Any] = field(default_factory=dict)  # frames, task, fps, IK and tracker rates
    t: int = 0

    @property
    def q_rad(self) -> np.ndarray:
        return self.tensors["q_rad"]

    def reset(self) -> None:
        self.t = 0

    def select_action(self, observation: Mapping[str, torch.Tensor]) -> torch.Tensor:
        B = len(observation_array(observation, STATE, (N_JOINTS,), self.type))
        q = self.q_rad[min(self.t, len(self.q_rad) - 1)]
        self.t += 1
        return as_action(np.tile(q, (B, 1)), observation)

    def save_pretrained(self, out_dir: str | Path) -> Path:
        return save_checkpoint(out_dir, KIND, to_dict(self.config), self.tensors, extra=self.summary)

    @classmethod
    def from_pretrained(cls, ckpt_dir: str | Path) -> TrackingPolicy:
        doc, tensors = load_checkpoint(ckpt_dir, KIND)
        if "q_rad" not in tensors or tensors["q_rad"].ndim != 2:
            raise CheckpointError(f"{ckpt_dir}: tensor 'q_rad' (T, {N_JOINTS}) is missing or not 2-D")
        load_checkpoint(ckpt_dir, KIND, expected_shapes(int(tensors["q_rad"].shape[0])))
        cfg = from_dict(TrackingConfig, doc["config"], source=f"{ckpt_dir}/{CONFIG_FILE}")
        return cls(cfg, tensors, dict(doc["extra"]))
