"""Online goal prediction: ``GoalPredictor.update(state) -> P(g | s_{0:t})`` in O(1) per step.

Per goal set and horizon the soft policy is solved once and stored per step τ as the goal-free
state gain ``K_s,τ`` (3×10), the per-goal offsets ``k_τ(g) = K_τ[:, GOAL] g`` (G×3), the
whitening ``L_τ⁻¹`` of ``Σ_τ`` and the log-normaliser. Each update then adds, for every goal,

    log π_τ(a_{t−1} | z_{t−1}) = −½ ‖L⁻¹ (a − K_s s − k(g))‖² − ½ log det(2π Σ_τ)

with ``a_{t−1} = v_t`` (eq. 3.14), to a running sum, and returns the posterior with the distance
prior of the current position (eq. 3.12, 3.17). The trajectory's length is unknown online: the
predictor assumes a nominal horizon of ``horizon_states`` states (default: the median training
length) and keeps using the last step's policy beyond it. With ``horizon_states`` equal to the
trajectory's length it reproduces the offline posterior exactly (tested).
"""

from __future__ import annotations

import numpy as np

from mimic.errors import MimicError
from mimic.policies.goal_ioc.lqr import ACC, GOAL, N_S, ONE, POS, VEL
from mimic.policies.goal_ioc.model import GoalIOCModel


class GoalPredictor:
    """Incremental goal posterior for one goal set; call :meth:`reset` before each trajectory."""

    def __init__(self, model: GoalIOCModel, goals: np.ndarray, horizon_states: int | None = None) -> None:
        goals = np.asarray(goals, dtype=float)
        if goals.ndim != 2 or goals.shape[1] != 3 or len(goals) < 1:
            raise MimicError(f"goals must be (G, 3) positions in metres, got shape {goals.shape}")
        self.goals, self.beta, self.dt = goals, model.beta, model.dt
        H = int(horizon_states or model.history.get("median_length", 110))
        if H < 2:
            raise MimicError(f"horizon_states must be >= 2, got {H}")
        pol = model.policy(H)
        self.T = pol.horizon
        self.K_s = pol.K[:, :, :N_S].copy()  # (T, 3, 10)
        self.k = np.einsum("tai,gi->tga", pol.K[:, :, GOAL], goals)  # (T, G, 3)
        L = np.linalg.cholesky(pol.Sigma)
        self.L_inv = np.linalg.inv(L)  # (T, 3, 3)
        self.log_norm = -np.log(np.diagonal(L, axis1=1, axis2=2)).sum(1) - 1.5 * np.log(2 * np.pi)
        # whitened residual w = L⁻¹(a − K_s s − k(g)) = [L⁻¹, −L⁻¹K_s] [a; s] − L⁻¹k(g): one matmul per step
        self._AB = np.concatenate([self.L_inv, -self.L_inv @ self.K_s], axis=2)  # (T, 3, 13)
        self._c = np.einsum("tab,tgb->tga", self.L_inv, self.k)  # (T, G, 3)
        self._inv_dt = 1.0 / self.dt
        self._log_norm_list = self.log_norm.tolist()
        self.reset()

    def reset(self) -> None:
        self.t = 0
        self._as = np.zeros(3 + N_S)  # [a; s] of the last step: a = v_t, s = s_{t−1}
        self.s = np.zeros(N_S)
        self._q = np.zeros(len(self.goals))  # Σ_t ‖w_t(g)‖² (goal-dependent part of −2 log P)
        self._const = 0.0  # Σ_t log-normaliser (the same for every goal)

    @property
    def loglik(self) -> np.ndarray:
        """``log P(s_{0:t} | g)`` (G,) of the prefix seen so far."""
        return self._const - 0.5 * self._q

    def update(self, state: np.ndarray) -> np.ndarray:
        """Add the next position (3,) or LQR state (10,); return the posterior over goals (G,).

        The goal-independent log-normaliser cancels in the posterior and is kept aside.
        """
        p = state[:3] if isinstance(state, np.ndarray) else np.asarray(state, dtype=float)[:3]
        s = self.s
        if self.t == 0:
            s[:] = 0.0
            s[POS], s[ONE] = p, 1.0
        else:
            v = (p - s[POS]) * self._inv_dt
            tau = self.t - 1 if self.t <= self.T else self.T - 1
            a_s = self._as
            a_s[:3], a_s[3:] = v, s
            w = self._AB[tau] @ a_s - self._c[tau]  # (G, 3)
            self._q += np.einsum("ij,ij->i", w, w)
            self._const += self._log_norm_list[tau]
            s[ACC] = (v - s[VEL]) * self._inv_dt
            s[VEL], s[POS] = v, p
        self.t += 1
        d = self.goals - p
        logit = np.sqrt(np.einsum("ij,ij->i", d, d))
        logit *= -self.beta
        logit -= 0.5 * self._q
        logit -= logit.max()
        np.exp(logit, out=logit)
        logit /= logit.sum()
        return logit

    def recompute(self, positions: np.ndarray) -> np.ndarray:
        """The posterior after ``positions`` (t+1, 3) from scratch, vectorised over the prefix.

        The O(t) alternative to :meth:`update` (the baseline of ``mimic bench goal``); it does not
        change the incremental state.
        """
        from mimic.policies.goal_ioc.lqr import states_from_positions

        s = states_from_positions(np.asarray(positions, float), self.dt)
        n = len(s) - 1
        tau = np.minimum(np.arange(n), self.T - 1)
        mean = np.einsum("tai,ti->ta", self.K_s[tau], s[:-1])[:, None, :] + self.k[tau]  # (n, G, 3)
        w = np.einsum("tab,tgb->tga", self.L_inv[tau], s[1:, None, VEL] - mean)
        loglik = (self.log_norm[tau, None] - 0.5 * (w * w).sum(-1)).sum(0)
        logit = loglik - self.beta * np.linalg.norm(self.goals - s[-1, POS], axis=1)
        p = np.exp(logit - logit.max())
        return p / p.sum()
