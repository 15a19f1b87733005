"""The PILQR update's step-by-step loops as they ran before they were batched over time steps.

The baseline of the update in ``mimic bench --suite mop`` (the per-frame iteration runs its update
under :func:`reference_update`) and what tests/policies/pilqr/test_pilqr_batched.py compares the
batched functions of :mod:`mimic.policies.pilqr.lqr` and :mod:`mimic.policies.pilqr.dynamics` with:

* :func:`forward_pass` assembles each step's state-action covariance with ``np.block``;
* :func:`kl_per_step` inverts and factors one step's covariances per Python iteration;
* :func:`project` runs a forward pass for every bisection step;
* :func:`fit_dynamics` evaluates the GMM prior's responsibilities and solves the NIW-MAP fit one
  time step at a time (:func:`step_moments`, :func:`fit_joint_map`).
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

import numpy as np
from scipy.special import logsumexp

from mimic.errors import SolverError
from mimic.policies.pilqr import algorithm, lqr, safeguard
from mimic.policies.pilqr.dynamics import GMMPrior, transition_tuples
from mimic.policies.pilqr.lqr import LinearGaussianController, LinearGaussianDynamics


def forward_pass(pol: LinearGaussianController, dyn: LinearGaussianDynamics) -> tuple[np.ndarray, np.ndarray]:
    """State-action marginals ``p(xu_t) = N(mu_t, sigma_t)``: mu (T, dXU), sigma (T, dXU, dXU)."""
    T, dX, dU = pol.T, pol.dX, pol.dU
    mu = np.zeros((T, dX + dU))
    sigma = np.zeros((T, dX + dU, dX + dU))
    mx, Sxx = np.asarray(dyn.x0mu, float), np.asarray(dyn.x0sigma, float)
    for t in range(T):
        K = pol.K[t]
        mu[t] = np.concatenate([mx, K @ mx + pol.k[t]])
        sigma[t] = np.block([[Sxx, Sxx @ K.T], [K @ Sxx, K @ Sxx @ K.T + pol.Sigma[t]]])
        if t < T - 1:
            mx = dyn.Fm[t] @ mu[t] + dyn.fv[t]
            Sxx = dyn.Fm[t] @ sigma[t] @ dyn.Fm[t].T + dyn.dyn_covar[t]
            Sxx = 0.5 * (Sxx + Sxx.T)
    return mu, sigma


def kl_per_step(
    new: LinearGaussianController, old: LinearGaussianController, mu: np.ndarray, sigma: np.ndarray
) -> np.ndarray:
    """``E_{x_t ~ p_new}[KL(p_new(u_t|x_t) || p_old(u_t|x_t))]`` per step, (T,), one step at a time."""
    dX, dU = new.dX, new.dU
    out = np.zeros(new.T)
    for t in range(new.T):
        P_old = np.linalg.inv(old.Sigma[t])
        dK, dk = new.K[t] - old.K[t], new.k[t] - old.k[t]
        m, S = mu[t, :dX], sigma[t, :dX, :dX]
        d = dK @ m + dk
        _, ld_old = np.linalg.slogdet(old.Sigma[t])
        _, ld_new = np.linalg.slogdet(new.Sigma[t])
        out[t] = 0.5 * (
            np.trace(P_old @ new.Sigma[t])
            - dU
            + ld_old
            - ld_new
            + d @ P_old @ d
            + np.trace(dK.T @ P_old @ dK @ S)
        )
    return np.maximum(out, 0.0)


def step_moments(prior: GMMPrior, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(μ0, Φ0)`` of one step's tuples ``pts`` (n, D) under the fitted mixture of ``prior``."""
    if prior.gmm is None:
        raise SolverError("step_moments called before GMMPrior.update(): no mixture is fitted yet")
    logr = prior.gmm._estimate_weighted_log_prob(pts)
    logr = logr - logsumexp(logr, axis=1, keepdims=True)
    w = np.exp(logsumexp(logr, axis=0) - np.log(len(pts)))
    w = w / w.sum()
    mu = w @ prior.gmm.means_
    d = prior.gmm.means_ - mu
    Phi = np.einsum("k,kij->ij", w, prior.gmm.covariances_) + np.einsum("k,ki,kj->ij", w, d, d)
    return mu, Phi


