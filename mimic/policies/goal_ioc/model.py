"""A trained inverse-LQR goal predictor: its checkpoint and offline posteriors (eq. 3.4, 3.12, 3.17)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mimic.errors import CheckpointError
from mimic.policies.checkpoint import load_checkpoint, save_checkpoint
from mimic.policies.goal_ioc.horizon import HorizonPrior, WhitenedSteps, hypothesis_loglik, marginal_loglik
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
from mimic.policies.goal_ioc.params import N_THETA, RUNNING_COSTS, CostParams

KIND = "goal-ioc"


def fixed_goal_layouts(data: TrajectorySet) -> list[list[list[float]]] | None:
    """The training goal layout when every trajectory shares one (a ball layout), else None (CAD-120)."""
    first = np.asarray(data.goals[0])
    same = all(np.shape(g) == first.shape and np.allclose(g, first) for g in data.goals)
    return [first.tolist()] if same else None


@dataclass
class GoalIOCModel:
    """Cost matrices and the constants needed to predict goals with them."""

    params: CostParams  # θ → M, M_f
    dt: float  # s, time step of the trajectories
    beta: float  # 1/m, distance prior (eq. 3.17)
    objective: str  # "trajectory" or "goal": what it was trained for
    history: dict[str, Any] = field(default_factory=dict)  # training curves and timings
    horizon: HorizonPrior | None = None  # prior over trajectory lengths (online protocol), from training
    protocol: str = "known-length"  # the protocol its goal objective was trained under
    goal_layouts: list[list[list[float]]] | None = (
        None  # the training ball layout(s) (G × 3, m); None: none fixed
    )

    def horizon_prior(self) -> HorizonPrior:
        """The length prior; a checkpoint without one gets its median training length as the only node."""
        if self.horizon is not None:
            return self.horizon
        return HorizonPrior.known(int(self.history.get("median_length", 110)))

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

    def log_posteriors(self, data: TrajectorySet, protocol: str = "known-length") -> list[np.ndarray]:
        """``log P(g | s_{0:t})`` (T_i, G_i) for every prefix of every trajectory.

        ``known-length``: each trajectory's true length fixes the time offset (the thesis's
        protocol). ``online``: the length is marginalised with :meth:`horizon_prior`
        (:mod:`mimic.policies.goal_ioc.horizon`); only the prefix is used.
        """
        if protocol == "known-length":
            pol, M = self.policy(data.max_len), self.M
            return [
                goal_posterior(prefix_loglik(pol, M, s, g), log_distance_prior(s[:, POS], g, self.beta))
                for s, g in zip(data.states, data.goals, strict=True)
            ]
        prior = self.horizon_prior()
        pol = self.policy(prior.max_len)
        steps, offsets = WhitenedSteps.of(pol), prior.offsets(pol.horizon)
        out = []
        for s, g in zip(data.states, data.goals, strict=True):
            ll = marginal_loglik(hypothesis_loglik(steps, offsets, s, g), prior.log_weights(len(s)))
            out.append(goal_posterior(ll, log_distance_prior(s[:, POS], g, self.beta)))
        return out

    def save(self, out_dir: str | Path, config: dict[str, Any]) -> Path:
        M, M_f = self.params.matrices()
        tensors = {"theta": self.params.theta, "M": M, "M_f": M_f}
        extra = {"dt": self.dt, "beta": self.beta, "objective": self.objective, "eps": self.params.eps,
                 "eps_f": self.params.eps_f, "running_cost": self.params.running_cost, "history": self.history, "protocol": self.protocol,
                 "horizon": None if self.horizon is None else self.horizon.to_json(),
                 "goal_layouts": self.goal_layouts}  # fmt: skip
        return save_checkpoint(out_dir, KIND, config, tensors, extra)

    @classmethod
    def load(cls, ckpt_dir: str | Path) -> GoalIOCModel:
        shapes = {"theta": (N_THETA,), "M": (N_X, N_X), "M_f": (N_S, N_S)}
        doc, t = load_checkpoint(ckpt_dir, KIND, shapes)
        ex = doc["extra"]
        running = str(ex.get("running_cost", "goal-relative"))  # checkpoints before it had every entry free
        if running not in RUNNING_COSTS:
            raise CheckpointError(
                f"{ckpt_dir}/config.json: running_cost must be one of {RUNNING_COSTS}, got {running!r}"
            )
        params = CostParams(t["theta"].astype(float), float(ex["eps"]), float(ex["eps_f"]), running)  # type: ignore[arg-type]
        horizon = ex.get("horizon")
        prior = None if horizon is None else HorizonPrior.from_json(horizon, f"{ckpt_dir}/config.json")
        return cls(params, float(ex["dt"]), float(ex["beta"]), str(ex["objective"]), ex.get("history", {}),
                   prior, str(ex.get("protocol", "known-length")), ex.get("goal_layouts"))  # fmt: skip
