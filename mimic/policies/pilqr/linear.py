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
from mimic.policies.pilqr.lqr import LinearGaussianController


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
