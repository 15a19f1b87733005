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

with features ``φ = Σ x̃ x̃ᵀ`` (eq. 3.9 with ``x̃ = [a; s − s_g]``, :mod:`.lqr`) for M and ``(s_T − s_g)(s_T − s_g)ᵀ`` for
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

from mimic.policies.goal_ioc.horizon import HorizonPrior, WhitenedSteps, hypothesis_loglik
from mimic.policies.goal_ioc.lqr import (
    N_A,
    N_S,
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
    relative_features,
    relative_map,
    solve_goal_lqr,
)
from mimic.policies.goal_ioc.params import CostParams, smooth_abs

Objective = Literal["trajectory", "goal"]


@dataclass
class TrajectorySet:
    """Training/test trajectories in the LQR layout."""

    states: list[np.ndarray]  # per trajectory (T_i, 10), see lqr.states_from_positions
    goals: list[np.ndarray]  # per trajectory the candidate goal positions (G_i, 3), metres
    goal_index: np.ndarray  # (N,) index of the true goal into goals[i]
    meta: list[dict] = field(default_factory=list)  # per trajectory extras (operator, mode...)
    # the recording protocol's time limit of one trajectory (s), where the data has one (the pointing
    # kind's ``max_s``): the length prior's hypotheses reach it (:class:`.horizon.HorizonPrior`)
    time_limit_s: float | None = None

    def __len__(self) -> int:
        return len(self.states)

    @property
    def max_len(self) -> int:
        return max(len(s) for s in self.states)

    def subset(self, idx: np.ndarray | list[int]) -> TrajectorySet:
        idx = list(idx)
        meta = [self.meta[i] for i in idx] if self.meta else []
        return TrajectorySet(
            [self.states[i] for i in idx],
            [self.goals[i] for i in idx],
            self.goal_index[idx],
            meta,
            self.time_limit_s,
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
    l1_delta: float = 0.0,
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
    (a, da), (a_f, da_f) = smooth_abs(M, l1_delta), smooth_abs(M_f, l1_delta)
    J -= l1 * (a + a_f)
    grad = params.chain(grad_m - l1 * da, grad_mf - l1 * da_f)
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
    x = relative_features(s, g[None])[:, 0]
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
    T = pol.horizon
    cum = None  # prefix sums of s sᵀ and of s along the prefix: only when some hypothesis holds
    for k, t in enumerate(ends):
        wk = w[:, k]  # (H, G)
        # Σ_g w_hg z_g z_gᵀ for every hypothesis h; the offsets of distinct lengths are distinct
        inj[offsets] += np.matmul((wk[:, :, None] * z[0][None]).transpose(0, 2, 1), z[0])
        over = offsets + t > T  # outlasted hypotheses: dropped (w = 0) but the longest, which holds on T − 1
        zt = z[1 + k]
        inj[offsets[~over] + t] -= np.matmul((wk[~over, :, None] * zt[None]).transpose(0, 2, 1), zt)
        if over.any():
            if cum is None:
                sn = s[:n]
                cum = (np.concatenate([np.zeros((1, N_S, N_S)), np.cumsum(sn[:, :, None] * sn[:, None], 0)]),
                       np.concatenate([np.zeros((1, N_S)), np.cumsum(sn, 0)]))  # fmt: skip
            _inject_hold(inj, cum, T - offsets[over], t, wk[over], goals)
        phi_obs += weighted_phi(x[:t].T @ x[:t], x[:t].sum(0), t, wk.sum(0), goals)
    return float(logpost[:, g_true].sum())


def _inject_hold(
    inj: np.ndarray, cum: tuple[np.ndarray, np.ndarray], ended: np.ndarray, t: int, w: np.ndarray,
    goals: np.ndarray,
) -> None:  # fmt: skip
    """Hypotheses that ended at state ``ended[h]`` (reaching τ = T) and held until state ``t``.

    A reach part telescopes to ``−V_T(z_end)``; each held action ``j`` is one step of the last
    policy, ``log π_{T−1}(a | z_j) = −c − V_T(z_{j+1}) + V_{T−1}(z_j)``, so (Lemma 3.3.1) the
    hypothesis injects ``−w Σ_{j=end}^{t} z_j z_jᵀ`` at τ = T and ``+w Σ_{j=end}^{t−1} z_j z_jᵀ`` at
    τ = T − 1. With ``z = [s; g]`` the goal-weighted sums need only the prefix sums ``cum`` of
    ``s sᵀ`` and ``s`` (:func:`weighted_z_outer`); ``w`` (H', G).
    """
    T = len(inj) - 1
    W, m = w.sum(1), w @ goals  # (H',), (H', 3)
    for stop, tau, sign in ((t + 1, T, -1.0), (t, T - 1, 1.0)):
        n_j = stop - ended  # (H',) states in each hypothesis's range
        S1 = cum[1][stop][None] - cum[1][ended]  # (H', 10) Σ_j s_j
        Z = np.zeros((N_Z, N_Z))
        Z[:N_S, :N_S] = np.einsum("h,hij->ij", W, cum[0][stop][None] - cum[0][ended])
        Z[:N_S, N_S:] = S1.T @ m  # Σ_h (Σ_j s_j) m_hᵀ
        Z[N_S:, :N_S] = Z[:N_S, N_S:].T
        Z[N_S:, N_S:] = np.einsum("h,hg,gi,gj->ij", n_j, w, goals, goals)
        inj[tau] += sign * Z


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
    cum = np.concatenate([np.zeros((1, N_X, N_X)), np.cumsum(outer, axis=0)])  # Σ_{t'<t} x xᵀ
    cum1 = np.concatenate([np.zeros((1, N_X)), np.cumsum(x, axis=0)])  # Σ_{t'<t} x
    for k, t in enumerate(ends):
        inj[off] += (w[k, :, None] * z[0]).T @ z[0]
        inj[off + t] -= (w[k, :, None] * z[t]).T @ z[t]
        phi_obs += weighted_phi(cum[t], cum1[t], t, w[k], goals)


def weighted_phi(xx: np.ndarray, x1: np.ndarray, n: int, w: np.ndarray, goals: np.ndarray) -> np.ndarray:
    """``Σ_g w_g Σ_t x̃_t(g) x̃_t(g)ᵀ`` (13, 13) from ``Σ x xᵀ``, ``Σ x`` and the count ``n`` of ``x = [a; s]``.

    ``x̃(g) = x − e g`` (``e`` puts g in the position entries), so the sum is
    ``W Σxxᵀ − Σx (e m)ᵀ − (e m) Σxᵀ + n e Q eᵀ`` with ``W = Σ w_g``, ``m = Σ w_g g``, ``Q = Σ w_g g gᵀ``.
    """
    p = slice(N_A + POS.start, N_A + POS.stop)
    m = w @ goals
    out = w.sum() * xx
    out[:, p] -= np.outer(x1, m)
    out[p, :] -= np.outer(m, x1)
    out[p, p] += n * (goals.T * w) @ goals
    return out


def aggregated_feature_expectations(
    pol: SoftPolicy, inj: np.ndarray, W: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Forward pass of the injected second moments: ``(Σ_τ E[x xᵀ] (13, 13), E[(s_T−s_g)(·)ᵀ] (10, 10))``.

    ``S_τ`` is the (signed, weighted) sum of ``E[z_τ z_τᵀ]`` over every injected start; its
    ``[ONE, ONE]`` entry is the total weight, which scales the policy covariance term.
    """
    T = pol.horizon
    S = inj[0].copy()
    C = relative_map()
    E_M = np.zeros((N_X, N_X))
    for tau in range(T):
        Gamma = np.vstack([pol.K[tau], np.eye(N_Z)])  # y = Γ z + [ξ; 0]
        X = Gamma @ S @ Gamma.T
        X[:N_A, :N_A] += S[ONE, ONE] * pol.Sigma[tau]
        E_M += C @ X @ C.T  # E[x̃ x̃ᵀ], x̃ = C y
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
