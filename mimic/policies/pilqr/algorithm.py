"""One PILQR iteration (Chebotar et al. 2017, Alg. 1), independent of how samples are collected.

Given N samples of the current controller ``p⁽ⁱ⁻¹⁾`` (states X (N,T,dX), actions U (N,T,dU), the
standard-normal exploration noise ξ (N,T,dU) that produced them):

1. fit linear-Gaussian dynamics with the GMM prior (:mod:`.dynamics`);
2. fit the quadratic cost approximation ĉ from the samples (:mod:`.cost`) and the residual
   ``c̃_i,t = c_i,t − ĉ_t(x̂_i,t, û_i,t)``, where ``(x̂_i, û_i)`` re-simulates sample i's noise ξ_i
   through the *fitted* dynamics from ``x̂_0 = μ_x0`` under ``p⁽ⁱ⁻¹⁾`` (:func:`simulated_cost`):
   c̃ holds what the LQR model misses, the model's error included (§4.1 of the paper; the GPS
   code's ``approximated_cost``);
3. adapt the KL step from the residual fraction (§4.2): per step t, if the residual cost-to-go
   ``Σ_{j≥t}|c̃_j|`` is more than ``residual_dec`` of ``Σ_{j≥t}|c_j|`` halve ε_t, below
   ``residual_inc`` double it (within [min_step_mult, max_step_mult]); ``ε_t = base_kl_step · mult_t``;
4. LQR-FLM under one bound per step ``E[KL_t(p̂ || p⁽ⁱ⁻¹⁾)] ≤ ε_t`` with a dual η_t each (default), or
   under the trajectory-wide ``Σ_t KL_t ≤ Σ_t ε_t`` with one η (:mod:`.lqr`);
5. PI² on the residual cost-to-go with the stored noise, its temperatures η_t set by the KL dual on
   the total cost-to-go (:mod:`.pi2`; the noise centred on its sample mean unless
   ``pi2_centered = false``) → ``p⁽ⁱ⁾``;
6. (ours, not in the paper) keep enough exploration to fit the next model: :func:`exploration_floor`.

``use_pi2 = false`` stops after 4 (LQR-FLM); ``use_lqr = false`` skips 1-4 and runs PI² alone on
the total cost with the current controller's samples (model-free).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from mimic.policies.pilqr.config import AlgorithmConfig
from mimic.policies.pilqr.cost import Cost, evaluate_quadratic, quadratic_approximation
from mimic.policies.pilqr.dynamics import GMMPrior, fit_dynamics, one_blas_thread
from mimic.policies.pilqr.lqr import (
    LinearGaussianController,
    LinearGaussianDynamics,
    QuadraticCost,
    expected_cost,
    forward_pass,
    kl_per_step,
    lqr_flm,
    lqr_flm_per_step,
)
from mimic.policies.pilqr.pi2 import cost_to_go, pi2_update
from mimic.policies.pilqr.safeguard import improvement_multiplier, kl_to, project


@dataclass(frozen=True)
class Samples:
    """N rollouts of one controller: X (N,T,dX), U (N,T,dU), noise ξ (N,T,dU); ``failures``: dropped rollouts."""

    X: np.ndarray
    U: np.ndarray
    noise: np.ndarray
    failures: tuple[str, ...] = ()  # "env seed S, rollout E, step t" of each rollout a simulator error ended


@dataclass
class IterationStats:
    """What one iteration logs (the metric namespace of ``mimic train pilqr``)."""

    cost_mean: float  # mean total cost of the samples the iteration started from
    cost_std: float  # their standard deviation
    epsilon: float  # Σ_t ε_t: the KL budget of the LQR-FLM step (nats)
    eta: float  # mean LQR-FLM dual η_t at the solution
    kl: float  # Σ_t KL_t(p̂ || p_old) achieved by LQR-FLM (fitted dynamics)
    kl_ratio_max: float  # max_t KL_t / ε_t (per-step bound) or Σ KL / Σ ε (trajectory bound)
    step_mult: float  # mean step multiplier after adaptation
    residual_fraction: float  # Σ|c̃| / Σ|c|: how much of the cost the LQR model does not explain
    pi2_eta_mean: float  # mean PI² temperature over t
    seconds: dict[str, float] = field(default_factory=dict)  # time split: dynamics, lqr_flm, pi2
    predicted_improvement: float = float("nan")  # the last step's Σ E[ĉ] drop the model predicted
    actual_improvement: float = float("nan")  # the drop the rollouts measured (mean total cost)
    rejected: bool = False  # the last step raised the cost: reverted to the best controller, no update
    kl_returned: float = float("nan")  # Σ_t KL_t(returned ‖ sampling) under the fitted dynamics (nats)
    kl_returned_ratio_max: float = float("nan")  # its max_t KL_t / ε_t (per-step) or Σ KL / Σ ε
    pi2_share: float = float("nan")  # λ of the PI² step kept within the bound (1: all of it)


@dataclass(frozen=True)
class StepRecord:
    """The last update's controllers: the sampling one, LQR-FLM's, the returned one, and ε_t (T,)."""

    old: LinearGaussianController
    lqr: LinearGaussianController
    new: LinearGaussianController
    epsilon: np.ndarray
    dynamics: LinearGaussianDynamics | None


def simulated_cost(
    s: Samples, pol: LinearGaussianController, dyn: LinearGaussianDynamics, qcost: QuadraticCost
) -> np.ndarray:
    """``ĉ_t`` along each sample's noise re-simulated through the fitted dynamics, (N, T).

    ``x̂_0 = μ_x0``, ``û_t = K_t x̂_t + k_t + L_t ξ_i,t``, ``x̂_{t+1} = Fm_t [x̂_t; û_t] + fv_t`` (the mean
    model, no process noise): the LQR model's prediction of sample i's cost.
    """
    N, T, dU = s.noise.shape
    dX = pol.dX
    L = pol.chol()
    x = np.tile(np.asarray(dyn.x0mu, float), (N, 1))
    XU = np.zeros((N, T, dX + dU))
    for t in range(T):
        u = x @ pol.K[t].T + pol.k[t] + s.noise[:, t] @ L[t].T
        XU[:, t] = np.concatenate([x, u], axis=1)
        if t < T - 1:
            x = XU[:, t] @ dyn.Fm[t].T + dyn.fv[t]
    return evaluate_quadratic(qcost, XU[..., :dX], XU[..., dX:])


def exploration_floor(
    pol: LinearGaussianController, dyn: LinearGaussianDynamics, snr: float, cap: float
) -> LinearGaussianController:
    """Raise ``Sigma_t``'s eigenvalues to ``min(cap, snr · tr(Σ_dyn,t) / tr(B̂_t B̂_tᵀ))``.

    ``B̂_t`` is the fitted action matrix (the u-columns of ``Fm_t``): below that level the exploration
    moves the next state less than the fitted noise does, and the next dynamics fit cannot tell
    ``B̂_t`` from noise (the covariance of LQR-FLM and PI² shrinks every iteration, so without a
    floor the model decays once the controller is near a local optimum).
    """
    dX = pol.dX
    B = dyn.Fm[:, :, dX:]
    floor = (
        snr * np.trace(dyn.dyn_covar, axis1=1, axis2=2) / np.maximum(np.einsum("tij,tij->t", B, B), 1e-300)
    )
    floor = np.minimum(floor, cap)
    lam, V = np.linalg.eigh(pol.Sigma)
    Sigma = np.einsum("tij,tj,tkj->tik", V, np.maximum(lam, floor[:, None]), V)
    return LinearGaussianController(pol.K, pol.k, Sigma)


def residual_step_factor(
    residual: np.ndarray, costs: np.ndarray, dec: float, inc: float, per_step: bool
) -> np.ndarray:
    """The residual-fraction rule's factor per step (T,): 0.5 above ``dec``, 2 below ``inc``, else 1."""
    R, C = cost_to_go(np.abs(residual)).mean(axis=0), cost_to_go(np.abs(costs)).mean(axis=0)
    frac = R / np.maximum(C, 1e-300) if per_step else np.full(len(R), R[0] / max(C[0], 1e-300))
    return np.where(frac > dec, 0.5, np.where(frac < inc, 2.0, 1.0))


