"""Online goal prediction: ``GoalPredictor.update(state) -> P(g | s_{0:t})`` in O(H·G) per step.

The remaining time is unknown online, so the prefix likelihood is marginalised over the
hypothesised lengths ``T_h`` of the model's horizon prior (:mod:`mimic.policies.goal_ioc.horizon`,
``H`` hypotheses; ``horizon_states`` instead gives one nominal length, the old behaviour)::

    P(g | s_{0:t}) ∝ P(g | s_t) · Σ_h P(T_h | T ≥ t+1) Π_{t'<t} π_{τ_h(t')}(a_t' | z_t')
    log π_τ(a | z) = −½ ‖A_τ [a; s] − B_τ g‖² + n_τ                     (whitened, eq. 3.12-3.14)

Everything that does not depend on the observations is computed once per goal set: for every
step ``t'`` the stacked maps ``A_{τ_h(t')}`` (H, 3, 13), the goal offsets ``B_{τ_h(t')} g`` (H, G, 3)
and the log prior plus the accumulated log-normalisers ``log P(T_h | T ≥ t+1) + Σ n_τ`` (H,). An
update is then one (H·3 × 13) mat-vec, one (H, G, 3) residual, a running sum of its squares and a
log-sum-exp over hypotheses, fused into one compiled loop (:func:`_step`, numba, compiled once per
machine and cached); at 10 goals × 16 hypotheses that is about 6,000 multiply-adds, where the same
work as a dozen numpy calls cost more in call overhead than in arithmetic. :meth:`recompute` evaluates the same posterior from the whole prefix
(the O(t) check and benchmark baseline); with one hypothesis equal to a trajectory's true length
the posterior equals the offline known-length one.
"""

from __future__ import annotations

import numba
import numpy as np

from mimic.errors import MimicError
from mimic.policies.goal_ioc.horizon import HorizonPrior, WhitenedSteps, hypothesis_loglik, marginal_loglik
from mimic.policies.goal_ioc.lqr import ACC, N_S, ONE, POS, VEL, states_from_positions
from mimic.policies.goal_ioc.model import GoalIOCModel

ONE_Y = 12  # the constant 1 in y = [p_t, p_{t−1}, p_{t−2}, p_{t−3}, 1]


def _difference_map(dt: float) -> np.ndarray:
    """``E`` (13, 13): ``[a_t; s_t] = E [p_{t+1}, p_t, p_{t−1}, p_{t−2}, 1]`` (the state of eq. 3.13
    as finite differences of positions, :func:`~mimic.policies.goal_ioc.lqr.states_from_positions`)."""
    E, eye = np.zeros((3 + N_S, 13)), np.eye(3)
    blk = [slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12)]  # p_{t+1}, p_t, p_{t−1}, p_{t−2}
    E[0:3, blk[0]], E[0:3, blk[1]] = eye / dt, -eye / dt  # a_t = v_{t+1}
    E[3 + POS.start : 3 + POS.stop, blk[1]] = eye  # p_t
    E[3 + VEL.start : 3 + VEL.stop, blk[1]], E[3 + VEL.start : 3 + VEL.stop, blk[2]] = eye / dt, -eye / dt
    acc = slice(3 + ACC.start, 3 + ACC.stop)
    E[acc, blk[1]], E[acc, blk[2]], E[acc, blk[3]] = eye / dt**2, -2 * eye / dt**2, eye / dt**2
    E[3 + ONE, ONE_Y] = 1.0
    return E


@numba.njit(cache=True, nogil=True)
def _step(
    R: np.ndarray, y: np.ndarray, q: np.ndarray, base: np.ndarray, goals: np.ndarray, p: np.ndarray,
    neg_beta: float, first: bool, logit: np.ndarray, out: np.ndarray,
) -> None:  # fmt: skip
    """One update: ``q += ‖R y‖²`` per (h, g), then ``out = P(g)`` (the docstring's formula).

    ``R`` (3·H·G, 13) rows component-major, ``q``/``base``/``logit`` (H·G,) h-major, ``goals`` (G, 3);
    ``first``: the first sample (no action yet, the prior alone). ``q``, ``logit`` and ``out`` are
    written in place.
    """
    n, G = q.shape[0], goals.shape[0]
    for j in range(n):
        if first:
            logit[j] = 0.0
            continue
        s = 0.0
        for c in range(3):
            r = 0.0
            for i in range(13):
                r += R[c * n + j, i] * y[i]
            s += r * r
        q[j] += s
        logit[j] = base[j] - q[j]
    for g in range(G):
        d0, d1, d2 = goals[g, 0] - p[0], goals[g, 1] - p[1], goals[g, 2] - p[2]
        out[g] = neg_beta * np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    top = -np.inf
    for j in range(n):
        logit[j] += out[j % G]
        top = max(top, logit[j])
    out[:] = 0.0
    for j in range(n):
        out[j % G] += np.exp(logit[j] - top)
    out /= out.sum()


