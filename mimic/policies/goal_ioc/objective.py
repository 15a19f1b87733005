"""Training objectives and their analytic gradients (thesis eq. 3.8-3.11, Lemma 3.3.1, Theorem 3.3.2).

A *sample* is a prefix ``s_{0:t}`` of training trajectory ``i`` with true goal ``g_i``.

* Trajectory likelihood (eq. 3.7/3.8): ``J = Σ_i log P(s_{0:T_i−1} | g_i) / Σ_i (T_i − 1)``
  (mean log density per action).
* Goal likelihood (Theorem 3.3.2, Algorithm 1): ``J = mean over samples of log P(g_i | s_{0:t})``
  with the posterior of eq. 3.4/3.12 and the distance prior of eq. 3.17.

Both are ``J = Σ_{i,g} w_ig · log P(s_{0:t_i} | g) + const`` locally, with ``w_ig = 1[g = g_i]``
(trajectory) or ``w_ig = 1[g = g_i] − P(g | s_{0:t_i})`` (goal; the prior does not depend on M).
By Lemma 3.3.1 the gradient of each term is

    ∇_M log P(s_{0:t} | g) = −φ(s_{0:t}) − E[φ(S_{t→g}) | z_t] + E[φ(S_{0→g}) | z_0]

with features ``φ = Σ x xᵀ`` (eq. 3.9, x = [a; s]) for M and ``(s_T − s_g)(s_T − s_g)ᵀ`` for
M_f. The expectations (eq. 3.10, 3.11) are sums of second moments ``μμᵀ + Σ`` of the Gaussian
marginals of the soft policy. Because those second moments propagate *linearly*
(``E[z' z'ᵀ] = W E[y yᵀ] Wᵀ`` with ``E[y yᵀ] = Γ E[z zᵀ] Γᵀ + blockdiag(Σ_τ, 0)``, ``Γ = [K_τ; I]``),
the weighted sum over all samples and goals is *one* forward pass of an aggregated second-moment
matrix into which each sample injects ``+w z_0 z_0ᵀ`` at ``τ(0)`` and ``−w z_t z_tᵀ`` at ``τ(t)``:
O(T_max) matrix updates plus O(samples × goals) injections per gradient.

Online protocol (``prior`` given, goal objective): the prefix likelihood is the mixture over
hypothesised lengths of :mod:`mimic.policies.goal_ioc.horizon`,
``log P(s_{0:t}|g) = log Σ_h w_h(t) P(s_{0:t}|g, T_h)``. Its gradient is the same Lemma 3.3.1
term per hypothesis weighted by the responsibility ``r_h(g) = w_h P(s_{0:t}|g,T_h) / P(s_{0:t}|g)``,
so each sample injects at every hypothesis's offset ``τ_h(0)`` and ``τ_h(t)`` with weight
``r_h(g) (1[g = g_i] − P(g | s_{0:t}))``: still one forward pass.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from mimic.errors import SolverError
from mimic.policies.goal_ioc.horizon import HorizonPrior, WhitenedSteps, hypothesis_loglik
from mimic.policies.goal_ioc.lqr import (
    N_A,
    N_X,
    N_Z,
    ONE,
    POS,
    VEL,
    SoftPolicy,
    augment,
    augmented_dynamics,
    goal_offset,
    goal_posterior,
    log_distance_prior,
    prefix_loglik,
    solve_goal_lqr,
)
from mimic.policies.goal_ioc.params import CostParams

Objective = Literal["trajectory", "goal"]


@dataclass
class TrajectorySet:
    """Training/test trajectories in the LQR layout."""

    states: list[np.ndarray]  # per trajectory (T_i, 10), see lqr.states_from_positions
    goals: list[np.ndarray]  # per trajectory the candidate goal positions (G_i, 3), metres
    goal_index: np.ndarray  # (N,) index of the true goal into goals[i]
    meta: list[dict] = field(default_factory=list)  # per trajectory extras (operator, mode...)

    def __len__(self) -> int:
        return len(self.states)

    @property
    def max_len(self) -> int:
        return max(len(s) for s in self.states)

    def subset(self, idx: np.ndarray | list[int]) -> TrajectorySet:
        idx = list(idx)
        meta = [self.meta[i] for i in idx] if self.meta else []
        return TrajectorySet(
            [self.states[i] for i in idx], [self.goals[i] for i in idx], self.goal_index[idx], meta
        )


@dataclass(frozen=True)
class ObjectiveValue:
    J: float  # objective (to maximise), including −λ·L1
    grad: np.ndarray  # ∂J/∂θ (146,)
    grad_m: np.ndarray  # ∂J/∂M (13, 13), without the L1 term
    grad_mf: np.ndarray  # ∂J/∂M_f (10, 10), without the L1 term


def prefix_ends(lengths: np.ndarray, fractions: tuple[float, ...]) -> list[list[int]]:
    """Prefix end indices ``t = round(f·(T−1))`` (at least 1) for each trajectory."""
    return [sorted({max(1, round(f * (T - 1))) for f in fractions}) for T in lengths]


def draw_prefix_ends(
    lengths: np.ndarray, k: int, min_fraction: float, rng: np.random.Generator
) -> list[list[int]]:
    """Algorithm 1: ``k`` fractions ``f ~ U[min_fraction, 1]`` drawn *per trajectory* → prefix ends."""
    f = rng.uniform(min_fraction, 1.0, (len(lengths), k))
    return [sorted({max(1, round(x * (T - 1))) for x in row}) for row, T in zip(f, lengths, strict=True)]


def sample_weights(
    objective: Objective, ll: np.ndarray, log_prior: np.ndarray, g_true: int, ends: list[int]
) -> tuple[float, np.ndarray]:
    """``(Σ J_i, w (len(ends), G))`` for the samples of one trajectory (unnormalised)."""
    G = ll.shape[1]
    onehot = np.eye(G)[g_true]
    if objective == "trajectory":
        return float(ll[-1, g_true]), onehot[None]
    logpost = goal_posterior(ll[ends], log_prior[ends])
    return float(logpost[:, g_true].sum()), onehot[None] - np.exp(logpost)


def evaluate(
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
    prior: HorizonPrior | None = None,
) -> ObjectiveValue:
    """Objective and analytic gradient (Theorem 3.3.2 via eq. 3.9-3.11) on ``data``.

    ``ends`` (per trajectory prefix end indices, Algorithm 1) overrides the shared ``fractions``.
    ``prior`` switches the goal objective to the online protocol (module docstring).
    """
    M, M_f = params.matrices()
    online = prior is not None and objective == "goal"
    T_max = max(horizon or data.max_len, prior.max_len if online else 0) - 1  # type: ignore[union-attr]
    pol = solve_goal_lqr(M, M_f, dt, T_max)
    lengths = np.array([len(s) for s in data.states])
    if objective == "trajectory":
        ends_all = [[T - 1] for T in lengths]
    else:
        ends_all = ends if ends is not None else prefix_ends(lengths, fractions)
    norm = 1.0 / ((lengths - 1).sum() if objective == "trajectory" else sum(len(e) for e in ends_all))
    inj = np.zeros((T_max + 1, N_Z, N_Z))
    phi_obs = np.zeros((N_X, N_X))
    steps = WhitenedSteps.of(pol) if online else None
    J = 0.0
    for i, (s, goals) in enumerate(zip(data.states, data.goals, strict=True)):
        lp = log_distance_prior(s[:, POS], goals, beta)
        if online:
            J += norm * _online_sample(inj, phi_obs, pol, steps, prior, s, goals, lp,  # type: ignore[arg-type]
                                       int(data.goal_index[i]), ends_all[i], norm)  # fmt: skip
            continue
        if objective == "trajectory":
            J += norm * _trajectory_sample(inj, phi_obs, pol, M, s, goals[int(data.goal_index[i])], norm)
            continue
        ll = prefix_loglik(pol, M, s, goals)
        J_i, w = sample_weights(objective, ll, lp, int(data.goal_index[i]), ends_all[i])
        J += norm * J_i
        _inject(inj, phi_obs, pol, s, goals, ends_all[i], norm * w)
    E_M, E_Mf = aggregated_feature_expectations(pol, inj, augmented_dynamics(dt))
    grad_m, grad_mf = E_M - phi_obs, E_Mf
    J -= l1 * (np.abs(M).sum() + np.abs(M_f).sum())
    grad = params.chain(grad_m - l1 * np.sign(M), grad_mf - l1 * np.sign(M_f))
    return ObjectiveValue(J, grad, grad_m, grad_mf)


def _trajectory_sample(
    inj: np.ndarray,
    phi_obs: np.ndarray,
    pol: SoftPolicy,
    M: np.ndarray,
    s: np.ndarray,
    g: np.ndarray,
    norm: float,
) -> float:
    """``log P(s_{0:T−1} | g)`` of one whole trajectory and its injections (only t = T−1 is needed)."""
    off, T = pol.offset(len(s)), len(s)
    z0, zT = np.concatenate([s[0], g]), np.concatenate([s[-1], g])
    x = np.concatenate([s[1:, VEL], s[:-1]], axis=1)
    phi = x.T @ x
    ll = (
        -np.sum(phi * M)
        - (zT @ pol.P[off + T - 1] @ zT + pol.v[off + T - 1])
        + z0 @ pol.P[off] @ z0
        + pol.v[off]
    )
    inj[off] += norm * np.outer(z0, z0)
    inj[off + T - 1] -= norm * np.outer(zT, zT)
    phi_obs += norm * phi
    return float(ll)


def _online_sample(
    inj: np.ndarray,
    phi_obs: np.ndarray,
    pol: SoftPolicy,
    steps: WhitenedSteps,
    prior: HorizonPrior,
    s: np.ndarray,
    goals: np.ndarray,
    lp: np.ndarray,
    g_true: int,
    ends: list[int],
    norm: float,
) -> float:
    """One trajectory's goal-likelihood samples under the length mixture; returns Σ_k log P(g_i|s_{0:t_k})."""
    offsets = prior.offsets(pol.horizon)
    n = max(ends) + 1  # only the prefix up to the last sampled end matters
    ll_h = hypothesis_loglik(steps, offsets, s[:n], goals)[:, ends]  # (H, k, G)
    a = ll_h + prior.log_weights(n)[ends].T[:, :, None]
    m = a.max(axis=0)
    ll = m + np.log(np.exp(a - m).sum(axis=0))  # (k, G) marginal log-likelihood
    r = np.exp(a - ll)  # (H, k, G) responsibilities of the hypotheses
    logpost = goal_posterior(ll, lp[ends])
    w = norm * r * (np.eye(len(goals))[g_true] - np.exp(logpost))[None]  # (H, k, G)
    z = augment(s[[0, *ends]], goals)  # (1 + k, G, 13): z_0 and every z_t
    x = np.concatenate([s[1:n, VEL], s[: n - 1]], axis=1)
    for k, t in enumerate(ends):
        live = r[:, k].sum(1) > 0  # hypotheses no shorter than the prefix
        if (offsets[live] + t > pol.horizon).any():
            raise SolverError(f"prefix of {t + 1} states outlasts the horizon prior (max {prior.max_len})")
        wk = w[live, k]  # (H', G)
        # Σ_g w_hg z_g z_gᵀ for every hypothesis h; the offsets of distinct lengths are distinct
        inj[offsets[live]] += np.matmul((wk[:, :, None] * z[0][None]).transpose(0, 2, 1), z[0])
        inj[offsets[live] + t] -= np.matmul((wk[:, :, None] * z[1 + k][None]).transpose(0, 2, 1), z[1 + k])
        phi_obs += wk.sum() * (x[:t].T @ x[:t])
    return float(logpost[:, g_true].sum())


