"""Goal-prediction baselines of thesis §3.4.6: nearest goal and logistic regression.

* **Nearest goal**: predict the goal closest to the current position (probability 1 on it).
* **Logistic regression** (after the partial-trajectory features of the thesis's ref. 62): a
  conditional logit, ``P(g | s_{0:t}) ∝ exp(wᵀ f_g(s_{0:t}))``, with per-goal features that move
  with the goals when the layout changes and keep their meaning once the hand rests: the recent
  displacement (last ``lag`` frames) projected on the direction to g, in metres (a heading that
  fades to 0 with the speed, where the cosine of a resting hand's heading is sensor noise), the
  cosine between the displacement so far and the start-to-g direction, the distance to g, its
  logarithm ``log(d + 1 cm)`` (which separates the ball under a resting hand from one 15 cm away
  by ~3 nats per unit weight, where the distance alone separates them by 0.15 m per unit), and the
  distance divided by the peak speed so far (time to reach at that speed). Fitted by L-BFGS on the
  training prefixes with an L2 penalty; the weights are saved as safetensors.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

from mimic.policies.checkpoint import load_checkpoint, save_checkpoint
from mimic.policies.goal_ioc.lqr import POS, VEL
from mimic.policies.goal_ioc.objective import TrajectorySet, prefix_ends

FEATURES = ("heading_toward_m", "cos_displacement", "distance_m", "log_distance", "time_to_reach_s")
KIND = "goal-logreg"


def nearest_log_posterior(states: np.ndarray, goals: np.ndarray, floor: float = 1e-6) -> np.ndarray:
    """(T, G) log-probabilities: ``1 − (G−1)·floor`` on the nearest goal, ``floor`` elsewhere."""
    d = np.linalg.norm(states[:, None, POS] - goals[None], axis=-1)
    p = np.full(d.shape, floor)
    p[np.arange(len(d)), d.argmin(1)] = 1 - floor * (d.shape[1] - 1)
    return np.log(p)


def goal_features(states: np.ndarray, goals: np.ndarray, lag: int = 5) -> np.ndarray:
    """Features (T, G, 5) of every prefix ``s_{0:t}`` for every goal (:data:`FEATURES`)."""
    p = states[:, POS]
    T = len(p)
    heading = p - p[np.maximum(np.arange(T) - lag, 0)]
    disp = p - p[0]
    to_g = goals[None] - p[:, None]  # (T, G, 3)
    from_start = goals - p[0]  # (G, 3)

    def cos(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return (a * b).sum(-1) / (np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1) + 1e-6)

    dist = np.linalg.norm(to_g, axis=-1)
    toward = (heading[:, None] * to_g).sum(-1) / (dist + 1e-6)
    peak = np.maximum.accumulate(np.linalg.norm(states[:, VEL], axis=1)) + 0.05
    return np.stack(
        [toward, cos(disp[:, None], from_start[None]), dist, np.log(dist + 0.01), dist / peak[:, None]], -1
    )


@dataclass
class LogisticGoalModel:
    """Conditional logit over goals with shared weights ``w`` (one per :data:`FEATURES`)."""

    w: np.ndarray

    def log_posterior(self, states: np.ndarray, goals: np.ndarray) -> np.ndarray:
        logits = goal_features(states, goals) @ self.w
        m = logits.max(1, keepdims=True)
        return logits - m - np.log(np.exp(logits - m).sum(1, keepdims=True))

    @classmethod
    def fit(
        cls,
        data: TrajectorySet,
        fractions: tuple[float, ...] = tuple(np.linspace(0.1, 1, 10)),
        l2: float = 1e-3,
    ) -> LogisticGoalModel:
        ends = prefix_ends(np.array([len(s) for s in data.states]), fractions)
        F = [goal_features(s, g)[e] for s, g, e in zip(data.states, data.goals, ends, strict=True)]
        y = [np.full(len(e), gi) for e, gi in zip(ends, data.goal_index, strict=True)]

        def nll(w: np.ndarray) -> tuple[float, np.ndarray]:
            val, grad = l2 * w @ w, 2 * l2 * w
            n = sum(len(f) for f in F)
            for f, yy in zip(F, y, strict=True):
                logits = f @ w
                m = logits.max(1, keepdims=True)
                lse = m[:, 0] + np.log(np.exp(logits - m).sum(1))
                p = np.exp(logits - lse[:, None])
                val -= (logits[np.arange(len(yy)), yy] - lse).sum() / n
                grad -= (f[np.arange(len(yy)), yy] - (p[..., None] * f).sum(1)).sum(0) / n
            return val, grad

        res = minimize(nll, np.zeros(len(FEATURES)), jac=True, method="L-BFGS-B")
        return cls(res.x)

    def save(self, out_dir: str | Path) -> Path:
        return save_checkpoint(out_dir, KIND, {"features": list(FEATURES)}, {"w": self.w})

    @classmethod
    def load(cls, ckpt_dir: str | Path) -> LogisticGoalModel:
        _, t = load_checkpoint(ckpt_dir, KIND, {"w": (len(FEATURES),)})
        return cls(t["w"].astype(float))
