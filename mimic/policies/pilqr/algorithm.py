"""One PILQR iteration (Chebotar et al. 2017, Alg. 1), independent of how samples are collected.

Given N samples of the current controller ``p⁽ⁱ⁻¹⁾`` (states X (N,T,dX), actions U (N,T,dU), the
standard-normal exploration noise ξ (N,T,dU) that produced them):

1. fit linear-Gaussian dynamics with the GMM prior (:mod:`.dynamics`);
2. fit the quadratic cost approximation ĉ from the samples and the residual ``c̃ = c − ĉ`` (:mod:`.cost`);
3. adapt the step size from the predicted vs the actual improvement of the previous step
   (Levine & Abbeel 2014): ``mult ← clip(mult · pred / (2 · max(1e-4, pred − actual)))``;
4. LQR-FLM under ``KL(p̂ || p⁽ⁱ⁻¹⁾) ≤ ε = base_kl_step · mult · T`` (:mod:`.lqr`);
5. PI² on the residual cost-to-go with the stored noise (:mod:`.pi2`) → ``p⁽ⁱ⁾``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from mimic.policies.pilqr.config import AlgorithmConfig
from mimic.policies.pilqr.cost import Cost, evaluate_quadratic, quadratic_approximation
from mimic.policies.pilqr.dynamics import GMMPrior, fit_dynamics
from mimic.policies.pilqr.lqr import (
    LinearGaussianController,
    LinearGaussianDynamics,
    QuadraticCost,
    expected_cost,
    lqr_flm,
)
from mimic.policies.pilqr.pi2 import pi2_update


@dataclass(frozen=True)
class Samples:
    """N rollouts of one controller: X (N,T,dX), U (N,T,dU), noise ξ (N,T,dU)."""

    X: np.ndarray
    U: np.ndarray
    noise: np.ndarray


@dataclass
class IterationStats:
    """What one iteration logs (the metric namespace of ``mimic train pilqr``)."""

    cost_mean: float  # mean total cost of the samples the iteration started from
    cost_std: float  # their standard deviation
    epsilon: float  # the KL bound ε of the LQR-FLM step
    eta: float  # the LQR-FLM dual variable η at the solution
    kl: float  # KL(p̂ || p_old) achieved by LQR-FLM (fitted dynamics)
    step_mult: float  # the step multiplier after adaptation
    residual_fraction: float  # Σ|c̃| / Σ|c|: how much of the cost LQR does not model
    pi2_eta_mean: float  # mean PI² temperature over t
    seconds: dict[str, float] = field(default_factory=dict)  # time split: dynamics, lqr_flm, pi2


@dataclass
class _Previous:
    controller: LinearGaussianController
    dynamics: LinearGaussianDynamics
    cost: QuadraticCost


class Pilqr:
    """The PILQR optimiser state: the controller, the dynamics prior, the step multiplier and η."""

    def __init__(self, cfg: AlgorithmConfig, cost: Cost, controller: LinearGaussianController) -> None:
        self.cfg, self.cost, self.controller = cfg, cost, controller
        self.prior = GMMPrior(cfg.gmm_clusters, cfg.gmm_max_samples, cfg.prior_strength, cfg.seed)
        self.step_mult, self.eta = 1.0, 1.0
        self._prev: _Previous | None = None
        self.history: list[IterationStats] = []

    def _adapt_step(self, dyn: LinearGaussianDynamics, qcost: QuadraticCost) -> None:
        prev = self._prev
        if prev is None:
            return
        before = expected_cost(prev.controller, prev.dynamics, prev.cost).sum()
        predicted = expected_cost(self.controller, prev.dynamics, prev.cost).sum()
        actual = expected_cost(self.controller, dyn, qcost).sum()
        pred_impr, actual_impr = before - predicted, before - actual
        mult = pred_impr / (2.0 * max(1e-4, pred_impr - actual_impr))
        mult = float(np.clip(mult, 0.1, 5.0))
        self.step_mult = float(np.clip(mult * self.step_mult, self.cfg.min_step_mult, self.cfg.max_step_mult))

    def iteration(self, s: Samples) -> IterationStats:
        """Update :attr:`controller` from samples of it; returns the iteration's statistics."""
        T = self.controller.T
        sec: dict[str, float] = {}
        t0 = time.perf_counter()
        dyn = fit_dynamics(s.X, s.U, self.prior)
        sec["dynamics"] = time.perf_counter() - t0
        d = self.cost(s.X, s.U)
        qcost = quadratic_approximation(s.X, s.U, d)
        residual = d.l - evaluate_quadratic(qcost, s.X, s.U)
        self._adapt_step(dyn, qcost)
        epsilon = self.cfg.base_kl_step * self.step_mult * T
        t0 = time.perf_counter()
        res = lqr_flm(qcost, dyn, self.controller, epsilon, self.eta)
        sec["lqr_flm"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        new, etas = res.controller, np.zeros(T)
        if self.cfg.use_pi2:
            new, etas = pi2_update(
                res.controller, s.noise, residual, d.l, self.cfg.pi2_kl, self.cfg.covariance_damping,
                self.cfg.pi2_min_temperature, self.cfg.min_variance,
            )  # fmt: skip
        sec["pi2"] = time.perf_counter() - t0
        totals = d.l.sum(axis=1)
        stats = IterationStats(
            float(totals.mean()), float(totals.std()), epsilon, res.eta, res.kl, self.step_mult,
            float(np.abs(residual).sum() / max(np.abs(d.l).sum(), 1e-12)), float(etas.mean()), sec,
        )  # fmt: skip
        self._prev = _Previous(self.controller, dyn, qcost)
        self.controller, self.eta = new, res.eta
        self.history.append(stats)
        return stats
