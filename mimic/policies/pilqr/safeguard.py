"""What keeps PILQR from keeping a worse controller (ours; the PILQR paper has neither step).

1. **The returned controller stays within the KL bound.** LQR-FLM's step meets its bound
   ``KL_t(p̂ ‖ p_old) ≤ ε_t`` under the fitted dynamics, but PI² then moves ``k_t`` and ``Σ_t`` with no
   bound of its own (on random LQ problems a median 3.7 ε, up to 196 ε per iteration). :func:`project`
   measures the KL of the PI² controller against the sampling controller under the same fitted
   dynamics and, where it exceeds the bound, returns the controller on the segment from LQR-FLM's
   (λ = 0, within the bound) to PI²'s (λ = 1) with the largest λ that is within it (bisection):
   ``k = k_lqr + λ (k_pi2 − k_lqr)``, ``Σ = Σ_lqr + λ (Σ_pi2 − Σ_lqr)``. (Shortening the whole step
   from the sampling controller toward PI²'s instead was measured worse on the LQ problems: 1.06 J*
   against 1.0006 J* with the reference PI² update, docs/mop_rl.md.)
2. **The step follows the measured improvement.** :func:`improvement_multiplier` is the GPS
   library's rule (``algorithm.py::_update_step_size``, Levine & Abbeel 2014): with the model's
   predicted improvement ``pred`` of the last step and the improvement the new rollouts measured,
   the step is multiplied by ``pred / (2 · max(1e-4, pred − actual))``, clamped to [0.1, 5]; a cost
   that rose (``actual < 0``) always shrinks it (below 0.5).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mimic.policies.pilqr.lqr import (
    LinearGaussianController,
    LinearGaussianDynamics,
    forward_pass,
    kl_per_step,
)

KL_TOLERANCE = 1.02  # LQR-FLM's per-step duals land KL_t in [0.8, 1.02] ε_t: the bound as met


@dataclass(frozen=True)
class Projection:
    """The returned controller, its KL_t against the sampling controller (T,), and the PI² share λ."""

    controller: LinearGaussianController
    kl: np.ndarray
    lam: float


def kl_to(
    new: LinearGaussianController, old: LinearGaussianController, dyn: LinearGaussianDynamics
) -> np.ndarray:
    """``E_{x_t ~ p_new}[KL(new(u_t|x_t) ‖ old(u_t|x_t))]`` per step under the fitted dynamics, (T,)."""
    mu, sigma = forward_pass(new, dyn)
    return kl_per_step(new, old, mu, sigma)


def _excess(kl: np.ndarray, eps: np.ndarray, per_step: bool) -> float:
    """How far over the bound (≤ 1: within): max_t KL_t / ε_t, or Σ KL / Σ ε for a trajectory bound."""
    return float(np.max(kl / eps)) if per_step else float(kl.sum() / eps.sum())


def mix(a: LinearGaussianController, b: LinearGaussianController, lam: float) -> LinearGaussianController:
    """The controller ``a + λ (b − a)`` in (K, k, Σ) (Σ stays positive definite for λ in [0, 1])."""
    return LinearGaussianController(
        a.K + lam * (b.K - a.K), a.k + lam * (b.k - a.k), a.Sigma + lam * (b.Sigma - a.Sigma)
    )


def project(
    lqr: LinearGaussianController,
    pi2: LinearGaussianController,
    old: LinearGaussianController,
    dyn: LinearGaussianDynamics,
    eps: np.ndarray,
    per_step: bool,
    iters: int = 20,
) -> Projection:
    """PI²'s controller if within the KL bound, else the largest step from LQR-FLM's toward it that is
    (module doc). The bound is ``KL_TOLERANCE · ε`` or what LQR-FLM's controller itself reached,
    whichever is larger (λ = 0 is always feasible).

    PI² keeps LQR-FLM's gains K (:func:`~mimic.policies.pilqr.pi2.pi2_update`); then the state
    marginals of every controller on the segment are the same mix of the two ends' (the forward pass
    is affine in ``k`` and ``Σ`` for fixed K), so the bisection needs no forward pass of its own."""
    ends = [forward_pass(c, dyn) for c in (lqr, pi2)]
    kl = kl_per_step(pi2, old, *ends[1])
    limit = max(KL_TOLERANCE, _excess(kl_per_step(lqr, old, *ends[0]), eps, per_step))
    if _excess(kl, eps, per_step) <= limit:
        return Projection(pi2, kl, 1.0)
    same_gains = np.array_equal(lqr.K, pi2.K)

    def kl_at(lam: float) -> tuple[LinearGaussianController, np.ndarray]:
        c = mix(lqr, pi2, lam)
        if not same_gains:
            return c, kl_to(c, old, dyn)
        (mu0, s0), (mu1, s1) = ends
        return c, kl_per_step(c, old, mu0 + lam * (mu1 - mu0), s0 + lam * (s1 - s0))

    lo, hi = 0.0, 1.0
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        if _excess(kl_at(mid)[1], eps, per_step) <= limit:
            lo = mid
        else:
            hi = mid
    out, kl = kl_at(lo)
    return Projection(out, kl, lo)


def improvement_multiplier(predicted: float, actual: float) -> float:
    """GPS's step factor from the predicted and measured improvement of the last step (module doc)."""
    if not (np.isfinite(predicted) and np.isfinite(actual)):
        return 0.5
    if predicted <= 0:  # the model expected no gain: keep the step unless the cost rose
        return 0.5 if actual < 0 else 1.0
    return float(np.clip(predicted / (2.0 * max(1e-4, predicted - actual)), 0.1, 5.0))
