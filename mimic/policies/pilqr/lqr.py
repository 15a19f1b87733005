"""Linear-Gaussian trajectory distributions and the LQR-FLM update under a KL constraint.

Notation (Levine & Abbeel 2014; Chebotar et al. 2017, "PILQR"): state ``x_t`` (dX), action ``u_t``
(dU), ``xu_t = [x_t; u_t]``, horizon ``T`` (t = 0..T-1).

* controller ``p(u_t | x_t) = N(K_t x_t + k_t, Sigma_t)`` (:class:`LinearGaussianController`);
* dynamics ``p(x_{t+1} | x_t, u_t) = N(Fm_t xu_t + fv_t, dyn_covar_t)``, ``x_0 ~ N(x0mu, x0sigma)``
  (:class:`LinearGaussianDynamics`);
* quadratic cost ``ĉ_t(xu) = ½ xuᵀ Cm_t xu + cv_tᵀ xu + cc_t`` (:class:`QuadraticCost`).

The LQR-FLM step solves ``min_p E_p[Σ_t ĉ_t]  s.t.  KL(p(τ) || p_old(τ)) ≤ ε``. Its Lagrangian divided by
the dual variable η is ``E_p[Σ_t ĉ_t/η − log p_old(u_t|x_t)] − H(p)``: a maximum-entropy LQR whose
solution is linear-Gaussian with ``Sigma_t = Q_uu⁻¹`` (:func:`backward_pass`). η is found by dual
gradient descent: the dual's gradient is ``ε − KL(η)``, monotone in η, and :func:`lqr_flm` drives it
to zero by a bracketing search in ``log η``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from mimic.errors import SolverError


class NotPositiveDefiniteError(SolverError):
    """The backward pass met a non-PD ``M_uu`` at step :attr:`step` (its η_t is too small)."""

    def __init__(self, message: str, step: int) -> None:
        super().__init__(message)
        self.step = step


@dataclass(frozen=True)
class LinearGaussianController:
    """``u_t ~ N(K_t x_t + k_t, Sigma_t)``; K (T, dU, dX), k (T, dU), Sigma (T, dU, dU)."""

    K: np.ndarray
    k: np.ndarray
    Sigma: np.ndarray

    @property
    def T(self) -> int:
        return int(self.K.shape[0])

    @property
    def dU(self) -> int:
        return int(self.K.shape[1])

    @property
    def dX(self) -> int:
        return int(self.K.shape[2])

    def chol(self) -> np.ndarray:
        """Lower Cholesky factors ``L_t`` with ``Sigma_t = L_t L_tᵀ``, (T, dU, dU)."""
        return np.linalg.cholesky(self.Sigma)

    def act(self, t: int, x: np.ndarray, noise: np.ndarray) -> np.ndarray:
        """``u_t = K_t x + k_t + L_t ξ`` for a standard-normal ``noise`` ξ (dU,)."""
        return self.K[t] @ x + self.k[t] + np.linalg.cholesky(self.Sigma[t]) @ noise

    @staticmethod
    def constant(T: int, dX: int, u0: np.ndarray, variance: float) -> LinearGaussianController:
        """The initial controller: no feedback, ``k_t = u0``, ``Sigma_t = variance · I``."""
        dU = len(u0)
        return LinearGaussianController(
            np.zeros((T, dU, dX)),
            np.tile(np.asarray(u0, float), (T, 1)),
            np.tile(variance * np.eye(dU), (T, 1, 1)),
        )


@dataclass(frozen=True)
class LinearGaussianDynamics:
    """``x_{t+1} ~ N(Fm_t [x_t; u_t] + fv_t, dyn_covar_t)``: Fm (T, dX, dX+dU), fv (T, dX), dyn_covar (T, dX, dX)."""

    Fm: np.ndarray
    fv: np.ndarray
    dyn_covar: np.ndarray
    x0mu: np.ndarray
    x0sigma: np.ndarray


@dataclass(frozen=True)
class QuadraticCost:
    """``ĉ_t(xu) = ½ xuᵀ Cm_t xu + cv_tᵀ xu + cc_t``: Cm (T, dXU, dXU), cv (T, dXU), cc (T,)."""

    Cm: np.ndarray
    cv: np.ndarray
    cc: np.ndarray


def forward_pass(pol: LinearGaussianController, dyn: LinearGaussianDynamics) -> tuple[np.ndarray, np.ndarray]:
    """State-action marginals ``p(xu_t) = N(mu_t, sigma_t)``: mu (T, dXU), sigma (T, dXU, dXU).

    ``sigma_t = [[S, S Kᵀ], [K S, K S Kᵀ + Σ_t]]`` is written block by block into the output (the
    same products as assembling it with ``np.block``, bit for bit, without the per-step assembly).
    """
    T, dX, dU = pol.T, pol.dX, pol.dU
    mu = np.zeros((T, dX + dU))
    sigma = np.zeros((T, dX + dU, dX + dU))
    mx, Sxx = np.asarray(dyn.x0mu, float), np.asarray(dyn.x0sigma, float)
    for t in range(T):
        K, s = pol.K[t], sigma[t]
        mu[t, :dX], mu[t, dX:] = mx, K @ mx + pol.k[t]
        KS = K @ Sxx
        s[:dX, :dX], s[:dX, dX:], s[dX:, :dX], s[dX:, dX:] = Sxx, Sxx @ K.T, KS, KS @ K.T + pol.Sigma[t]
        if t < T - 1:
            mx = dyn.Fm[t] @ mu[t] + dyn.fv[t]
            Sxx = dyn.Fm[t] @ s @ dyn.Fm[t].T + dyn.dyn_covar[t]
            Sxx = 0.5 * (Sxx + Sxx.T)
    return mu, sigma


def expected_cost(
    pol: LinearGaussianController, dyn: LinearGaussianDynamics, cost: QuadraticCost
) -> np.ndarray:
    """``E[ĉ_t]`` per step under the marginals (the "Laplace" cost estimate), (T,)."""
    mu, sigma = forward_pass(pol, dyn)
    quad = 0.5 * np.einsum("ti,tij,tj->t", mu, cost.Cm, mu) + 0.5 * np.einsum("tij,tji->t", cost.Cm, sigma)
    return quad + np.einsum("ti,ti->t", cost.cv, mu) + cost.cc


def kl_per_step(
    new: LinearGaussianController, old: LinearGaussianController, mu: np.ndarray, sigma: np.ndarray
) -> np.ndarray:
    """``E_{x_t ~ p_new}[KL(p_new(u_t|x_t) || p_old(u_t|x_t))]`` per step, (T,).

    With identical dynamics this sums to ``KL(p_new(τ) || p_old(τ))`` exactly (chain rule). For
    ``x ~ N(m, S)`` and ``Δ(x) = (K_new − K_old) x + (k_new − k_old)``:
    ``½[tr(Σ_old⁻¹Σ_new) − dU + log|Σ_old| − log|Σ_new| + Δ(m)ᵀΣ_old⁻¹Δ(m) + tr(ΔKᵀΣ_old⁻¹ΔK S)]``,
    all steps at once.
    """
    dX, dU = new.dX, new.dU
    P_old = np.linalg.inv(old.Sigma)
    dK, dk = new.K - old.K, new.k - old.k
    m, S = mu[:, :dX], sigma[:, :dX, :dX]
    d = np.einsum("tux,tx->tu", dK, m) + dk
    _, ld_old = np.linalg.slogdet(old.Sigma)
    _, ld_new = np.linalg.slogdet(new.Sigma)
    PdK, dKS = P_old @ dK, dK @ np.swapaxes(S, 1, 2)  # (T, dU, dX): tr(ΔKᵀPΔK S) = Σ (PΔK) ⊙ (ΔK Sᵀ)
    out = 0.5 * (
        np.einsum("tuv,tvu->t", P_old, new.Sigma)
        - dU
        + ld_old
        - ld_new
        + np.einsum("tu,tuv,tv->t", d, P_old, d)
        + np.einsum("tux,tux->t", PdK, dKS)
    )
    return np.maximum(out, 0.0)


def trajectory_kl(
    new: LinearGaussianController, old: LinearGaussianController, dyn: LinearGaussianDynamics
) -> float:
    """``KL(p_new(τ) || p_old(τ))`` under shared dynamics (sum of :func:`kl_per_step`)."""
    mu, sigma = forward_pass(new, dyn)
    return float(kl_per_step(new, old, mu, sigma).sum())


def _kl_terms(old: LinearGaussianController) -> tuple[np.ndarray, np.ndarray]:
    """``−log p_old(u|x)`` up to a constant as (T, dXU, dXU) and (T, dXU) quadratic/linear terms over xu."""
    P = np.linalg.inv(old.Sigma)  # (T, dU, dU)
    K, k = old.K, old.k
    KtP = np.einsum("tui,tuv->tiv", K, P)  # K_tᵀ P_t, (T, dX, dU)
    PKLm = np.block([[KtP @ K, -KtP], [-(P @ K), P]])
    PKLv = np.concatenate([np.einsum("tiv,tv->ti", KtP, k), -np.einsum("tuv,tv->tu", P, k)], axis=1)
    return PKLm, PKLv


def backward_pass(
    cost: QuadraticCost,
    dyn: LinearGaussianDynamics,
    old: LinearGaussianController,
    eta: float | np.ndarray,
) -> LinearGaussianController:
    """Max-entropy LQR of the KL Lagrangian ``E[Σ_t ĉ_t] + Σ_t η_t (E[KL_t] − ε_t)``.

    ``eta`` is one dual η for the trajectory-wide bound or one η_t per step (T,). With the raw
    Q-function ``Q_t = ĉ_t + E[V_{t+1}(x')]`` the step-t problem is ``min_p E_p[Q_t/η_t − log p_old] − H(p)``:
    ``M_t = Q_t/η_t − log p_old`` (quadratic over xu), ``K_t = −M_uu⁻¹M_ux``, ``k_t = −M_uu⁻¹m_u``,
    ``Sigma_t = M_uu⁻¹``, and the value passed back is ``V_t = η_t (M_xx + M_xu K_t)`` (Schur
    complement, in cost units). With one η this is LQR on ``ĉ/η − log p_old`` (Levine & Abbeel 2014).

    Raises :class:`SolverError` when ``M_uu`` is not positive definite (η_t too small).
    """
    T, dX, dU = old.T, old.dX, old.dU
    etas = np.broadcast_to(np.asarray(eta, float), (T,))
    PKLm, PKLv = _kl_terms(old)
    K, k, Sigma = np.zeros((T, dU, dX)), np.zeros((T, dU)), np.zeros((T, dU, dU))
    Vxx, Vx = np.zeros((dX, dX)), np.zeros(dX)
    ix, iu = slice(0, dX), slice(dX, dX + dU)
    for t in range(T - 1, -1, -1):
        Qtt, Qt = cost.Cm[t].copy(), cost.cv[t].copy()
        if t < T - 1:
            F, f = dyn.Fm[t], dyn.fv[t]
            Qtt += F.T @ Vxx @ F
            Qt += F.T @ (Vx + Vxx @ f)
        M = Qtt / etas[t] + PKLm[t]
        M = 0.5 * (M + M.T)
        m = Qt / etas[t] + PKLv[t]
        try:
            L = np.linalg.cholesky(M[iu, iu])
        except np.linalg.LinAlgError as e:
            eig = np.linalg.eigvalsh(M[iu, iu]).min()
            raise NotPositiveDefiniteError(
                f"LQR-FLM: M_uu at t={t} is not positive definite (min eigenvalue {eig:.3g}, η={etas[t]:.3g})",
                t,
            ) from e
        Linv = np.linalg.inv(L)
        Sigma[t] = Linv.T @ Linv
        K[t] = -Sigma[t] @ M[iu, ix]
        k[t] = -Sigma[t] @ m[iu]
        Vxx = etas[t] * (M[ix, ix] + M[ix, iu] @ K[t])
        Vxx = 0.5 * (Vxx + Vxx.T)
        Vx = etas[t] * (m[ix] + M[ix, iu] @ k[t])
    return LinearGaussianController(K, k, Sigma)


@dataclass(frozen=True)
class LqrFlmResult:
    """The LQR-FLM outcome: the new controller, its dual variable and achieved KL."""

    controller: LinearGaussianController
    eta: float  # the dual variable η at the solution
    kl: float  # KL(p_new(τ) || p_old(τ)) under the fitted dynamics
    epsilon: float  # the KL bound ε it was solved for
    iterations: int  # dual iterations used


def lqr_flm(
    cost: QuadraticCost,
    dyn: LinearGaussianDynamics,
    old: LinearGaussianController,
    epsilon: float,
    eta0: float = 1.0,
    *,
    rtol: float = 0.01,
    eta_min: float = 1e-8,
    eta_max: float = 1e16,
    max_iter: int = 60,
) -> LqrFlmResult:
    """Solve the KL-constrained step: find η with ``|KL(η) − ε| ≤ rtol·ε`` (or KL < ε at ``eta_min``).

    Dual gradient descent on η with a bracket: KL(η) decreases with η, so KL > ε (or a non-PD
    ``Q_uu``) raises the lower bracket, KL < ε lowers the upper one; unbracketed steps move η by ×10,
    bracketed ones take the geometric midpoint.
    """
    lo, hi = eta_min, eta_max
    eta = float(np.clip(eta0, eta_min, eta_max))
    best: LqrFlmResult | None = None
    for it in range(1, max_iter + 1):
        try:
            pol = backward_pass(cost, dyn, old, eta)
            kl = trajectory_kl(pol, old, dyn)
        except (SolverError, np.linalg.LinAlgError):
            pol, kl = None, np.inf
        if not np.isfinite(kl):  # a NaN KL (ill-conditioned Σ_old) counts as "step too large"
            pol, kl = None, np.inf
        if pol is not None:
            res = LqrFlmResult(pol, eta, kl, epsilon, it)
            if kl <= epsilon * (1 + rtol):
                best = res  # feasible
                if kl >= epsilon * (1 - rtol) or eta <= eta_min * (1 + 1e-9):
                    return res
        if kl > epsilon:
            lo = eta
        else:
            hi = eta
        eta = (
            np.sqrt(lo * hi)
            if (lo > eta_min and hi < eta_max)
            else (eta * 10.0 if kl > epsilon else eta / 10.0)
        )
        eta = float(np.clip(eta, eta_min, eta_max))
    if best is None:
        raise SolverError(
            f"LQR-FLM: no η in [{eta_min:g}, {eta_max:g}] met KL ≤ ε={epsilon:.3g} after {max_iter} iterations "
            f"(last η={eta:.3g}, bracket [{lo:.3g}, {hi:.3g}]; Σ_old eigenvalues in "
            f"[{np.linalg.eigvalsh(old.Sigma).min():.3g}, {np.linalg.eigvalsh(old.Sigma).max():.3g}])"
        )
    return replace(best, iterations=max_iter)


@dataclass(frozen=True)
class PerStepResult:
    """The per-step LQR-FLM outcome: controller, duals η_t, achieved KL_t and bounds ε_t, all (T,)."""

    controller: LinearGaussianController
    eta: np.ndarray  # η_t at the solution
    kl: np.ndarray  # E_{x_t ~ p_new}[KL(p_new(u_t|x_t) || p_old(u_t|x_t))] under the fitted dynamics
    epsilon: np.ndarray  # the bounds ε_t it was solved for
    iterations: int  # dual iterations used
    converged: bool  # every step within [lo·ε_t, hi·ε_t] (or below with η_t at its floor)


def lqr_flm_per_step(
    cost: QuadraticCost,
    dyn: LinearGaussianDynamics,
    old: LinearGaussianController,
    epsilon: np.ndarray,
    eta0: np.ndarray | float = 1.0,
    *,
    band: tuple[float, float] = (0.8, 1.02),
    eta_min: float = 1e-8,
    eta_max: float = 1e16,
    max_iter: int = 200,
) -> PerStepResult:
    """One KL bound per step: find η_t with ``band[0]·ε_t ≤ KL_t(η) ≤ band[1]·ε_t`` for every t.

    The dual's gradient in η_t is ``KL_t − ε_t``. When the mean shift dominates, ``KL_t ∝ η_t⁻²``,
    so each iteration moves ``log η_t`` by ``½ (log KL_t − log ε_t)`` (clipped to a factor 10):
    Newton's step in log space for that power law, for all steps at once. A non-PD ``M_uu`` at step t
    multiplies η_t by 10. If the band is never met for every step, the iterate with the smallest
    worst ratio ``max_t KL_t/ε_t`` among those within ``band[1]`` is returned (``converged`` False);
    if none is within it, :class:`SolverError` names the steps over their bound.
    """
    T = old.T
    eps = np.broadcast_to(np.asarray(epsilon, float), (T,)).copy()
    eta = np.clip(np.broadcast_to(np.asarray(eta0, float), (T,)).copy(), eta_min, eta_max)
    best: PerStepResult | None = None
    kl = np.full(T, np.inf)
    for it in range(1, max_iter + 1):
        try:
            pol = backward_pass(cost, dyn, old, eta)
        except NotPositiveDefiniteError as e:
            eta[e.step] = min(eta[e.step] * 10.0, eta_max)
            continue
        mu, sigma = forward_pass(pol, dyn)
        kl = kl_per_step(pol, old, mu, sigma)
        if not np.all(np.isfinite(kl)):  # ill-conditioned Σ_old: treat as "step too large" everywhere
            eta = np.minimum(eta * 10.0, eta_max)
            continue
        at_floor = eta <= eta_min * (1 + 1e-9)
        under = kl <= band[1] * eps
        if np.all(under):
            res = PerStepResult(pol, eta.copy(), kl, eps, it, False)
            if best is None or np.max(kl / eps) > np.max(best.kl / best.epsilon):
                best = res  # feasible and closest to the bound
            if np.all((kl >= band[0] * eps) | at_floor):
                return replace(res, converged=True)
        ratio = np.maximum(kl, 1e-300) / eps
        eta = np.clip(eta * np.clip(np.sqrt(ratio), 0.1, 10.0), eta_min, eta_max)
    if best is None:
        over = np.flatnonzero(kl > band[1] * eps)
        raise SolverError(
            f"LQR-FLM (per-step KL): after {max_iter} iterations steps {over.tolist()} still exceed their bound "
            f"(KL/ε up to {np.max(kl / eps):.3g}; η in [{eta.min():.3g}, {eta.max():.3g}])"
        )
    return replace(best, iterations=max_iter)
