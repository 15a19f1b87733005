"""The online goal objective as one batched torch pass: value, autograd gradient and Hessian.

The same ``J`` as :func:`mimic.policies.goal_ioc.objective.evaluate` with the online protocol
(its analytic gradient, Theorem 3.3.2 per length hypothesis, is the reference it is tested
against), written so that one iteration is a handful of tensor operations instead of a Python
loop over trajectories, prefixes and hypotheses:

* the soft Riccati recursion runs only over the steps some hypothesis uses
  (``τ ≥ min_h τ_h(0)``), and each step yields the whitened residual map
  ``R_τ = [L_τᵀ, 2 L_τ⁻¹ H_az]`` (3, 16) of ``log π_τ(a | z) = −½ ‖R_τ y‖² + n_τ`` with
  ``y = [a; s; g]``, ``L_τ L_τᵀ = 2 H_aa`` and ``n_τ = Σ log diag L_τ − (n_a/2) log 2π``
  (because ``Σ_τ⁻¹ = 2 H_aa`` and ``a − K_τ z = (L_τᵀ)⁻¹ R_τ y``);
* every trajectory starts its prefix at the same offsets ``τ_h(0)`` (they depend on the length
  hypotheses only), so the step of hypothesis ``h`` at action ``t`` is shared by all trajectories
  (``τ = min(τ_h(0) + t, T − 1)``: a prefix that outlasts every hypothesis holds on the last step);
* ``‖R_x x + R_g g‖² = ‖R_x x‖² + 2 (R_gᵀ R_x x)·g + gᵀ R_gᵀ R_g g``: each part is summed over the
  prefix's actions (a masked sum over time) before it meets the goals, so no tensor has both a
  time and a goal axis.

Padding: trajectories are padded to the longest prefix needed, goal layouts to the largest one;
padded entries are masked. Everything is float64.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from mimic.errors import SolverError
from mimic.policies.goal_ioc.autodiff import matrices_t, smooth_abs_t
from mimic.policies.goal_ioc.horizon import HorizonPrior
from mimic.policies.goal_ioc.lqr import (
    N_A,
    N_G,
    N_X,
    N_Z,
    POS,
    VEL,
    augmented_dynamics,
    goal_offset,
    log_distance_prior,
    relative_map,
)
from mimic.policies.goal_ioc.objective import TrajectorySet
from mimic.policies.goal_ioc.params import CostParams, RunningCost, smooth_abs

DT = torch.float64
NEG = -1e300  # log of a masked entry: exp(NEG − max) is exactly 0 and its gradient too


@dataclass(frozen=True)
class GoalBatch:
    """Everything of the online goal objective that does not depend on θ (padded tensors)."""

    X: torch.Tensor  # (N, T, 13) observed [a_t; s_t] for the actions t < T of the longest prefix
    goals: torch.Tensor  # (N, G, 3) candidate goals (padded with zeros)
    gg: torch.Tensor  # (N, G, 9) g gᵀ flattened, for the quadratic goal term
    upto: torch.Tensor  # (N, K, T) 1 where action t lies inside prefix k (t < end_k)
    log_dist: torch.Tensor  # (N, K, G) distance prior log P(g | s_t) at each prefix end (eq. 3.17)
    log_len: torch.Tensor  # (N, H, K) log P(T_h | T ≥ t+1) at each prefix end (NEG: dropped)
    goal_ok: torch.Tensor  # (N, G) bool: a real goal, not padding
    weight: torch.Tensor  # (N, K) 1/(number of samples) for a real prefix end, 0 for padding
    g_true: torch.Tensor  # (N,) index of the true goal
    tau: torch.Tensor  # (H, T) policy step of hypothesis h at action t, relative to tau0
    tau0: int  # first policy step any hypothesis uses
    horizon: int  # T_max of the recursion

    @classmethod
    def build(cls, data: TrajectorySet, ends: list[list[int]], prior: HorizonPrior, beta: float) -> GoalBatch:
        """Pad ``data`` and its prefix ends (Algorithm 1's draw) for the online protocol."""
        horizon = max(data.max_len, prior.max_len) - 1
        offsets = prior.offsets(horizon)
        N, K = len(data), max(len(e) for e in ends)
        G = max(len(g) for g in data.goals)
        T = max(max(e) for e in ends)  # actions needed by the longest prefix
        X = np.zeros((N, T, N_X))
        goals = np.zeros((N, G, N_G))
        upto = np.zeros((N, K, T))
        log_dist = np.full((N, K, G), NEG)
        log_len = np.full((N, len(offsets), K), NEG)
        weight = np.zeros((N, K))
        ok = np.zeros((N, G), bool)
        n_samples = sum(len(e) for e in ends)
        for i, (s, g, e) in enumerate(zip(data.states, data.goals, ends, strict=True)):
            n = max(e)
            X[i, :n] = np.concatenate([s[1 : n + 1, VEL], s[:n]], axis=1)
            goals[i, : len(g)], ok[i, : len(g)] = g, True
            lp = log_distance_prior(s[e][:, POS], g, beta)
            lw = prior.log_weights(n + 1)[e]  # (k, H)
            for k, t in enumerate(e):
                upto[i, k, :t] = 1.0
                log_dist[i, k, : len(g)] = lp[k]
                log_len[i, :, k] = np.where(np.isfinite(lw[k]), lw[k], NEG)
                weight[i, k] = 1.0 / n_samples
        tau = np.minimum(offsets[:, None] + np.arange(T)[None], horizon - 1)
        tau0 = int(offsets.min())
        gg = goals[:, :, :, None] * goals[:, :, None, :]
        f = lambda a: torch.as_tensor(a, dtype=DT)  # noqa: E731 (a local shorthand)
        return cls(f(X), f(goals), f(gg.reshape(N, G, 9)), f(upto), f(log_dist), f(log_len),
                   torch.as_tensor(ok), f(weight), torch.as_tensor(data.goal_index, dtype=torch.long),
                   torch.as_tensor(tau - tau0, dtype=torch.long), tau0, horizon)  # fmt: skip


def residual_maps(
    M: torch.Tensor, M_f: torch.Tensor, dt: float, horizon: int, tau0: int
) -> tuple[torch.Tensor, torch.Tensor]:
    """``(R (horizon − tau0, 3, 16), n (horizon − tau0,))`` for the steps τ = tau0 … horizon − 1.

    Soft Riccati recursion of :mod:`mimic.policies.goal_ioc.lqr` (``H = M̃ + Wᵀ P W``,
    ``P ← H_zz − H_zaH_aa⁻¹H_az``), written with ``Y = L⁻¹ H_az``: ``P = H_zz − 2 YᵀY``.
    """
    W = torch.as_tensor(augmented_dynamics(dt), dtype=DT)
    D = torch.as_tensor(goal_offset(), dtype=DT)
    C = torch.zeros(N_X, N_A + N_Z, dtype=DT)  # x̃ = [a; s − s_g] = C y
    C[:, :N_X] = torch.eye(N_X, dtype=DT)
    C[N_A : N_A + 3, N_X:] = -torch.eye(N_G, dtype=DT)
    M_y = C.T @ M @ C
    P = D.T @ M_f @ D
    Rs, ns = [], []
    for _ in range(horizon - 1, tau0 - 1, -1):
        H = M_y + W.T @ P @ W
        L = torch.linalg.cholesky(2.0 * H[:N_A, :N_A])
        Y = torch.linalg.solve_triangular(L, H[:N_A, N_A:], upper=False)
        P = H[N_A:, N_A:] - 2.0 * Y.T @ Y
        P = 0.5 * (P + P.T)
        Rs.append(torch.cat([L.T, 2.0 * Y], dim=1))
        ns.append(torch.log(torch.diagonal(L)).sum() - 0.5 * N_A * math.log(2 * math.pi))
    return torch.stack(Rs[::-1]), torch.stack(ns[::-1])


def objective_t(theta: torch.Tensor, batch: GoalBatch, dt: float, l1: float, eps: float,
                eps_f: float, l1_delta: float = 0.0,
                running_cost: RunningCost = "goal-relative") -> torch.Tensor:  # fmt: skip
    """``J(θ)``: mean log posterior of the true goal over the samples, minus ``l1·(|M| + |M_f|)``."""
    M, M_f = matrices_t(theta, eps, eps_f, running_cost)
    R, n = residual_maps(M, M_f, dt, batch.horizon, batch.tau0)
    return posterior_objective(R, n, batch) - l1 * (smooth_abs_t(M, l1_delta) + smooth_abs_t(M_f, l1_delta))


def posterior_objective(R: torch.Tensor, n: torch.Tensor, batch: GoalBatch) -> torch.Tensor:
    """The mean log posterior of the true goal from the steps' residual maps ``R``, ``n``."""
    N, H, T, K, G = len(batch.X), *batch.tau.shape, batch.upto.shape[1], batch.goals.shape[1]
    Rt = R[batch.tau.T]  # (T, H, 3, 16): the step of every hypothesis at every action
    R_x, R_g = Rt[..., :N_X], Rt[..., N_X:]
    # u = R_x x for every action, hypothesis and trajectory: one matmul per action t
    u = torch.bmm(R_x.reshape(T, H * 3, N_X), batch.X.permute(1, 2, 0)).reshape(T, H, 3, N)
    # Σ_{t < t_k} of the three parts of ‖R_x x + R_g g‖², each summed over time (a matmul with
    # the prefix mask) before it meets the goals: no tensor has both a time and a goal axis
    uu = torch.bmm(batch.upto, (u * u).sum(2).permute(2, 0, 1))  # (N, K, H)
    Rgu_t = torch.matmul(R_g.transpose(2, 3), u)  # (T, H, 3, N): R_gᵀ R_x x
    Rgu = torch.bmm(batch.upto, Rgu_t.permute(3, 0, 1, 2).reshape(N, T, H * 3)).reshape(N, K * H, 3)
    Q = torch.matmul(R_g.transpose(2, 3), R_g).reshape(T, H * 9)  # R_gᵀ R_g
    up = batch.upto.reshape(N * K, T)
    Qk = (up @ Q).reshape(N, K * H, 9)
    nk = (up @ n[batch.tau.T]).reshape(N, K, H)
    quad = Qk @ batch.gg.transpose(1, 2)  # (N, K·H, G)
    cross = Rgu @ batch.goals.transpose(1, 2)
    ll = (nk - 0.5 * uu)[..., None] - (cross + 0.5 * quad).reshape(N, K, H, G)  # log P(s_{0:t_k}|g,T_h)
    marg = torch.logsumexp(ll + batch.log_len.transpose(1, 2)[..., None], dim=2)  # (N, K, G) over hypotheses
    logits = (marg + batch.log_dist).masked_fill(~batch.goal_ok[:, None, :], NEG)
    logpost = torch.log_softmax(logits, dim=-1)
    idx = batch.g_true[:, None, None].expand(-1, logpost.shape[1], 1)
    return (logpost.gather(-1, idx)[..., 0] * batch.weight).sum()


def value_and_grad(theta: np.ndarray, batch: GoalBatch, dt: float, l1: float, eps: float,
                   eps_f: float, l1_delta: float = 0.0,
                   running_cost: RunningCost = "goal-relative") -> tuple[float, np.ndarray]:  # fmt: skip
    """``(J, ∂J/∂θ)``: the recursion in numpy with its adjoint by hand, the rest by autograd.

    ``l1_delta > 0`` replaces each ``|m|`` of the L1 term by ``√(m² + δ²) − δ``
    (:func:`~mimic.policies.goal_ioc.params.smooth_abs`).
    """
    cp = CostParams(theta, eps, eps_f, running_cost)
    M, M_f = cp.matrices()
    tape = riccati_forward(M, M_f, dt, batch.horizon, batch.tau0)
    R = torch.tensor(tape.R, dtype=DT, requires_grad=True)
    n = torch.tensor(tape.n, dtype=DT, requires_grad=True)
    J = posterior_objective(R, n, batch)
    R_bar, n_bar = torch.autograd.grad(J, (R, n))
    G, G_f = riccati_adjoint(tape, R_bar.numpy(), n_bar.numpy())
    (a, da), (a_f, da_f) = smooth_abs(M, l1_delta), smooth_abs(M_f, l1_delta)
    return float(J.detach()) - l1 * (a + a_f), cp.chain(G - l1 * da, G_f - l1 * da_f)


@dataclass(frozen=True)
class RiccatiTape:
    """What :func:`riccati_adjoint` needs of one forward recursion (steps tau0 … horizon − 1)."""

    R: np.ndarray  # (S, 3, 16) residual maps
    n: np.ndarray  # (S,) log-normalisers
    L: np.ndarray  # (S, 3, 3) Cholesky factors of 2 H_aa
    Y: np.ndarray  # (S, 3, 13) L⁻¹ H_az
    W: np.ndarray  # (13, 16) dynamics z' = W y


def riccati_forward(M: np.ndarray, M_f: np.ndarray, dt: float, horizon: int, tau0: int) -> RiccatiTape:
    """:func:`residual_maps` in numpy, keeping the factors for the adjoint."""
    W, D, C = augmented_dynamics(dt), goal_offset(), relative_map()
    M_y, P = C.T @ M @ C, D.T @ M_f @ D
    S = horizon - tau0
    R, n = np.zeros((S, N_A, N_A + N_Z)), np.zeros(S)
    Ls, Ys = np.zeros((S, N_A, N_A)), np.zeros((S, N_A, N_Z))
    for k in range(S - 1, -1, -1):
        H = M_y + W.T @ P @ W
        try:
            L = np.linalg.cholesky(2.0 * H[:N_A, :N_A])
        except np.linalg.LinAlgError:
            raise SolverError(f"soft Riccati step τ={tau0 + k}: H_aa is not positive definite "
                              f"(eigenvalues {np.linalg.eigvalsh(H[:N_A, :N_A])})") from None  # fmt: skip
        Y = np.linalg.inv(L) @ H[:N_A, N_A:]  # L is 3 × 3: the inverse is cheaper than a solver call
        P = H[N_A:, N_A:] - 2.0 * Y.T @ Y
        P = 0.5 * (P + P.T)
        R[k, :, :N_A], R[k, :, N_A:] = L.T, 2.0 * Y
        n[k] = np.log(np.diag(L)).sum() - 0.5 * N_A * math.log(2 * math.pi)
        Ls[k], Ys[k] = L, Y
    return RiccatiTape(R, n, Ls, Ys, W)


def riccati_adjoint(tape: RiccatiTape, R_bar: np.ndarray, n_bar: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(∂J/∂M, ∂J/∂M_f)`` from ``∂J/∂R_τ`` and ``∂J/∂n_τ``: the recursion run backwards.

    Per step (reverse of the forward order), with ``P̄`` the adjoint of the step's output ``P``:
    ``Ȳ = 2 R̄_z − 4 Y P̄``, ``L̄ = R̄_aᵀ + diag(n̄ / L_ii) − L⁻ᵀ Ȳ Yᵀ``, ``H̄_az = L⁻ᵀ Ȳ``,
    ``H̄_aa = 2 · chol⁻ᵀ(L̄)`` (the Cholesky adjoint ``L⁻ᵀ Φ(Lᵀ L̄) L⁻¹`` symmetrised, Φ: the lower
    triangle with half its diagonal), ``H̄_zz = P̄``; then ``M̄_y += H̄`` and the next step's
    ``P̄ = W H̄ Wᵀ``. The final ``P̄`` is that of ``P_T = Dᵀ M_f D``.
    """
    W, C, D = tape.W, relative_map(), goal_offset()
    P_bar = np.zeros((N_Z, N_Z))
    My_bar = np.zeros((N_A + N_Z, N_A + N_Z))
    for k in range(len(tape.n)):
        L, Y = tape.L[k], tape.Y[k]
        Ps = 0.5 * (P_bar + P_bar.T)
        Y_bar = 2.0 * R_bar[k, :, N_A:] - 4.0 * Y @ Ps
        L_inv = np.linalg.inv(L)
        B_bar = L_inv.T @ Y_bar
        L_bar = np.tril(R_bar[k, :, :N_A].T - B_bar @ Y.T + np.diag(n_bar[k] / np.diag(L)))
        Phi = np.tril(L.T @ L_bar)
        Phi[np.diag_indices(N_A)] *= 0.5
        A_bar = L_inv.T @ Phi @ L_inv
        H_bar = np.zeros_like(My_bar)
        H_bar[:N_A, :N_A] = A_bar + A_bar.T  # 2 · ½(Ā + Āᵀ): A = 2 H_aa
        H_bar[:N_A, N_A:] = B_bar
        H_bar[N_A:, N_A:] = Ps
        My_bar += H_bar
        P_bar = W @ H_bar @ W.T
    return C @ My_bar @ C.T, D @ P_bar @ D.T


def hessian(theta: np.ndarray, batch: GoalBatch, dt: float, l1: float, eps: float, eps_f: float,
            l1_delta: float = 0.0, chunk: int = 16) -> np.ndarray:  # fmt: skip
    """``∂²J/∂θ²`` (146, 146): forward-mode derivatives of the autograd gradient, ``chunk`` at a time."""
    th = torch.tensor(theta, dtype=DT)
    grad = torch.func.grad(lambda x: objective_t(x, batch, dt, l1, eps, eps_f, l1_delta))
    hvp = lambda v: torch.func.jvp(grad, (th,), (v,))[1]  # noqa: E731
    Hm = torch.func.vmap(hvp, chunk_size=chunk)(torch.eye(len(th), dtype=DT))
    return 0.5 * (Hm + Hm.T).numpy()
