"""Cost parameters that keep every soft-Riccati step well posed.

``M = L Lᵀ + ε I₁₃`` and ``M_f = L_f L_fᵀ + ε_f I₁₀`` with lower-triangular ``L`` (13×13) and
``L_f`` (10×10): M is positive definite and M_f positive semi-definite for every parameter value,
so ``H_aa = M_aa + Bᵀ P_ss B ⪰ ε I`` at every step (see :mod:`mimic.policies.goal_ioc.lqr`). The
optimiser works on ``θ = [tril(L); tril(L_f)]`` (91 + 55 = 146 numbers). A gradient ``G = ∂J/∂M``
(symmetric) maps to ``∂J/∂L = 2 G L`` (lower triangle), and likewise for ``M_f``.

``running_cost = "goal-free"`` zeroes the position rows of ``L`` (and leaves ε off the position
diagonal), so that the running cost ``x̃ᵀ M x̃`` prices only the action, velocity, acceleration and
constant, never the hand's position relative to the goal: the goal enters through the final cost
alone. The prefix likelihood then telescopes to
``log P(s_{0:t} | g) = −C(s_{0:t}) − V_{τ(t)}(z_t; g) + V_{τ(0)}(z_0; g)`` with ``C`` the same for
every goal, the maximum-entropy goal posterior of Dragan & Srinivasa (2013): the evidence for a
goal is how the *current* state (position, velocity, acceleration) fits it against how the start
did, and a sub-movement toward another ball earlier in the reach leaves no trace once the hand has
turned away from it. Its final cost prices where the hand ends relative to the goal and its
velocity there (arrive and stop), not the acceleration state: the last frame's acceleration is
the second difference of noisy tracked positions (several m/s² of noise), and a final cost on it
made the goal objective stiff (measured: at the iteration cap the gradient was almost entirely in
``L_f``'s acceleration rows). ``"goal-relative"``: every entry of ``M`` and ``M_f`` is free (the
goal-dependent running cost ``(p − g)ᵀ Q (p − g)`` sums evidence over the whole path).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from mimic.policies.goal_ioc.lqr import ACC, N_A, N_S, N_X, POS, VEL

TRIL_M = np.tril_indices(N_X)
TRIL_F = np.tril_indices(N_S)
N_THETA = len(TRIL_M[0]) + len(TRIL_F[0])
RunningCost = Literal["goal-relative", "goal-free"]
RUNNING_COSTS = ("goal-relative", "goal-free")
X_POS = np.arange(N_A + POS.start, N_A + POS.stop)  # the position rows of x̃ = [a; s − s_g]


def free_mask(running_cost: str) -> np.ndarray:
    """``(13,)`` bool: the rows of ``L`` (and of ``M``) the running cost may use."""
    if running_cost not in RUNNING_COSTS:
        raise ValueError(f"running_cost must be one of {RUNNING_COSTS}, got {running_cost!r}")
    keep = np.ones(N_X, bool)
    if running_cost == "goal-free":
        keep[X_POS] = False
    return keep


def final_mask(running_cost: str) -> np.ndarray:
    """``(10,)`` bool: the rows of ``L_f`` (and of ``M_f``) the final cost may use ("goal-free":
    not the acceleration, module docstring)."""
    keep = np.ones(N_S, bool)
    if running_cost == "goal-free":
        keep[ACC] = False
    return keep


@dataclass(frozen=True)
class CostParams:
    """``θ`` and the ε floors; ``M``/``M_f`` are derived."""

    theta: np.ndarray  # (146,) tril(L) then tril(L_f)
    eps: float = 1e-6  # ε of M = LLᵀ + εI (keeps H_aa PD)
    eps_f: float = 0.0  # ε_f of M_f = L_f L_fᵀ + ε_f I
    running_cost: RunningCost = "goal-relative"  # "goal-free": M has no position rows (module docstring)

    def factors(self) -> tuple[np.ndarray, np.ndarray]:
        n = len(TRIL_M[0])
        L, L_f = np.zeros((N_X, N_X)), np.zeros((N_S, N_S))
        L[TRIL_M] = self.theta[:n]
        L_f[TRIL_F] = self.theta[n:]
        L[~free_mask(self.running_cost)] = 0.0
        L_f[~final_mask(self.running_cost)] = 0.0
        return L, L_f

    def matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """``(M (13, 13), M_f (10, 10))``."""
        L, L_f = self.factors()
        eps = self.eps * np.diag(free_mask(self.running_cost).astype(float))
        return L @ L.T + eps, L_f @ L_f.T + self.eps_f * np.eye(N_S)

    def chain(self, G: np.ndarray, G_f: np.ndarray) -> np.ndarray:
        """``∂J/∂θ`` from ``∂J/∂M`` and ``∂J/∂M_f`` (any square matrices; symmetrised)."""
        L, L_f = self.factors()
        dL = (G + G.T) @ L
        dL[~free_mask(self.running_cost)] = 0.0
        dL_f = (G_f + G_f.T) @ L_f
        dL_f[~final_mask(self.running_cost)] = 0.0
        return np.concatenate([dL[TRIL_M], dL_f[TRIL_F]])

    def with_theta(self, theta: np.ndarray) -> CostParams:
        """The same ε floors and running-cost form with another ``θ``."""
        return CostParams(theta, self.eps, self.eps_f, self.running_cost)


def smooth_abs(m: np.ndarray, delta: float) -> tuple[float, np.ndarray]:
    """The L1 term's ``(Σ √(m² + δ²) − δ, its gradient)``; with ``δ = 0`` ``(Σ |m|, sign(m))``.

    Within δ of ``Σ|m|`` and twice differentiable, so that a quasi-Newton curvature model holds
    where an entry crosses 0 (the kink of ``|m|`` breaks BFGS's line search; measured).
    """
    if delta == 0:
        return float(np.abs(m).sum()), np.sign(m)
    r = np.sqrt(m * m + delta * delta)
    return float((r - delta).sum()), m / r


def theta_from_factors(L: np.ndarray, L_f: np.ndarray) -> np.ndarray:
    return np.concatenate([np.tril(L)[TRIL_M], np.tril(L_f)[TRIL_F]])


def initial_params(
    dt: float, action_std: float = 0.05, goal_std: float = 0.05, eps: float = 1e-6,
    running_cost: RunningCost = "goal-relative",
) -> CostParams:  # fmt: skip
    """A neutral start: penalise the change of velocity and the final error.

    Running cost ``‖a − v‖² / (2 σ_a²)`` (the commanded velocity should change smoothly; σ_a in
    m/s), plus a small acceleration term, and final cost ``‖p_T − g‖² / (2 σ_g²) + ‖v_T‖²`` (reach
    the goal and stop). ``L`` is a Cholesky-like factor of these PSD matrices.
    """
    M = np.zeros((N_X, N_X))
    w = 1.0 / (2 * action_std**2)
    a_idx, v_idx = np.arange(N_A), N_A + np.arange(3, 6)
    M[a_idx, a_idx] += w
    M[v_idx, v_idx] += w
    M[a_idx, v_idx] -= w
    M[v_idx, a_idx] -= w
    M[N_A + np.arange(6, 9), N_A + np.arange(6, 9)] += 1e-3 * dt**2 * w
    M_f = np.zeros((N_S, N_S))
    M_f[POS, POS] = np.eye(3) / (2 * goal_std**2)
    M_f[VEL, VEL] = np.eye(3) * 1.0
    M_f[ACC, ACC] = np.eye(3) * 1e-4
    jitter = 1e-4 * w
    L = np.linalg.cholesky(M + jitter * np.eye(N_X))
    L_f = np.linalg.cholesky(M_f + 1e-6 * np.eye(N_S))
    L[~free_mask(running_cost)] = 0.0  # the neutral M has no position terms but the jitter
    L_f[~final_mask(running_cost)] = 0.0
    return CostParams(theta_from_factors(L, L_f), eps=eps, running_cost=running_cost)
