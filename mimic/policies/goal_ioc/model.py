"""A trained inverse-LQR goal predictor: its checkpoint and offline posteriors (eq. 3.4, 3.12, 3.17)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mimic.policies.checkpoint import load_checkpoint, save_checkpoint
from mimic.policies.goal_ioc.lqr import (
    N_S,
    N_X,
    POS,
    SoftPolicy,
    goal_posterior,
    log_distance_prior,
    prefix_loglik,
    solve_goal_lqr,
)
from mimic.policies.goal_ioc.objective import TrajectorySet
from mimic.policies.goal_ioc.params import N_THETA, CostParams

KIND = "goal-ioc"


@dataclass
class GoalIOCModel:
    """Cost matrices and the constants needed to predict goals with them."""

    params: CostParams  # θ → M, M_f
    dt: float  # s, time step of the trajectories
    beta: float  # 1/m, distance prior (eq. 3.17)
    objective: str  # "trajectory" or "goal": what it was trained for
    history: dict[str, Any] = field(default_factory=dict)  # training curves and timings

    @property
    def M(self) -> np.ndarray:
        return self.params.matrices()[0]

    @property
    def M_f(self) -> np.ndarray:
        return self.params.matrices()[1]

    def policy(self, horizon_states: int) -> SoftPolicy:
        """Soft policy for trajectories of up to ``horizon_states`` states."""
        M, M_f = self.params.matrices()
        return solve_goal_lqr(M, M_f, self.dt, horizon_states - 1)

    def log_posteriors(self, data: TrajectorySet, pol: SoftPolicy | None = None) -> list[np.ndarray]:
        """``log P(g | s_{0:t})`` (T_i, G_i) for every prefix of every trajectory (lengths known)."""
        pol = pol or self.policy(data.max_len)
        M = self.M
        return [
            goal_posterior(prefix_loglik(pol, M, s, g), log_distance_prior(s[:, POS], g, self.beta))
            for s, g in zip(data.states, data.goals, strict=True)
        ]

    def save(self, out_dir: str | Path, config: dict[str, Any]) -> Path:
        M, M_f = self.params.matrices()
        tensors = {"theta": self.params.theta, "M": M, "M_f": M_f}
        extra = {"dt": self.dt, "beta": self.beta, "objective": self.objective, "eps": self.params.eps,
                 "eps_f": self.params.eps_f, "history": self.history}  # fmt: skip
        return save_checkpoint(out_dir, KIND, config, tensors, extra)

    @classmethod
    def load(cls, ckpt_dir: str | Path) -> GoalIOCModel:
        shapes = {"theta": (N_THETA,), "M": (N_X, N_X), "M_f": (N_S, N_S)}
        doc, t = load_checkpoint(ckpt_dir, KIND, shapes)
        ex = doc["extra"]
        params = CostParams(t["theta"].astype(float), eps=float(ex["eps"]), eps_f=float(ex["eps_f"]))
        return cls(params, float(ex["dt"]), float(ex["beta"]), str(ex["objective"]), ex.get("history", {}))
