"""PI² on the residual cost (Theodorou et al. 2010; as used by PILQR, Chebotar et al. 2017, §4.2).

For each step ``t`` and sample ``i`` the cost-to-go is ``S_i,t = Σ_{j≥t} c_i,j``. The sample weights
are a softmax with temperature η_t,

    P_i,t = exp(−S_i,t / η_t) / Σ_l exp(−S_l,t / η_t),

where η_t minimises the REPS-style dual ``g(η) = η ε + η log(1/N Σ_i exp(−(S_i − min S)/η)) − min S``
(so that ``KL(P || uniform) = ε`` at its minimum when the constraint binds). Only the feed-forward term and the
covariance are updated: ``k_t = Σ_i P_i,t ũ_i,t`` and ``Sigma_t ∝ Sigma_old`` (covariance damping)
with the weighted ML covariance of the feed-forward controls ``ũ_i,t = k_t^LQR + L_t^LQR ξ_i,t``
rebuilt from each sample's stored noise ξ (``use_lqr_actions`` of the PILQR paper).

Two deviations from the reference code, each measured in docs/mop_rl.md:

- the weighted covariance is divided by ``1 − Σ_i P_i²`` (unbiased for reliability weights).
  Without it, weights uncorrelated with the noise (a residual that is only process noise) shrink Σ
  by that factor every iteration and exploration collapses within ~20 iterations, after which the
  dynamics cannot be fitted any more;
- with ``centered = True`` (the default) the feed-forward update averages the noise about its
  sample mean, ``k_t = k_t^LQR + L_t Σ_i P_i,t (ξ_i,t − ξ̄_t)``: a control variate. Its expectation
  is the reference's ``Σ_i P_i,t ũ_i,t`` (``E[ξ̄] = 0``), but weights that carry no information
  (uniform) leave k unchanged instead of moving it by ``L_t ξ̄_t``, a random step of ``1/√N`` of the
  exploration's standard deviation every iteration. The covariance update is the same either way.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize_scalar

from mimic.policies.pilqr.lqr import LinearGaussianController


def cost_to_go(costs: np.ndarray) -> np.ndarray:
    """``S_i,t = Σ_{j≥t} c_i,j`` for costs (N, T)."""
    return np.cumsum(costs[:, ::-1], axis=1)[:, ::-1]


def pi2_weights(S: np.ndarray, eta: float) -> np.ndarray:
    """Softmax weights ``exp(−S_i/η) / Σ_l exp(−S_l/η)`` of cost-to-go values S (N,), shift-stabilised."""
    z = -(S - S.min()) / eta
    w = np.exp(z)
    return w / w.sum()


def pi2_dual(eta: float, S: np.ndarray, epsilon: float) -> float:
    """The REPS dual of the temperature, ``g(η) = η ε + η log(1/N Σ exp(−(S_i − min S)/η)) − min S``."""
    s_min = S.min()
    return float(eta * epsilon + eta * np.log(np.mean(np.exp(-(S - s_min) / eta))) - s_min)


def pi2_temperature(S: np.ndarray, epsilon: float, eta_min: float = 1e-3) -> float:
    """The η ≥ ``eta_min`` minimising :func:`pi2_dual` (1-D bounded search in ``log η``)."""
    spread = float(S.max() - S.min())
    if spread <= 0.0:
        return max(eta_min, 1.0)
    lo, hi = np.log(max(eta_min, 1e-6 * spread)), np.log(1e6 * spread + eta_min)
    res = minimize_scalar(
        lambda le: pi2_dual(float(np.exp(le)), S, epsilon), bounds=(lo, hi), method="bounded"
    )
    return float(max(eta_min, np.exp(res.x)))


def pi2_update(
    lqr: LinearGaussianController,
    noise: np.ndarray,
    residual_costs: np.ndarray,
    total_costs: np.ndarray,
    epsilon: float,
    covariance_damping: float = 2.0,
    eta_min: float = 1e-3,
    min_variance: float = 0.0,
    centered: bool = True,
) -> tuple[LinearGaussianController, np.ndarray]:
    """One PI² step on top of the LQR-FLM controller; returns the controller and η_t (T,).

    ``noise`` (N, T, dU) is each sample's standard-normal exploration noise; η_t is set by the KL
    dual on the total cost-to-go and then applied to the residual cost-to-go (as in the PILQR code
    of the GPS library). With ``covariance_damping = d > 0`` the new covariance is
    ``(tr(Sigma_old⁻¹ Ŝ)/dU)^(1/d) · Sigma_old`` for the weighted ML estimate Ŝ. Eigenvalues below
    ``min_variance`` are raised to it (exploration floor: a collapsed Σ makes the next KL step
    numerically meaningless). ``centered`` subtracts the noise's sample mean over the N samples
    before the update (see the module docstring); ``False`` is the reference code's update.
    """
    L = lqr.chol()
    xi = noise - noise.mean(axis=0, keepdims=True) if centered else noise
    ffw = lqr.k[None] + np.einsum("tuv,ntv->ntu", L, xi)  # ũ_i,t, (N, T, dU)
    S_res, S_tot = cost_to_go(residual_costs), cost_to_go(total_costs)
    k, Sigma = np.empty_like(lqr.k), np.empty_like(lqr.Sigma)
    etas = np.empty(lqr.T)
    for t in range(lqr.T):
        etas[t] = pi2_temperature(S_tot[:, t], epsilon, eta_min)
        P = pi2_weights(S_res[:, t], etas[t])
        k[t] = P @ ffw[:, t]
        d = ffw[:, t] - k[t]
        # weighted covariance with the reliability-weights correction 1/(1 − Σ P²): the plain weighted
        # ML estimate shrinks Σ by (1 − Σ P²) on average even when the weights carry no information
        S_hat = np.einsum("n,ni,nj->ij", P, d, d) / max(1.0 - float(P @ P), 1e-12)
        if covariance_damping > 0:
            mult = np.trace(np.linalg.solve(lqr.Sigma[t], S_hat)) / lqr.dU
            Sigma[t] = max(mult, 1e-12) ** (1.0 / covariance_damping) * lqr.Sigma[t]
        else:
            Sigma[t] = S_hat + 1e-10 * np.eye(lqr.dU)
        if min_variance > 0:
            lam, V = np.linalg.eigh(Sigma[t])
            Sigma[t] = (V * np.maximum(lam, min_variance)) @ V.T
    return LinearGaussianController(lqr.K.copy(), k, Sigma), etas