class GoalPredictor:
    """Incremental goal posterior for one goal set; call :meth:`reset` before each trajectory."""

    def __init__(self, model: GoalIOCModel, goals: np.ndarray, horizon_states: int | None = None) -> None:
        goals = np.asarray(goals, dtype=float)
        if goals.ndim != 2 or goals.shape[1] != 3 or len(goals) < 1:
            raise MimicError(f"goals must be (G, 3) positions in metres, got shape {goals.shape}")
        d = np.linalg.norm(goals[:, None] - goals[None], axis=-1)
        np.fill_diagonal(d, np.inf)
        if (d < 1e-6).any():
            a, b = np.argwhere(d < 1e-6)[0]
            raise MimicError(
                f"goals {a} and {b} are the same point {goals[a].round(4).tolist()}: goals must differ"
            )
        if horizon_states is not None and horizon_states < 2:
            raise MimicError(f"horizon_states must be >= 2, got {horizon_states}")
        self.goals, self.beta, self.dt = np.ascontiguousarray(goals), model.beta, model.dt
        self.prior = HorizonPrior.known(horizon_states) if horizon_states else model.horizon_prior()
        pol = model.policy(self.prior.max_len)
        self.steps = WhitenedSteps.of(pol)
        self.offsets = self.prior.offsets(pol.horizon)
        n_act = self.prior.max_len  # beyond it every hypothesis sits on its last step: the maps repeat
        tau = self.steps.taus(self.offsets, n_act).T  # (n_act, H)
        H, G = len(self.offsets), len(goals)
        # [a_t; s_t] = E y with y = [p_{t+1}, p_t, p_{t−1}, p_{t−2}, 1] (finite differences, eq. 3.13)
        E = _difference_map(self.dt)
        # R_k y = ([A_τ, −B_τ g] [E y; 1]) / √2 for every (h, g): ½ ‖w‖² = ‖R_k y‖² summed per (h, g)
        A = np.einsum("thij,jk->thik", self.steps.A[tau], E)  # (n_act, H, 3, 13)
        c = np.einsum("thij,gj->thgi", self.steps.B[tau], goals)  # (n_act, H, G, 3)
        R = np.broadcast_to(A[:, :, None], (n_act, H, G, 3, 13)).copy()
        R[..., ONE_Y] -= c
        # rows component-major (3, H, G): the three squared components of a residual are 3 rows apart
        R = R.transpose(0, 3, 1, 2, 4).reshape(n_act, 3 * H * G, 13)
        self._R = np.ascontiguousarray(R / np.sqrt(2.0))
        # log P(T_h | T ≥ t+1) + Σ_{t'<t} n_τh(t') for the prefix after t = 1 … n_act actions
        base = self.prior.log_weights(n_act + 1)[1:] + np.cumsum(self.steps.n[tau], axis=0)
        self._base = np.ascontiguousarray(np.repeat(base, G, axis=1))  # (n_act, H·G)
        self._n_act, self._H, self._G = n_act, H, G
        self._neg_beta = -self.beta
        self._logit = np.empty(H * G)
        self.reset()
        _step(self._R[0], self._y, self._q.copy(), self._base[0], goals, goals[0], 0.0, True, self._logit,
              np.empty(G))  # compiles (or loads the cached kernel) here, not in the first update  # fmt: skip

    def reset(self) -> None:
        self.t = 0
        self._y = np.zeros(13)  # [p_t, p_{t−1}, p_{t−2}, p_{t−3}, 1]
        self._y[ONE_Y] = 1.0
        self._q = np.zeros(self._H * self._G)  # ½ Σ_t ‖w_t(h, g)‖² per hypothesis and goal (h-major)

    def update(self, state: np.ndarray) -> np.ndarray:
        """Add the next position (3,) or LQR state (10,); return the posterior over goals (G,)."""
        p = np.asarray(state, dtype=float)[:3]
        y = self._y
        first = self.t == 0
        if first:  # at rest before the first sample: p_{−1} = p_{−2} = p_{−3} = p_0
            y[0:3], y[3:6], y[6:9], y[9:12] = p, p, p, p
        else:
            y[3:12] = y[0:9]
            y[0:3] = p
        k = min(max(self.t - 1, 0), self._n_act - 1)  # past every hypothesis: only the longest is
        # left, its last step repeats (its log-normaliser is the same for every goal: it cancels)
        post = np.empty(self._G)
        _step(self._R[k], y, self._q, self._base[k], self.goals, p, self._neg_beta, first, self._logit, post)
        self.t += 1
        return post

    def recompute(self, positions: np.ndarray) -> np.ndarray:
        """The posterior after ``positions`` (t+1, 3) from scratch, vectorised over the prefix.

        The O(t) alternative to :meth:`update` (the baseline of ``mimic bench --suite goal``); it
        does not change the incremental state.
        """
        s = states_from_positions(np.asarray(positions, float), self.dt)
        ll_h = hypothesis_loglik(self.steps, self.offsets, s, self.goals)
        ll = marginal_loglik(ll_h, self.prior.log_weights(len(s)))[-1]
        logit = ll - self.beta * np.linalg.norm(self.goals - s[-1, POS], axis=1)
        p = np.exp(logit - logit.max())
        return p / p.sum()
