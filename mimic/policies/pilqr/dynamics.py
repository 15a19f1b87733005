"""Time-varying linear-Gaussian dynamics fitted from samples with a GMM prior.

Per time step ``t`` the joint ``p(x_t, u_t, x_{t+1}) = N(μ, Σ)`` is a normal-inverse-Wishart MAP
estimate (Levine et al. 2016, "End-to-end training of deep visuomotor policies", App. A.3):

    Σ = (Φ + N·S + (N·m / (N + m))·(μ̂ − μ0)(μ̂ − μ0)ᵀ) / (N + n0),   μ = μ̂,

with the sample mean μ̂ and covariance S of the ``N`` tuples at step ``t``. The prior ``(μ0, Φ/n0)``
comes from a Gaussian mixture fitted to the tuples of *all* steps of recent iterations: the mixture
components, weighted by the mean responsibility of step ``t``'s tuples, give μ0 and the total
covariance ``Φ0``; ``Φ = strength·Φ0``, ``m = n0 = strength``. Conditioning the joint Gaussian gives
``Fm_t = Σ_{x'xu} Σ_{xu xu}⁻¹``, ``fv_t = μ_{x'} − Fm_t μ_{xu}``,
``dyn_covar_t = Σ_{x'x'} − Fm_t Σ_{xu xu} Fm_tᵀ``.
"""

from __future__ import annotations

import contextlib

import numpy as np
from scipy.special import logsumexp
from sklearn.mixture import GaussianMixture
from threadpoolctl import ThreadpoolController

from mimic.errors import SolverError
from mimic.policies.pilqr.lqr import LinearGaussianDynamics

_BLAS: list[ThreadpoolController] = []  # made at first use, when numpy's, scipy's and sklearn's are loaded


def one_blas_thread() -> contextlib.AbstractContextManager[object]:
    """A block in which BLAS/OpenMP run on one thread: the update's matrices are small, and a threaded
    BLAS only adds contention (one controller reused: ``threadpool_limits`` scans the libraries,
    ~4 ms, at every call)."""
    if not _BLAS:
        _BLAS.append(ThreadpoolController())
    return _BLAS[0].limit(limits=1)


def transition_tuples(X: np.ndarray, U: np.ndarray) -> np.ndarray:
    """``[x_t, u_t, x_{t+1}]`` for every sample and step: (N, T-1, 2·dX + dU) from X (N, T, dX), U (N, T, dU)."""
    return np.concatenate([X[:, :-1], U[:, :-1], X[:, 1:]], axis=2)