def _inject(
    inj: np.ndarray,
    phi_obs: np.ndarray,
    pol: SoftPolicy,
    s: np.ndarray,
    goals: np.ndarray,
    ends: list[int],
    w: np.ndarray,
) -> None:
    """Add one trajectory's samples: ``+w z_0z_0ᵀ`` at τ(0), ``−w z_tz_tᵀ`` at τ(t), observed φ."""
    off = pol.offset(len(s))
    z = augment(s, goals)  # (T, G, 13)
    x = np.concatenate([s[1:, VEL], s[:-1]], axis=1)  # (T−1, 13) observed [a; s]
    outer = x[:, :, None] * x[:, None, :]
    cum = np.concatenate([np.zeros((1, N_X, N_X)), np.cumsum(outer, axis=0)])  # Σ_{t'<t}
    for k, t in enumerate(ends):
        inj[off] += (w[k, :, None] * z[0]).T @ z[0]
        inj[off + t] -= (w[k, :, None] * z[t]).T @ z[t]
        phi_obs += w[k].sum() * cum[t]


def aggregated_feature_expectations(
    pol: SoftPolicy, inj: np.ndarray, W: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Forward pass of the injected second moments: ``(Σ_τ E[x xᵀ] (13, 13), E[(s_T−s_g)(·)ᵀ] (10, 10))``.

    ``S_τ`` is the (signed, weighted) sum of ``E[z_τ z_τᵀ]`` over every injected start; its
    ``[ONE, ONE]`` entry is the total weight, which scales the policy covariance term.
    """
    T = pol.horizon
    S = inj[0].copy()
    E_M = np.zeros((N_X, N_X))
    for tau in range(T):
        Gamma = np.vstack([pol.K[tau], np.eye(N_Z)])  # y = Γ z + [ξ; 0]
        X = Gamma @ S @ Gamma.T
        X[:N_A, :N_A] += S[ONE, ONE] * pol.Sigma[tau]
        E_M += X[:N_X, :N_X]
        S = W @ X @ W.T + inj[tau + 1]
    D = goal_offset()
    return E_M, D @ S @ D.T


def trajectory_marginals(
    pol: SoftPolicy, z0: np.ndarray, tau0: int, W: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Gaussian marginals ``(μ (T−τ0+1, 13), Σ (T−τ0+1, 13, 13))`` of z from a known ``z_{τ0}``."""
    T = pol.horizon
    mu = np.zeros((T - tau0 + 1, N_Z))
    cov = np.zeros((T - tau0 + 1, N_Z, N_Z))
    mu[0] = z0
    for k, tau in enumerate(range(tau0, T)):
        Gamma = np.vstack([pol.K[tau], np.eye(N_Z)])
        cov_y = Gamma @ cov[k] @ Gamma.T
        cov_y[:N_A, :N_A] += pol.Sigma[tau]
        mu[k + 1] = W @ (Gamma @ mu[k])
        cov[k + 1] = W @ cov_y @ W.T
    return mu, cov
