"""A linear system ``x_{t+1} = A x_t + B u_t + c + w_t`` with a known finite-horizon optimum.

It serves three purposes: the linear-quadratic correctness problem of PILQR (its optimal cost is the
backward-Riccati value :func:`riccati_optimal_cost`), the plain-numpy reference sampler
(:meth:`LinearSystem.rollouts`), and the system inside the torchrl test env
(:class:`mimic.policies.pilqr.envs.LinearEnv`) so that the collector path is tested on its own.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mimic.policies.pilqr.algorithm import Samples
from mimic.policies.pilqr.lqr import LinearGaussianController, LinearGaussianDynamics, forward_pass


@dataclass(frozen=True)
class LinearSystem:
    """A (dX, dX), B (dX, dU), c (dX,); ``x_0 ~ N(x0, x0_std² I)``; ``w_t ~ N(0, noise_std² I)``."""

    A: np.ndarray
    B: np.ndarray
    c: np.ndarray
    x0: np.ndarray
    x0_std: float = 0.0
    noise_std: float = 0.0

    @property
    def dX(self) -> int:
        return int(self.A.shape[0])

    @property
    def dU(self) -> int:
        return int(self.B.shape[1])

    def step(self, x: np.ndarray, u: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        w = self.noise_std * rng.standard_normal(self.dX) if self.noise_std > 0 else 0.0
        return self.A @ x + self.B @ u + self.c + w

    def reset(self, rng: np.random.Generator) -> np.ndarray:
        return self.x0 + (self.x0_std * rng.standard_normal(self.dX) if self.x0_std > 0 else 0.0)

    def rollouts(self, pol: LinearGaussianController, n: int, rng: np.random.Generator) -> Samples:
        """``n`` rollouts of ``pol`` (noise drawn from ``rng``), as :class:`Samples`."""
        T = pol.T
        X, U = np.zeros((n, T, self.dX)), np.zeros((n, T, self.dU))
        xi = rng.standard_normal((n, T, self.dU))
        for i in range(n):
            x = self.reset(rng)
            for t in range(T):
                X[i, t] = x
                U[i, t] = pol.act(t, x, xi[i, t])
                x = self.step(x, U[i, t], rng)
        return Samples(X, U, xi)

    def mean_cost(self, pol: LinearGaussianController, Q: np.ndarray, R: np.ndarray) -> float:
        """Noise-free cost ``Σ_t xᵀQx + uᵀRu`` of the mean controller ``u = K x + k`` from ``x0``."""
        x, J = self.x0.astype(float), 0.0
        for t in range(pol.T):
            u = pol.K[t] @ x + pol.k[t]
            J += float(x @ Q @ x + u @ R @ u)
            x = self.A @ x + self.B @ u + self.c
        return J


def riccati_optimal_cost(sys: LinearSystem, Q: np.ndarray, R: np.ndarray, T: int) -> float:
    """Optimal noise-free cost of ``Σ_{t<T} xᵀQx + uᵀRu`` from ``x0`` (backward Riccati, affine c).

    ``V_t(x) = xᵀP_t x + 2 p_tᵀ x + r_t`` with ``V_T = 0``; requires ``c`` handled through the
    affine terms ``p_t, r_t``.
    """
    A, B, c = sys.A, sys.B, sys.c
    P, p, r = np.zeros_like(A), np.zeros(sys.dX), 0.0
    for _ in range(T):
        H = R + B.T @ P @ B
        G = B.T @ P @ A
        g = B.T @ (P @ c + p)
        Kt, kt = -np.linalg.solve(H, G), -np.linalg.solve(H, g)
        Acl, ccl = A + B @ Kt, B @ kt + c
        r = r + float(kt @ R @ kt + ccl @ P @ ccl + 2 * p @ ccl)
        p = Kt.T @ R @ kt + Acl.T @ (P @ ccl + p)
        P = Q + Kt.T @ R @ Kt + Acl.T @ P @ Acl
    x0 = sys.x0
    return float(x0 @ P @ x0 + 2 * p @ x0 + r)


def riccati_controller(sys: LinearSystem, Q: np.ndarray, R: np.ndarray, T: int) -> LinearGaussianController:
    """The optimal affine feedback ``u_t = K*_t x_t + k*_t`` of ``E[Σ_{t<T} xᵀQx + uᵀRu]`` (Σ = 0).

    With additive Gaussian noise the optimal gains are the noise-free ones (certainty equivalence), so
    this controller minimises the expected cost for every ``x0_std`` and ``noise_std``.
    """
    A, B, c = sys.A, sys.B, sys.c
    P, p = np.zeros_like(A), np.zeros(sys.dX)
    K, k = np.zeros((T, sys.dU, sys.dX)), np.zeros((T, sys.dU))
    for t in range(T - 1, -1, -1):
        H = R + B.T @ P @ B
        K[t] = -np.linalg.solve(H, B.T @ P @ A)
        k[t] = -np.linalg.solve(H, B.T @ (P @ c + p))
        Acl, ccl = A + B @ K[t], B @ k[t] + c
        p = K[t].T @ R @ k[t] + Acl.T @ (P @ ccl + p)
        P = Q + K[t].T @ R @ K[t] + Acl.T @ P @ Acl
    return LinearGaussianController(K, k, np.zeros((T, sys.dU, sys.dU)))


def true_dynamics(sys: LinearSystem, T: int) -> LinearGaussianDynamics:
    """The system as :class:`LinearGaussianDynamics` (exact, for marginals and KL under the truth)."""
    Fm = np.tile(np.hstack([sys.A, sys.B]), (T, 1, 1))
    cov = np.tile(sys.noise_std**2 * np.eye(sys.dX), (T, 1, 1))
    return LinearGaussianDynamics(
        Fm, np.tile(sys.c, (T, 1)), cov, sys.x0.astype(float), sys.x0_std**2 * np.eye(sys.dX)
    )


def expected_mean_cost(
    sys: LinearSystem, pol: LinearGaussianController, Q: np.ndarray, R: np.ndarray
) -> float:
    """Exact ``E[Σ_t xᵀQx + uᵀRu]`` of the mean controller ``u = K x + k`` under the true noisy system."""
    mean = LinearGaussianController(pol.K, pol.k, np.zeros_like(pol.Sigma))
    mu, sigma = forward_pass(mean, true_dynamics(sys, pol.T))
    C = np.block([[Q, np.zeros((sys.dX, sys.dU))], [np.zeros((sys.dU, sys.dX)), R]])
    return float(np.einsum("ti,ij,tj->", mu, C, mu) + np.einsum("ij,tji->", C, sigma))


def random_lq_problem(
    seed: int, dX: int = 4, dU: int = 2, noise_std: float = 0.02, x0_std: float = 0.01, b_scale: float = 0.5
) -> tuple[LinearSystem, np.ndarray, np.ndarray]:
    """A random controllable LQ problem: (system, Q, R), made from ``seed``.

    ``A = I + 0.1·G`` with ``G`` standard normal, rescaled to a spectral radius in [0.95, 1.05]
    (from mildly stable to mildly unstable), ``B`` with entries ~N(0, b_scale²), ``c`` ~N(0, 0.01²),
    ``x0`` on the unit sphere, process noise ``noise_std`` (2 % of the unit state scale);
    ``Q = diag(U[0.5, 2])``, ``R = diag(U[0.01, 0.1])``. ``b_scale = 0.5``: an action moves the state
    by about as much as one step of the free dynamics does, as joint targets move a position-
    controlled arm's joints (the mop task's actions).
    """
    rng = np.random.default_rng(seed)
    A = np.eye(dX) + 0.1 * rng.standard_normal((dX, dX))
    A *= rng.uniform(0.95, 1.05) / max(abs(np.linalg.eigvals(A)))
    B = b_scale * rng.standard_normal((dX, dU))
    c = 0.01 * rng.standard_normal(dX)
    x0 = rng.standard_normal(dX)
    sys = LinearSystem(A, B, c, x0 / np.linalg.norm(x0), x0_std, noise_std)
    return sys, np.diag(rng.uniform(0.5, 2.0, dX)), np.diag(rng.uniform(0.01, 0.1, dU))