class Pilqr:
    """The PILQR optimiser state: the controller, the dynamics prior, the step multipliers and η."""

    def __init__(self, cfg: AlgorithmConfig, cost: Cost, controller: LinearGaussianController) -> None:
        self.cfg, self.cost, self.controller = cfg, cost, controller
        self.prior = GMMPrior(cfg.gmm_clusters, cfg.gmm_max_samples, cfg.prior_strength, cfg.seed)
        self.step_mult: np.ndarray = np.ones(controller.T)
        self.eta: np.ndarray | float = np.ones(controller.T) if cfg.kl_constraint == "per_step" else 1.0
        self._prev: tuple[LinearGaussianController, LinearGaussianDynamics, QuadraticCost] | None = None
        self.history: list[IterationStats] = []
        self.last_step: StepRecord | None = None
        # the best controller seen (lowest measured mean cost) and its cost, averaged over its batches
        self.best_controller, self.best_cost, self._best_batches = controller, float("inf"), 0
        self._pending: tuple[float, float] | None = None  # (cost measured before the step, predicted drop)

    def _adapt_step(
        self, residual: np.ndarray, costs: np.ndarray, dyn: LinearGaussianDynamics, qcost: QuadraticCost
    ) -> None:
        cfg = self.cfg
        if self._prev is None or cfg.step_rule == "constant":
            return
        if cfg.step_rule == "residual":
            factor = residual_step_factor(
                residual, costs, cfg.residual_dec, cfg.residual_inc, cfg.kl_constraint == "per_step"
            )
        else:  # "improvement": predicted vs actual improvement of the last step (Levine & Abbeel 2014)
            pol, pdyn, pcost = self._prev
            before = expected_cost(pol, pdyn, pcost).sum()
            pred = before - expected_cost(self.controller, pdyn, pcost).sum()
            actual = before - expected_cost(self.controller, dyn, qcost).sum()
            factor = np.full(self.controller.T, np.clip(pred / (2.0 * max(1e-4, pred - actual)), 0.1, 5.0))
        self.step_mult = np.clip(factor * self.step_mult, cfg.min_step_mult, cfg.max_step_mult)

    def _lqr_step(
        self, qcost: QuadraticCost, dyn: LinearGaussianDynamics, eps: np.ndarray
    ) -> tuple[LinearGaussianController, np.ndarray, float]:
        """LQR-FLM under the configured bound; returns (controller, KL_t (T,), worst KL/ε ratio)."""
        if self.cfg.kl_constraint == "per_step":
            res = lqr_flm_per_step(qcost, dyn, self.controller, eps, self.eta)
            self.eta = res.eta
            return res.controller, res.kl, float(np.max(res.kl / eps))
        tres = lqr_flm(qcost, dyn, self.controller, float(eps.sum()), float(np.mean(self.eta)))
        self.eta = tres.eta
        mu, sigma = forward_pass(tres.controller, dyn)
        kl = kl_per_step(tres.controller, self.controller, mu, sigma)
        return tres.controller, kl, float(kl.sum() / eps.sum())

    def _judge(self, cost: float) -> tuple[float, float, bool]:
        """Compare the measured cost of :attr:`controller`'s samples with the last step's prediction.

        Returns ``(predicted drop, measured drop, rejected)``. The best controller seen is kept (its
        cost averaged over every batch drawn from it, so one lucky batch does not freeze it); with
        ``keep_best`` a controller that measures worse than the best is replaced by the best and the
        step multipliers shrink by GPS's factor (:func:`~.safeguard.improvement_multiplier`); without
        it nothing changes (the published algorithm).
        """
        pred, actual = (float("nan"), float("nan"))
        if self._pending is not None:
            before, pred = self._pending
            actual = before - cost
        if self.controller is self.best_controller:
            n = self._best_batches
            self.best_cost = cost if n == 0 else (n * self.best_cost + cost) / (n + 1)
            self._best_batches = n + 1
            return pred, actual, False
        if cost <= self.best_cost:
            self.best_controller, self.best_cost, self._best_batches = self.controller, cost, 1
            return pred, actual, False
        if not self.cfg.keep_best:  # the published algorithm: no step change, the worse controller kept
            return pred, actual, False
        mult = improvement_multiplier(pred, actual) if np.isfinite(actual) and actual < 0 else 0.5
        self.step_mult = np.clip(mult * self.step_mult, self.cfg.min_step_mult, self.cfg.max_step_mult)
        self.controller = self.best_controller
        return pred, actual, True

    def observe(self, s: Samples) -> tuple[float, float, bool]:
        """Judge samples of :attr:`controller` without updating it (the run's last batch): keeps the
        best controller up to date; returns (predicted drop, measured drop, rejected)."""
        out = self._judge(float(self.cost(s.X, s.U).l.sum(axis=1).mean()))
        self._pending = None
        return out

    def _rejected_stats(self, totals: np.ndarray, pred: float, actual: float) -> IterationStats:
        eps = self.cfg.base_kl_step * self.step_mult
        return IterationStats(
            float(totals.mean()), float(totals.std()), float(eps.sum()), float(np.mean(self.eta)), 0.0, 0.0,
            float(self.step_mult.mean()), float("nan"), float("nan"), {}, pred, actual, True, 0.0, 0.0, 0.0,
        )  # fmt: skip

    def _predicted_drop(self, old: LinearGaussianController, new: LinearGaussianController,
                        dyn: LinearGaussianDynamics | None, qcost: QuadraticCost | None) -> float:  # fmt: skip
        """``Σ_t E[ĉ_t]`` under the fitted model: sampling controller minus returned controller."""
        if dyn is None or qcost is None:
            return float("nan")
        return float(expected_cost(old, dyn, qcost).sum() - expected_cost(new, dyn, qcost).sum())

    def _bound_returned(
        self, lqr: LinearGaussianController, new: LinearGaussianController, old: LinearGaussianController,
        dyn: LinearGaussianDynamics | None, eps: np.ndarray,
    ) -> tuple[LinearGaussianController, float, float, float]:  # fmt: skip
        """The returned controller (PI²'s step kept within the bound with ``bound_pi2``), its Σ_t KL_t
        against the sampling controller, its worst KL/ε ratio and the PI² share λ (NaN without a model)."""
        if dyn is None:
            return new, float("nan"), float("nan"), float("nan")
        per_step, share = self.cfg.kl_constraint == "per_step", float("nan")
        if self.cfg.bound_pi2 and self.cfg.use_pi2:
            proj = project(lqr, new, old, dyn, eps, per_step)
            new, share, kl_t = proj.controller, proj.lam, proj.kl
        else:
            kl_t = kl_to(new, old, dyn)
        ratio = float(np.max(kl_t / eps)) if per_step else float(kl_t.sum() / eps.sum())
        return new, float(kl_t.sum()), ratio, share

    def iteration(self, s: Samples) -> IterationStats:
        """Update :attr:`controller` from samples of it; returns the iteration's statistics.

        First the samples' measured cost is compared with what the last step predicted
        (:meth:`_judge`); a step that made the controller worse than the best seen is undone (the
        next samples are drawn from the best controller again) and nothing is fitted to its samples.
        BLAS runs on one thread: the matrices are at most (2dX + dU)² and the steps' products are
        batched, where a threaded BLAS took twice the time on 2 busy cores (docs/mop_rl.md).
        """
        with one_blas_thread():
            return self._iteration(s)

    def _iteration(self, s: Samples) -> IterationStats:
        cfg, T = self.cfg, self.controller.T
        d = self.cost(s.X, s.U)
        totals = d.l.sum(axis=1)
        pred, actual, rejected = self._judge(float(totals.mean()))
        if rejected:
            stats = self._rejected_stats(totals, pred, actual)
            self.history.append(stats)
            self._pending = (self.best_cost, 0.0)
            return stats
        old = self.controller
        sec = {"dynamics": 0.0, "lqr_flm": 0.0, "pi2": 0.0}
        residual, dyn, lqr, qcost = d.l, None, old, None
        kl, ratio, eps = np.zeros(T), 0.0, cfg.base_kl_step * self.step_mult
        if cfg.use_lqr:
            t0 = time.perf_counter()
            dyn = fit_dynamics(s.X, s.U, self.prior)
            sec["dynamics"] = time.perf_counter() - t0
            qcost = quadratic_approximation(s.X, s.U, d)
            residual = d.l - simulated_cost(s, old, dyn, qcost)
            self._adapt_step(residual, d.l, dyn, qcost)
            eps = cfg.base_kl_step * self.step_mult
            t0 = time.perf_counter()
            lqr, kl, ratio = self._lqr_step(qcost, dyn, eps)
            sec["lqr_flm"] = time.perf_counter() - t0
            self._prev = (old, dyn, qcost)
        new, etas = lqr, np.zeros(T)
        if cfg.use_pi2:
            t0 = time.perf_counter()
            new, etas = pi2_update(
                lqr, s.noise, residual, d.l, cfg.pi2_kl, cfg.covariance_damping, cfg.pi2_min_temperature,
                cfg.min_variance, cfg.pi2_centered,
            )  # fmt: skip
            sec["pi2"] = time.perf_counter() - t0
        if dyn is not None and cfg.exploration_snr > 0:
            new = exploration_floor(new, dyn, cfg.exploration_snr, cfg.init_variance)
        new, kl_ret, ratio_ret, share = self._bound_returned(lqr, new, old, dyn, eps)
        stats = IterationStats(
            float(totals.mean()), float(totals.std()), float(eps.sum()), float(np.mean(self.eta)),
            float(kl.sum()), ratio, float(self.step_mult.mean()),
            float(np.abs(residual).sum() / max(np.abs(d.l).sum(), 1e-12)) if cfg.use_lqr else 1.0,
            float(etas.mean()), sec, pred, actual, False, kl_ret, ratio_ret, share,
        )  # fmt: skip
        self._pending = (float(totals.mean()), self._predicted_drop(old, new, dyn, qcost))
        self.last_step = StepRecord(old, lqr, new, eps, dyn)
        self.controller = new
        self.history.append(stats)
        return stats
