"""The goal predictor as a policy kind (type ``goal-ioc``): save/load, ``reset`` and ``update``.

``update({"observation.eef_pos": (B, 3), "goal_positions": (B, 3G)}) -> (B, G)`` is the online
posterior ``P(g | s_{0:t})`` of :class:`~.predictor.GoalPredictor` (eq. 3.12, 3.17), one predictor
per batch element, built on the first update after :meth:`GoalIOCPolicy.reset` from that step's
goal positions (the goal set of a trajectory is fixed).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import torch

from mimic.config import from_dict, to_dict
from mimic.errors import ObservationError
from mimic.policies.base import as_action, observation_array
from mimic.policies.checkpoint import CONFIG_FILE, read_config
from mimic.policies.goal_ioc.config import GoalIOCConfig
from mimic.policies.goal_ioc.model import GoalIOCModel
from mimic.policies.goal_ioc.predictor import GoalPredictor

EEF, GOALS = "observation.eef_pos", "goal_positions"


@dataclass
class GoalIOCPolicy:
    """A trained inverse-LQR cost and the online predictors of the current trajectories."""

    type: ClassVar[str] = "goal-ioc"
    input_features: ClassVar[tuple[str, ...]] = (EEF, GOALS)

    model: GoalIOCModel
    config: GoalIOCConfig = field(default_factory=GoalIOCConfig)
    extra: dict[str, Any] = field(default_factory=dict)  # dataset it was trained on
    horizon_states: int | None = None  # nominal trajectory length (default: the training median)
    _predictors: list[GoalPredictor] = field(default_factory=list, repr=False)

    def reset(self) -> None:
        self._predictors = []

    def update(self, observation: Mapping[str, torch.Tensor]) -> torch.Tensor:
        p = observation_array(observation, EEF, (3,), self.type)
        if not self._predictors:
            g = _goal_array(observation, len(p), self.type)
            self._predictors = [GoalPredictor(self.model, gi.reshape(-1, 3), self.horizon_states) for gi in g]
        if len(p) != len(self._predictors):
            raise ObservationError(
                f"policy type {self.type!r}: batch of {len(p)} after {len(self._predictors)} at reset; call reset()"
            )
        return as_action(
            np.stack([pr.update(pi) for pr, pi in zip(self._predictors, p, strict=True)]), observation
        )

    def save_pretrained(self, out_dir: str | Path) -> Path:
        return self.model.save(out_dir, {**to_dict(self.config), **self.extra})

    @classmethod
    def from_pretrained(cls, ckpt_dir: str | Path) -> GoalIOCPolicy:
        model = GoalIOCModel.load(ckpt_dir)
        stored = read_config(ckpt_dir)["config"]
        known = set(to_dict(GoalIOCConfig()))
        cfg = {k: v for k, v in stored.items() if k in known}
        extra = {k: v for k, v in stored.items() if k not in known}
        return cls(model, from_dict(GoalIOCConfig, cfg, source=f"{ckpt_dir}/{CONFIG_FILE}"), extra)


def _goal_array(observation: Mapping[str, torch.Tensor], batch: int, policy_type: str) -> np.ndarray:
    """``goal_positions`` as ``(B, 3G)``: the candidate goals of each batch element."""
    if GOALS not in observation:
        raise ObservationError(
            f"policy type {policy_type!r}: observation has no feature {GOALS!r} (expected shape (B, 3G)); "
            f"it has: {', '.join(sorted(observation)) or '(none)'}"
        )
    n = int(np.shape(observation[GOALS])[-1])
    g = observation_array(observation, GOALS, (n,), policy_type)
    if n % 3 or len(g) != batch:
        raise ObservationError(
            f"policy type {policy_type!r}: feature {GOALS!r} has shape {list(g.shape)}, expected ({batch}, 3G)"
        )
    return g
