"""The unknown remaining time of an online prefix: a prior over trajectory lengths, marginalised.

The inverse-LQR policy is time-varying: a trajectory of ``T`` states uses the steps
``τ(t) = T_max − (T − 1) + t`` of one recursion of horizon ``T_max`` (:mod:`.lqr`), so its
likelihood depends on ``T``. Offline (the thesis's protocol, ``known-length``) ``T`` is the test
trajectory's true length. Online nobody knows when the person will stop, so the likelihood of a
prefix ``s_{0:t}`` is marginalised over hypothesised lengths ``T_h`` (``online``)::

    P(s_{0:t} | g) = Σ_h P(T_h | T ≥ t+1) · P(s_{0:t} | g, T_h)
    P(s_{0:t} | g, T_h) = Π_{t'<t} π_{τ_h(t')}(a_t' | z_t'),   τ_h(t') = T_max − (T_h − 1) + t'

Hypotheses shorter than the prefix (``T_h < t + 1``) are dropped and the rest renormalised. When
the prefix outlasts every hypothesis, the longest one is kept alone and *holds* on its last policy
step (``τ`` clipped to ``T_max − 1``, the step that brings the hand onto the goal and stops it);
the goal objective's gradient includes those held steps.

Measured alternative (not used): keeping every outlasted hypothesis holding with its prior weight
``P(T_h)`` instead of dropping it. It keeps a *resting* hand's posterior on its ball, but the
pointing recordings end when the hand has been within the capture radius for 3 frames while it
still moves (0.1-0.3 m/s, 4-6 cm from the ball); the holding hypotheses, which expect a hand
stopped on its goal, then cost 2.5-8.4 points of accuracy at 80-100 % of a re-hung reach
(docs/goal_prediction.md).

The prior ``P(T_h)`` is a Gaussian kernel density of the *training* lengths (Silverman's
bandwidth ``h = 1.06 σ n^(−1/5)``, at least 1 frame) evaluated on ``nodes`` evenly spaced integer
lengths from ``min − 3h`` to ``max + 3h``; with ``scale = "log"`` the same in log length (nodes
evenly spaced in ``log T`` from ``log min − 3h`` to ``log max + 3h``, Silverman's bandwidth of the
log lengths), for durations whose spread is multiplicative.

Where the recording protocol has a time limit (the pointing recipe's ``max_s``, carried by the
dataset's spec and by the simulated stand-in; ``TrajectorySet.time_limit_s``), the nodes continue
at the same spacing from ``max + 3h`` up to that limit, weighted by the same kernel density's
Gaussian tail. Those weights are tiny, so they barely change a prefix inside the training
lengths. But a reach that outlasts every training length then still has hypotheses that it has
not outlasted (4 of population B's 120 re-hung test reaches in docs/goal_prediction.md, up to the
8-s limit); without them it falls back to the longest hypothesis held on its last step. Data
without a limit (CAD-120) gets no tail. ``known-length`` is the special case of one hypothesis,
the true length (which a prefix never outlasts).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from mimic.errors import CheckpointError, DatasetError
from mimic.policies.goal_ioc.lqr import GOAL, N_A, N_S, VEL, SoftPolicy


@dataclass(frozen=True)
class HorizonPrior:
    """Hypothesised trajectory lengths (states) and their prior log-probabilities."""

    lengths: np.ndarray  # (H,) int, ascending, each >= 2
    log_w: np.ndarray  # (H,) log P(T = lengths[h]), normalised

    @classmethod
    def from_lengths(
        cls, lengths: np.ndarray | list[int], nodes: int, scale: str = "linear", max_length: int | None = None
    ) -> HorizonPrior:
        """Kernel density of training lengths on ``nodes`` integer lengths (module docstring);
        ``scale = "log"``: the same in log length (multiplicative spread of durations).
        ``max_length``: the longest reach the recording protocol allows (its time limit, in states);
        nodes continue at the same spacing up to it, weighted by the same density's tail."""
        L = np.asarray(lengths, dtype=float)
        if L.size == 0 or (L < 2).any():
            raise DatasetError(f"horizon prior needs training lengths >= 2 states, got {sorted(L)[:5]}")
        if max_length is not None and max_length < 2:
            raise DatasetError(f"horizon prior max_length must be >= 2 states, got {max_length}")
        log = scale == "log"
        u = np.log(L) if log else L
        if log:  # at least about one frame at the longest length
            h = max(1.06 * float(u.std()) * u.size ** (-0.2), 1.0 / float(L.max()))
            lo = float(u.min() - 3 * h)
        else:
            h = max(1.0, 1.06 * float(L.std()) * L.size ** (-0.2))
            lo = max(2.0, float(L.min() - 3 * h))
        nodes_u = np.linspace(lo, float(u.max() + 3 * h), nodes)
        if max_length is not None and nodes > 1:
            top = np.log(max_length) if log else float(max_length)
            step = nodes_u[1] - nodes_u[0]
            extra = np.arange(nodes_u[-1] + step, top + step, step)
            nodes_u = np.concatenate([nodes_u, np.minimum(extra, top)])
        grid = np.unique(np.round(np.exp(nodes_u) if log else nodes_u))
        grid = grid[grid >= 2]
        g_u = np.log(grid) if log else grid
        log_dens = _logsumexp(-0.5 * ((g_u[:, None] - u[None]) / h) ** 2, axis=1)  # finite in the far tail
        return cls(grid.astype(int), log_dens - _logsumexp(log_dens, axis=0))

    @classmethod
    def known(cls, length: int) -> HorizonPrior:
        return cls(np.array([int(length)]), np.zeros(1))

    @property
    def max_len(self) -> int:
        return int(self.lengths[-1])

    def to_json(self) -> dict[str, list]:
        return {"lengths": self.lengths.tolist(), "log_w": self.log_w.tolist()}

    @classmethod
    def from_json(cls, doc: Any, where: str) -> HorizonPrior:
        try:
            lengths, log_w = np.asarray(doc["lengths"], int), np.asarray(doc["log_w"], float)
        except (KeyError, TypeError, ValueError) as e:
            raise CheckpointError(f"{where}: horizon prior needs 'lengths' and 'log_w' lists ({e})") from e
        if lengths.shape != log_w.shape or lengths.size == 0 or (np.diff(lengths) <= 0).any():
            raise CheckpointError(f"{where}: horizon prior lengths must be ascending and match log_w")
        return cls(lengths, log_w)

    def offsets(self, T_max: int) -> np.ndarray:
        """``τ_h(0) = T_max − (T_h − 1)`` (H,) in a recursion of ``T_max`` steps."""
        off = T_max - (self.lengths - 1)
        if (off < 0).any():
            raise DatasetError(f"horizon prior length {self.max_len} exceeds the policy horizon {T_max} + 1")
        return off

    def log_weights(self, n_prefix: int) -> np.ndarray:
        """``log P(T_h | T ≥ t+1)`` (n_prefix, H) for t = 0 … n_prefix−1 (−inf: dropped)."""
        t = np.arange(n_prefix)[:, None]
        valid = self.lengths[None] >= t + 1
        valid[~valid.any(1), -1] = True  # the prefix outlasts every hypothesis: keep the longest
        lw = np.where(valid, self.log_w[None], -np.inf)
        return lw - _logsumexp(lw, axis=1)[:, None]