def fit_joint_map(
    pts: np.ndarray,
    mu0: np.ndarray,
    Phi0: np.ndarray,
    strength: float,
    dX: int,
    dU: int,
    sig_reg: float = 1e-6,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """NIW-MAP joint fit of one step's ``pts`` (N, 2dX+dU) → ``(Fm (dX, dXU), fv (dX,), dyn_covar (dX, dX))``."""
    N = len(pts)
    mu_hat = pts.mean(axis=0)
    diff = pts - mu_hat
    S = diff.T @ diff / N
    m = n0 = strength
    dmu = mu_hat - mu0
    Sigma = (strength * Phi0 + N * S + (N * m / (N + m)) * np.outer(dmu, dmu)) / (N + n0)
    Sigma = 0.5 * (Sigma + Sigma.T)
    dXU = dX + dU
    Sigma[:dXU, :dXU] += sig_reg * np.eye(dXU)
    Fm = np.linalg.solve(Sigma[:dXU, :dXU], Sigma[:dXU, dXU:]).T
    fv = mu_hat[dXU:] - Fm @ mu_hat[:dXU]
    dyn_covar = Sigma[dXU:, dXU:] - Fm @ Sigma[:dXU, :dXU] @ Fm.T
    return Fm, fv, 0.5 * (dyn_covar + dyn_covar.T)


def fit_dynamics(X: np.ndarray, U: np.ndarray, prior: GMMPrior | None = None) -> LinearGaussianDynamics:
    """:func:`mimic.policies.pilqr.dynamics.fit_dynamics`, one time step per Python iteration."""
    _N, T, dX = X.shape
    dU = U.shape[2]
    if T < 2:
        raise SolverError(f"fit_dynamics: need a horizon of at least 2 steps, got T={T}")
    if prior is not None:
        prior.update(X, U)
    tuples = transition_tuples(X, U)
    Fm, fv, dyn_covar = np.zeros((T, dX, dX + dU)), np.zeros((T, dX)), np.zeros((T, dX, dX))
    for t in range(T - 1):
        pts = tuples[:, t]
        if prior is None:
            mu0, Phi0, strength = pts.mean(axis=0), np.zeros((pts.shape[1],) * 2), 0.0
        else:
            (mu0, Phi0), strength = step_moments(prior, pts), prior.strength
        Fm[t], fv[t], dyn_covar[t] = fit_joint_map(pts, mu0, Phi0, strength, dX, dU)
    Fm[-1], fv[-1], dyn_covar[-1] = Fm[-2], fv[-2], dyn_covar[-2]
    x0 = X[:, 0]
    x0sigma = np.cov(x0.T, bias=True).reshape(dX, dX) + 1e-8 * np.eye(dX)
    return LinearGaussianDynamics(Fm, fv, dyn_covar, x0.mean(axis=0), x0sigma)


def project(
    lqr_pol: LinearGaussianController,
    pi2: LinearGaussianController,
    old: LinearGaussianController,
    dyn: LinearGaussianDynamics,
    eps: np.ndarray,
    per_step: bool,
    iters: int = 20,
) -> safeguard.Projection:
    """:func:`mimic.policies.pilqr.safeguard.project` with one forward pass per bisection step."""

    def kl_to(new: LinearGaussianController) -> np.ndarray:
        return kl_per_step(new, old, *forward_pass(new, dyn))

    def excess(kl: np.ndarray) -> float:
        return float(np.max(kl / eps)) if per_step else float(kl.sum() / eps.sum())

    kl = kl_to(pi2)
    limit = max(safeguard.KL_TOLERANCE, excess(kl_to(lqr_pol)))
    if excess(kl) <= limit:
        return safeguard.Projection(pi2, kl, 1.0)
    lo, hi = 0.0, 1.0
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        if excess(kl_to(safeguard.mix(lqr_pol, pi2, mid))) <= limit:
            lo = mid
        else:
            hi = mid
    out = safeguard.mix(lqr_pol, pi2, lo)
    return safeguard.Projection(out, kl_to(out), lo)


_SWAPS = {
    lqr: {"forward_pass": forward_pass, "kl_per_step": kl_per_step},
    safeguard: {"forward_pass": forward_pass, "kl_per_step": kl_per_step},
    algorithm: {"forward_pass": forward_pass, "kl_per_step": kl_per_step, "fit_dynamics": fit_dynamics,
                "project": project},
}  # fmt: skip


@contextlib.contextmanager
def reference_update() -> Iterator[None]:
    """Within the block, :class:`~mimic.policies.pilqr.algorithm.Pilqr` updates with the loops above
    (the names its modules call are rebound, and restored on exit)."""
    saved = {mod: {name: getattr(mod, name) for name in names} for mod, names in _SWAPS.items()}
    try:
        for mod, names in _SWAPS.items():
            for name, fn in names.items():
                setattr(mod, name, fn)
        yield
    finally:
        for mod, names in saved.items():
            for name, fn in names.items():
                setattr(mod, name, fn)
