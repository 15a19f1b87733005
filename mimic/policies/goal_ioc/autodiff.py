"""The same objectives written in torch (float64) and differentiated by autograd.

An independent implementation of the soft Riccati recursion, the telescoped prefix likelihood,
the distance prior and the goal posterior (see :mod:`mimic.policies.goal_ioc.lqr` for the math),
used to check the analytic gradient of Theorem 3.3.2 and available as ``gradient = "autodiff"``
in training. ``θ → (L, L_f) → (M, M_f)`` exactly as :class:`~mimic.policies.goal_ioc.params.CostParams`.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from mimic.errors import SolverError
from mimic.policies.goal_ioc.lqr import N_A, N_G, N_S, N_X, N_Z, POS, VEL, augmented_dynamics, goal_offset
from mimic.policies.goal_ioc.objective import Objective, TrajectorySet, prefix_ends
from mimic.policies.goal_ioc.params import TRIL_F, TRIL_M, CostParams, final_mask, free_mask

DT = torch.float64


def matrices_t(
    theta: torch.Tensor, eps: float, eps_f: float, running_cost: str = "goal-relative"
) -> tuple[torch.Tensor, torch.Tensor]:
    """:meth:`CostParams.matrices` in torch (``running_cost`` as there)."""
    n = len(TRIL_M[0])
    L = torch.zeros(N_X, N_X, dtype=DT).index_put(
        (torch.as_tensor(TRIL_M[0]), torch.as_tensor(TRIL_M[1])), theta[:n]
    )
    L_f = torch.zeros(N_S, N_S, dtype=DT).index_put(
        (torch.as_tensor(TRIL_F[0]), torch.as_tensor(TRIL_F[1])), theta[n:]
    )
    keep = torch.as_tensor(free_mask(running_cost), dtype=DT)
    L = L * keep[:, None]
    L_f = L_f * torch.as_tensor(final_mask(running_cost), dtype=DT)[:, None]
    return L @ L.T + eps * torch.diag(keep), L_f @ L_f.T + eps_f * torch.eye(N_S, dtype=DT)


def smooth_abs_t(m: torch.Tensor, delta: float) -> torch.Tensor:
    """:func:`~mimic.policies.goal_ioc.params.smooth_abs` in torch (the value)."""
    return m.abs().sum() if delta == 0 else (torch.sqrt(m * m + delta * delta) - delta).sum()


def soft_riccati_t(
    M: torch.Tensor, M_f: torch.Tensor, dt: float, T: int
) -> tuple[torch.Tensor, torch.Tensor]:
    """``(P (T+1, 13, 13), v (T+1,))`` of the goal-augmented soft recursion."""
    W = torch.as_tensor(augmented_dynamics(dt), dtype=DT)
    D = torch.as_tensor(goal_offset(), dtype=DT)
    C = torch.zeros(N_X, N_A + N_Z, dtype=DT)  # x̃ = [a; s − s_g] = C [a; s; g]
    C[:, :N_X] = torch.eye(N_X, dtype=DT)
    C[N_A : N_A + 3, N_X:] = -torch.eye(N_G, dtype=DT)
    M_y = C.T @ M @ C
    P, v = D.T @ M_f @ D, torch.zeros((), dtype=DT)
    Ps, vs = [P], [v]
    for tau in range(T - 1, -1, -1):
        H = M_y + W.T @ P @ W
        H_aa, H_az, H_zz = H[:N_A, :N_A], H[:N_A, N_A:], H[N_A:, N_A:]
        L, info = torch.linalg.cholesky_ex(H_aa)
        if int(info) != 0:
            raise SolverError(f"τ={tau}: H_aa not PD (eigenvalues {torch.linalg.eigvalsh(H_aa).tolist()})")
        K = -torch.cholesky_solve(H_az, L)
        P = H_zz + H_az.T @ K
        P = 0.5 * (P + P.T)
        v = (
            v
            + torch.log(torch.diagonal(L)).sum()
            + 0.5 * N_A * math.log(2.0)
            - 0.5 * N_A * math.log(2 * math.pi)
        )
        Ps.append(P)
        vs.append(v)
    return torch.stack(Ps[::-1]), torch.stack(vs[::-1])


def prefix_loglik_t(
    P: torch.Tensor, v: torch.Tensor, M: torch.Tensor, s: np.ndarray, goals: np.ndarray
) -> torch.Tensor:
    """``log P(s_{0:t} | g)`` (T, G), telescoped as in :func:`~mimic.policies.goal_ioc.lqr.prefix_loglik`."""
    T, G = len(s), len(goals)
    off = P.shape[0] - 1 - (T - 1)
    st = torch.as_tensor(s, dtype=DT)
    z = torch.cat(
        [st[:, None, :].expand(T, G, N_S), torch.as_tensor(goals, dtype=DT)[None].expand(T, G, N_G)], -1
    )
    V = torch.einsum("tgi,tij,tgj->tg", z, P[off : off + T], z) + v[off : off + T, None]
    x = torch.cat([st[1:, VEL], st[:-1]], dim=1)[:, None, :].repeat(1, G, 1)  # (T−1, G, 13)
    x[:, :, N_A : N_A + 3] -= torch.as_tensor(goals, dtype=DT)[None]  # x̃ = [a; s − s_g]
    c = torch.einsum("tgi,ij,tgj->tg", x, M, x)
    C = torch.cat([torch.zeros(1, G, dtype=DT), torch.cumsum(c, 0)])
    return -C - V + V[:1]


def objective_t(
    theta: torch.Tensor,
    params: CostParams,
    data: TrajectorySet,
    objective: Objective,
    *,
    dt: float,
    beta: float,
    l1: float = 0.0,
    fractions: tuple[float, ...] = (0.2, 0.4, 0.6, 0.8, 1.0),
    horizon: int | None = None,
    ends: list[list[int]] | None = None,
    l1_delta: float = 0.0,
) -> torch.Tensor:
    """The objective of :func:`mimic.policies.goal_ioc.objective.evaluate` (known-length protocol)
    as a differentiable tensor."""
    M, M_f = matrices_t(theta, params.eps, params.eps_f, params.running_cost)
    T_max = (horizon or data.max_len) - 1
    P, v = soft_riccati_t(M, M_f, dt, T_max)
    lengths = np.array([len(s) for s in data.states])
    ends_all = ends if ends is not None else prefix_ends(lengths, fractions)
    terms = []
    for i, (s, goals) in enumerate(zip(data.states, data.goals, strict=True)):
        ll = prefix_loglik_t(P, v, M, s, goals)
        g = int(data.goal_index[i])
        if objective == "trajectory":
            terms.append(ll[-1, g])
            continue
        d = torch.linalg.norm(torch.as_tensor(s[:, POS, None] - goals.T[None], dtype=DT), dim=1)  # (T, G)
        logits = ll - beta * d
        logpost = logits - torch.logsumexp(logits, dim=1, keepdim=True)
        terms.append(logpost[ends_all[i], g].sum())
    norm = (lengths - 1).sum() if objective == "trajectory" else sum(len(e) for e in ends_all)
    J = torch.stack(terms).sum() / float(norm)
    return J - l1 * (smooth_abs_t(M, l1_delta) + smooth_abs_t(M_f, l1_delta))


def value_and_grad(
    params: CostParams, data: TrajectorySet, objective: Objective, **kw: object
) -> tuple[float, np.ndarray]:
    """``(J, ∂J/∂θ)`` by autograd."""
    theta = torch.tensor(params.theta, dtype=DT, requires_grad=True)
    J = objective_t(theta, params, data, objective, **kw)  # type: ignore[arg-type]
    J.backward()
    if theta.grad is None:  # J does not depend on θ: a bug in objective_t, not in the input
        raise RuntimeError("autodiff objective: backward() left no gradient on the parameters")
    return float(J.detach()), theta.grad.numpy().copy()