@dataclass(frozen=True)
class WhitenedSteps:
    """Per policy step τ the whitened residual map of ``log π_τ(a | z)``.

    ``log π_τ(a | z) = −½ ‖A_τ [a; s] − B_τ g‖² + n_τ`` with ``A_τ = L_τ⁻¹ [I, −K_{s,τ}]`` (3, 13),
    ``B_τ = L_τ⁻¹ K_{g,τ}`` (3, 3), ``Σ_τ = L_τ L_τᵀ`` and ``n_τ = −½ log det(2π Σ_τ)``.
    """

    A: np.ndarray  # (T, 3, 13)
    B: np.ndarray  # (T, 3, 3)
    n: np.ndarray  # (T,)

    @classmethod
    def of(cls, pol: SoftPolicy) -> WhitenedSteps:
        L = np.linalg.cholesky(pol.Sigma)
        L_inv = np.linalg.inv(L)
        eye = np.broadcast_to(np.eye(N_A), L_inv.shape)
        A = np.concatenate([eye, -pol.K[:, :, :N_S]], axis=2)
        A = np.einsum("tab,tbc->tac", L_inv, A)
        B = np.einsum("tab,tbc->tac", L_inv, pol.K[:, :, GOAL])
        n = -np.log(np.diagonal(L, axis1=1, axis2=2)).sum(1) - 0.5 * N_A * np.log(2 * np.pi)
        return cls(A, B, n)

    def taus(self, offsets: np.ndarray, n_actions: int) -> np.ndarray:
        """Steps ``τ_h(t') = min(off_h + t', T − 1)`` (H, n_actions)."""
        return np.minimum(offsets[:, None] + np.arange(n_actions)[None], len(self.n) - 1)


def hypothesis_loglik(
    steps: WhitenedSteps, offsets: np.ndarray, states: np.ndarray, goals: np.ndarray
) -> np.ndarray:
    """``log P(s_{0:t} | g, T_h)`` (H, T, G) for every prefix of one trajectory (states (T, 10))."""
    x = np.concatenate([states[1:, VEL], states[:-1]], axis=1)  # (T−1, 13) = [a_t; s_t]
    tau = steps.taus(offsets, len(x))  # (H, T−1)
    u = np.einsum("htij,tj->hti", steps.A[tau], x)  # (H, T−1, 3) A_τ [a_t; s_t]
    Bg = steps.B @ goals.T  # (n_tau, 3, G) B_τ g
    w = u[:, :, :, None] - Bg[tau]  # (H, T−1, 3, G)
    lp = steps.n[tau][:, :, None] - 0.5 * np.einsum("htig,htig->htg", w, w)  # (H, T−1, G)
    ll = np.zeros((len(offsets), len(states), len(goals)))
    np.cumsum(lp, axis=1, out=ll[:, 1:])
    return ll


def marginal_loglik(ll_h: np.ndarray, log_w: np.ndarray) -> np.ndarray:
    """``log Σ_h P(T_h | T ≥ t+1) P(s_{0:t} | g, T_h)`` (T, G) from (H, T, G) and (T, H)."""
    return _logsumexp(ll_h + log_w.T[:, :, None], axis=0)


def _logsumexp(a: np.ndarray, axis: int) -> np.ndarray:
    m = np.max(a, axis=axis, keepdims=True)
    m = np.where(np.isfinite(m), m, 0.0)
    with np.errstate(divide="ignore"):
        return np.squeeze(m, axis) + np.log(np.exp(a - m).sum(axis=axis))
