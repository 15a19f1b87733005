"""Hyper-parameters of goal-ioc training (``policies/goal-ioc.toml``, table ``[goal-ioc]``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from mimic.config import require


@dataclass(frozen=True)
class GoalIOCConfig:
    """Inverse-LQR training (thesis §3.4.3): accelerated SGD, adaptive rate, L1 on M and M_f."""

    beta: float = 4.0  # 1/m, distance-prior coefficient β of eq. 3.17
    l1: float = 1e-4  # L1 weight on the entries of M and M_f
    lr: float = 0.02  # initial NAdam learning rate on θ = [tril(L); tril(L_f)]
    lr_decay: float = 0.995  # learning rate × this every iteration ("decreasing learning weights")
    traj_iters: int = 300  # iterations of trajectory-likelihood training (eq. 3.8)
    goal_iters: int = 200  # iterations of goal-likelihood training (Algorithm 1), from the traj optimum
    batch_size: int = 32  # trajectories per stochastic gradient
    prefixes: int = 5  # random prefix ends t_i per trajectory per goal-likelihood gradient
    min_fraction: float = 0.1  # prefixes are drawn uniformly from [min_fraction, 1] of the trajectory
    gradient: Literal["analytic", "autodiff"] = "analytic"  # Theorem 3.3.2 (numpy) or torch autograd
    init_action_std: float = 0.05  # m/s, initial soft-policy spread of the velocity change
    init_goal_std: float = 0.05  # m, initial final-cost scale
    eps: float = 1e-6  # M = LLᵀ + εI
    seed: int = 0  # minibatch and prefix sampling

    def __post_init__(self) -> None:
        require(self.beta >= 0, f"beta must be >= 0, got {self.beta}")
        require(self.l1 >= 0, f"l1 must be >= 0, got {self.l1}")
        require(0 < self.lr < 10, f"lr must be in (0, 10), got {self.lr}")
        require(0 < self.lr_decay <= 1, f"lr_decay must be in (0, 1], got {self.lr_decay}")
        require(self.traj_iters >= 0 and self.goal_iters >= 0, "traj_iters and goal_iters must be >= 0")
        require(self.batch_size >= 1, f"batch_size must be >= 1, got {self.batch_size}")
        require(self.prefixes >= 1, f"prefixes must be >= 1, got {self.prefixes}")
        require(0 < self.min_fraction <= 1, f"min_fraction must be in (0, 1], got {self.min_fraction}")
        require(
            self.gradient in ("analytic", "autodiff"),
            f"gradient must be analytic|autodiff, got {self.gradient!r}",
        )
        require(self.init_action_std > 0 and self.init_goal_std > 0, "init stds must be > 0")
        require(self.eps > 0, f"eps must be > 0, got {self.eps}")