class GMMPrior:
    """A Gaussian mixture over ``(x, u, x')`` tuples of the most recent ``max_samples`` trajectories."""

    def __init__(
        self, n_clusters: int = 8, max_samples: int = 20, strength: float = 1.0, seed: int = 0
    ) -> None:
        self.n_clusters, self.max_samples, self.strength, self.seed = n_clusters, max_samples, strength, seed
        self._X: np.ndarray | None = None
        self._U: np.ndarray | None = None
        self.gmm: GaussianMixture | None = None

    def update(self, X: np.ndarray, U: np.ndarray) -> None:
        """Add trajectories X (N, T, dX), U (N, T, dU) and refit the mixture."""
        self._X = X if self._X is None else np.concatenate([self._X, X])[-self.max_samples :]
        self._U = U if self._U is None else np.concatenate([self._U, U])[-self.max_samples :]
        pts = transition_tuples(self._X, self._U).reshape(-1, 2 * X.shape[2] + U.shape[2])
        k = max(1, min(self.n_clusters, len(pts) // 20))
        if self.gmm is None or self.gmm.n_components != k:  # else EM starts from the last fit (warm start)
            self.gmm = GaussianMixture(
                k,
                covariance_type="full",
                reg_covar=1e-6,
                random_state=self.seed,
                max_iter=100,
                warm_start=True,
            )
        with one_blas_thread():  # tiny matrices: threaded BLAS only adds contention
            self.gmm.fit(pts)

    def moments(self, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(μ0, Φ0)``: the mixture's mean and total covariance under the mean responsibility of ``pts``
        (n, D); for ``pts`` (n, T, D) one pair per step, (T, D) and (T, D, D), from one mixture evaluation."""
        if self.gmm is None:
            raise SolverError("GMMPrior.moments called before update(): no mixture is fitted yet")
        steps = pts.ndim == 3
        grid = pts if steps else pts[:, None]
        n, T, D = grid.shape
        logr = self.gmm._estimate_weighted_log_prob(grid.reshape(n * T, D))  # log π_k N(pts | μ_k, Σ_k)
        logr = logr - logsumexp(logr, axis=1, keepdims=True)
        w = np.exp(logsumexp(logr.reshape(n, T, -1), axis=0) - np.log(n))  # mean responsibility, (T, K)
        w = w / w.sum(axis=1, keepdims=True)
        mu = w @ self.gmm.means_
        d = self.gmm.means_[None] - mu[:, None]  # (T, K, D)
        K = len(self.gmm.means_)
        Phi = (w @ self.gmm.covariances_.reshape(K, D * D)).reshape(T, D, D)
        Phi += np.swapaxes(w[:, :, None] * d, 1, 2) @ d
        return (mu, Phi) if steps else (mu[0], Phi[0])


def fit_joint_map(
    pts: np.ndarray,
    mu0: np.ndarray,
    Phi0: np.ndarray,
    strength: float,
    dX: int,
    dU: int,
    sig_reg: float = 1e-6,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """NIW-MAP joint fit of ``pts`` (N, T, 2dX+dU) per step t with its prior ``mu0`` (T, D), ``Phi0``
    (T, D, D), conditioned to ``(Fm (T, dX, dXU), fv (T, dX), dyn_covar (T, dX, dX))``."""
    N = len(pts)
    mu_hat = pts.mean(axis=0)  # (T, D)
    diff = np.swapaxes(pts - mu_hat, 0, 1)  # (T, N, D)
    S = np.swapaxes(diff, 1, 2) @ diff / N
    m = n0 = strength
    dmu = mu_hat - mu0
    Sigma = (strength * Phi0 + N * S + (N * m / (N + m)) * np.einsum("ti,tj->tij", dmu, dmu)) / (N + n0)
    Sigma = 0.5 * (Sigma + np.swapaxes(Sigma, 1, 2))
    dXU = dX + dU
    Sigma[:, :dXU, :dXU] += sig_reg * np.eye(dXU)
    Sxx, Sxy = Sigma[:, :dXU, :dXU], Sigma[:, :dXU, dXU:]
    Fm = np.swapaxes(np.linalg.solve(Sxx, Sxy), 1, 2)
    fv = mu_hat[:, dXU:] - np.einsum("tij,tj->ti", Fm, mu_hat[:, :dXU])
    dyn_covar = Sigma[:, dXU:, dXU:] - Fm @ Sxx @ np.swapaxes(Fm, 1, 2)
    return Fm, fv, 0.5 * (dyn_covar + np.swapaxes(dyn_covar, 1, 2))


def fit_dynamics(X: np.ndarray, U: np.ndarray, prior: GMMPrior | None = None) -> LinearGaussianDynamics:
    """Fit ``p(x_{t+1} | x_t, u_t)`` per step from X (N, T, dX), U (N, T, dU); update ``prior`` first.

    Without a prior (``prior=None``) each step is a plain maximum-likelihood Gaussian fit, which needs
    ``N > dX + dU`` samples. ``Fm`` and ``fv`` of the last step (no successor) repeat step T-2's.
    """
    _N, T, dX = X.shape
    dU = U.shape[2]
    if T < 2:
        raise SolverError(f"fit_dynamics: need a horizon of at least 2 steps, got T={T}")
    if prior is not None:
        prior.update(X, U)
    tuples = transition_tuples(X, U)  # (N, T-1, D)
    if prior is None:
        mu0, Phi0, strength = tuples.mean(axis=0), np.zeros((T - 1,) + (tuples.shape[2],) * 2), 0.0
    else:
        (mu0, Phi0), strength = prior.moments(tuples), prior.strength
    Fm, fv, dyn_covar = np.zeros((T, dX, dX + dU)), np.zeros((T, dX)), np.zeros((T, dX, dX))
    Fm[:-1], fv[:-1], dyn_covar[:-1] = fit_joint_map(tuples, mu0, Phi0, strength, dX, dU)
    Fm[-1], fv[-1], dyn_covar[-1] = Fm[-2], fv[-2], dyn_covar[-2]
    x0 = X[:, 0]
    x0sigma = np.cov(x0.T, bias=True).reshape(dX, dX) + 1e-8 * np.eye(dX)
    return LinearGaussianDynamics(Fm, fv, dyn_covar, x0.mean(axis=0), x0sigma)
