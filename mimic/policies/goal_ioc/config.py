"""Hyper-parameters of goal-ioc training (``policies/goal-ioc.toml``, table ``[goal-ioc]``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from mimic.config import require
from mimic.policies.goal_ioc.params import RUNNING_COSTS, RunningCost

Optimizer = Literal["lbfgs", "bfgs", "nadam"]
Protocol = Literal["online", "known-length"]


@dataclass(frozen=True)
class GoalIOCConfig:
    """Inverse-LQR training (thesis §3.4.3) with a stated stopping rule.

    Stopping rule (both optimisers): training stops at iteration k once, over the last ``window``
    iterations, the objective changed by less than ``rel_tol`` relative
    (``|J_k − J_{k−window}| ≤ rel_tol · max(1, |J_k|)``) *and* the gradient norm ``‖∂J/∂θ‖₂`` is
    at most ``grad_tol`` (NAdam: the norm of the mean minibatch gradient and the mean J over the
    window, since single minibatch values are noisy). ``traj_iters`` / ``goal_iters`` are caps; a
    run that reaches its cap without the rule firing is reported as not converged.
    """

    beta: float = 4.0  # 1/m, distance-prior coefficient β of eq. 3.17
    l1: float = 1e-4  # L1 weight on the entries of M and M_f
    l1_delta: float = 1e-3  # each |m| of the L1 term smoothed to √(m² + δ²) − δ (0: the exact |m|)
    optimizer: Optimizer = "bfgs"  # full-batch BFGS or L-BFGS (scipy), or minibatch NAdam (thesis §3.4.3)
    # "none": (L-)BFGS on θ itself; "features": on θ scaled by the features' spread
    precondition: Literal["features", "none"] = "none"
    protocol: Protocol = "online"  # goal objective: horizon marginalised (online) or the true length known
    traj_iters: int = 5000  # cap on trajectory-likelihood iterations (eq. 3.8)
    goal_iters: int = 5000  # cap on goal-likelihood iterations (Algorithm 1), from the traj optimum
    window: int = 20  # iterations over which the stopping rule looks at the change of J
    rel_tol: float = 1e-5  # relative change of J over the window below which J has stopped moving
    grad_tol: float = 0.05  # ‖∂J/∂θ‖₂ at or below which the gradient counts as zero
    lr: float = 0.02  # NAdam only: initial learning rate on θ = [tril(L); tril(L_f)]
    lr_decay: float = 0.995  # NAdam only: learning rate × this every iteration
    batch_size: int = 32  # NAdam only: trajectories per stochastic gradient
    prefixes: int = 5  # prefix ends t_i drawn per trajectory (Algorithm 1; L-BFGS draws them once)
    min_fraction: float = 0.1  # prefix ends drawn uniformly from [min_fraction, 1] of each trajectory
    horizon_nodes: int = 16  # online protocol: lengths on which the prior over the horizon is placed
    # "linear": the length prior's kernel density and nodes in frames; "log": in log length
    horizon_scale: Literal["linear", "log"] = "linear"
    # Theorem 3.3.2 (numpy), torch autograd (known-length only), or "batched": the online goal
    # objective as one padded torch pass with autograd (other objectives then use "analytic")
    gradient: Literal["analytic", "autodiff", "batched"] = "batched"
    init_action_std: float = 0.05  # m/s, initial soft-policy spread of the velocity change
    init_goal_std: float = 0.05  # m, initial final-cost scale
    eps: float = 1e-6  # M = LLᵀ + εI
    # "goal-free": the running cost prices action, velocity and acceleration only, the goal enters
    # through the final cost (the posterior telescopes to the cost-to-go, Dragan & Srinivasa);
    # "goal-relative": the running cost also prices the hand's position relative to the goal
    running_cost: RunningCost = "goal-free"
    seed: int = 0  # minibatch and prefix sampling

    def __post_init__(self) -> None:
        require(self.beta >= 0, f"beta must be >= 0, got {self.beta}")
        require(self.l1 >= 0, f"l1 must be >= 0, got {self.l1}")
        require(self.l1_delta >= 0, f"l1_delta must be >= 0, got {self.l1_delta}")
        require(
            self.optimizer in ("lbfgs", "bfgs", "nadam"),
            f"optimizer must be lbfgs|bfgs|nadam, got {self.optimizer!r}",
        )
        require(
            self.precondition in ("features", "none"),
            f"precondition must be features|none, got {self.precondition!r}",
        )
        require(
            self.protocol in ("online", "known-length"),
            f"protocol must be online|known-length, got {self.protocol!r}",
        )
        require(0 < self.lr < 10, f"lr must be in (0, 10), got {self.lr}")
        require(0 < self.lr_decay <= 1, f"lr_decay must be in (0, 1], got {self.lr_decay}")
        require(self.traj_iters >= 0 and self.goal_iters >= 0, "traj_iters and goal_iters must be >= 0")
        require(self.window >= 1, f"window must be >= 1, got {self.window}")
        require(self.rel_tol >= 0 and self.grad_tol >= 0, "rel_tol and grad_tol must be >= 0")
        require(self.batch_size >= 1, f"batch_size must be >= 1, got {self.batch_size}")
        require(self.prefixes >= 1, f"prefixes must be >= 1, got {self.prefixes}")
        require(0 < self.min_fraction <= 1, f"min_fraction must be in (0, 1], got {self.min_fraction}")
        require(self.horizon_nodes >= 1, f"horizon_nodes must be >= 1, got {self.horizon_nodes}")
        require(
            self.horizon_scale in ("linear", "log"),
            f"horizon_scale must be linear|log, got {self.horizon_scale!r}",
        )
        require(
            self.gradient in ("analytic", "autodiff", "batched"),
            f"gradient must be analytic|autodiff|batched, got {self.gradient!r}",
        )
        require(self.init_action_std > 0 and self.init_goal_std > 0, "init stds must be > 0")
        require(self.eps > 0, f"eps must be > 0, got {self.eps}")
        require(
            self.running_cost in RUNNING_COSTS,
            f"running_cost must be goal-free|goal-relative, got {self.running_cost!r}",
        )
