"""Accelerated stochastic gradient ascent with an adaptive learning rate (thesis §3.4.3, Algorithm 1).

The thesis uses accelerated SGD with an adaptive learning rate (its refs. 69, 70) and L1
regularisation of M and M_f. Here: NAdam (Nesterov-accelerated Adam: momentum plus per-parameter
adaptive steps) on θ, with an exponentially decreasing base rate. Each step draws a minibatch of
trajectories and, for the goal objective, ``prefixes`` random prefix ends per trajectory (the
``t_i`` of Algorithm 1), then follows the analytic gradient of Theorem 3.3.2 (or autograd).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
import torch

from mimic.policies.goal_ioc import autodiff, objective
from mimic.policies.goal_ioc.config import GoalIOCConfig
from mimic.policies.goal_ioc.objective import Objective, TrajectorySet
from mimic.policies.goal_ioc.params import CostParams

Callback = Callable[[int, float], None]


def value_and_grad(
    params: CostParams,
    data: TrajectorySet,
    obj: Objective,
    cfg: GoalIOCConfig,
    dt: float,
    fractions: tuple[float, ...],
) -> tuple[float, np.ndarray]:
    kw = {"dt": dt, "beta": cfg.beta, "l1": cfg.l1, "fractions": fractions}
    if cfg.gradient == "autodiff":
        return autodiff.value_and_grad(params, data, obj, **kw)  # type: ignore[arg-type]
    v = objective.evaluate(params, data, obj, **kw)  # type: ignore[arg-type]
    return v.J, v.grad


def fit(
    params: CostParams,
    data: TrajectorySet,
    obj: Objective,
    cfg: GoalIOCConfig,
    dt: float,
    iters: int,
    on_step: Callback | None = None,
) -> tuple[CostParams, list[float], float]:
    """Maximise ``obj`` from ``params``; returns the final params, the per-step J, seconds."""
    rng = np.random.default_rng([cfg.seed, 0 if obj == "trajectory" else 1])
    theta = torch.tensor(params.theta, dtype=torch.float64, requires_grad=True)
    opt = torch.optim.NAdam([theta], lr=cfg.lr)
    sched = torch.optim.lr_scheduler.ExponentialLR(opt, gamma=cfg.lr_decay)
    curve: list[float] = []
    t0 = time.perf_counter()
    for it in range(iters):
        idx = rng.choice(len(data), size=min(cfg.batch_size, len(data)), replace=False)
        fractions = tuple(rng.uniform(cfg.min_fraction, 1.0, cfg.prefixes))
        p = CostParams(theta.detach().numpy().copy(), params.eps, params.eps_f)
        J, g = value_and_grad(p, data.subset(idx), obj, cfg, dt, fractions)
        theta.grad = torch.as_tensor(-g)  # ascent on J
        opt.step()
        sched.step()
        curve.append(J)
        if on_step is not None:
            on_step(it, J)
    return (
        CostParams(theta.detach().numpy().copy(), params.eps, params.eps_f),
        curve,
        time.perf_counter() - t0,
    )
