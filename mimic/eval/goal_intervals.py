"""Bootstrap 95 % intervals of the goal-prediction figures and the paired method comparison.

Per test trajectory ``i`` and table fraction ``f`` the per-trajectory outcomes are: ``hit[i, f]``
(arg-max = true goal), ``loss[i, f] = −log P(true goal | s_{0:t})`` and ``conf[i, f]`` (the arg-max
probability). Accuracy and log loss are means over trajectories; ECE pools the fractions
(:func:`mimic.eval.goal_metrics.expected_calibration_error`). The intervals are percentile
bootstrap intervals over ``B`` resamples of

* test trajectories (each drawn with replacement), and
* operators (cluster bootstrap: operators drawn with replacement, each with all its trajectories),
  when the data name more than one operator.

The paired comparison of two methods resamples the *same* trajectories for both and reports the
difference of accuracy and of log loss with its interval; it is a win or a loss only when the
interval excludes 0, otherwise a tie within noise.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from mimic.eval.goal_metrics import FRACTIONS, prefix_index

B = 1000  # bootstrap resamples
LEVEL = 0.95


@dataclass(frozen=True)
class Outcomes:
    """Per-trajectory outcomes of one method at the table fractions."""

    hit: np.ndarray  # (N, F) bool
    loss: np.ndarray  # (N, F) nats
    conf: np.ndarray  # (N, F) arg-max probability

    @classmethod
    def of(
        cls, logposts: Sequence[np.ndarray], truth: np.ndarray, classes: Sequence[np.ndarray] | None = None,
        fractions: Sequence[float] = FRACTIONS,
    ) -> Outcomes:  # fmt: skip
        rows = np.array([[prefix_index(len(lp), f) for f in fractions] for lp in logposts])
        hit, loss, conf = (np.zeros(rows.shape) for _ in range(3))
        for i, (lp, g) in enumerate(zip(logposts, truth, strict=True)):
            r = lp[rows[i]]  # (F, G)
            pred = r.argmax(1)
            hit[i] = pred == g if classes is None else classes[i][pred] == classes[i][g]
            loss[i], conf[i] = -r[:, g], np.exp(r.max(1))
        return cls(hit.astype(bool), loss, conf)

    def take(self, idx: np.ndarray) -> Outcomes:
        return Outcomes(self.hit[idx], self.loss[idx], self.conf[idx])

    def accuracy(self) -> np.ndarray:
        return 100.0 * self.hit.mean(0)

    def log_loss(self) -> np.ndarray:
        return self.loss.mean(0)

    def ece(self, bins: int = 10) -> float:
        conf, hit = self.conf.ravel(), self.hit.ravel().astype(float)
        which = np.clip(np.digitize(conf, np.linspace(0, 1, bins + 1)[1:-1]), 0, bins - 1)
        s_hit, s_conf = np.bincount(which, hit, bins), np.bincount(which, conf, bins)
        return float(np.abs(s_hit - s_conf).sum() / len(conf))


def resamples(groups: np.ndarray, rng: np.random.Generator, n: int = B) -> list[np.ndarray]:
    """``n`` index sets: groups (e.g. operators) drawn with replacement, each with all its members."""
    labels = np.unique(groups)
    members = [np.flatnonzero(groups == g) for g in labels]
    return [np.concatenate([members[k] for k in rng.integers(0, len(labels), len(labels))]) for _ in range(n)]


def _ci(samples: np.ndarray) -> list[list[float]]:
    lo, hi = np.percentile(samples, [50 * (1 - LEVEL), 100 - 50 * (1 - LEVEL)], axis=0)
    return np.stack([np.atleast_1d(lo), np.atleast_1d(hi)], -1).tolist()


def intervals(o: Outcomes, sets: list[np.ndarray]) -> dict[str, object]:
    """95 % intervals ``[[lo, hi] per fraction]`` of accuracy and log loss, ``[lo, hi]`` of ECE."""
    acc = np.array([o.take(i).accuracy() for i in sets])
    ll = np.array([o.take(i).log_loss() for i in sets])
    ece = np.array([100.0 * o.take(i).ece() for i in sets])
    values = {
        "Accuracy": o.accuracy().tolist(),
        "Log loss": o.log_loss().tolist(),
        "ECE (%)": 100.0 * o.ece(),
    }
    return {"Accuracy": _ci(acc), "Log loss": _ci(ll), "ECE (%)": _ci(ece)[0], "values": values}


def paired(a: Outcomes, b: Outcomes, sets: list[np.ndarray]) -> dict[str, list]:
    """``a − b`` per fraction: accuracy points and log loss, each with its interval and a verdict for a."""
    d_acc = a.accuracy() - b.accuracy()
    d_ll = a.log_loss() - b.log_loss()
    s_acc = np.array([a.take(i).accuracy() - b.take(i).accuracy() for i in sets])
    s_ll = np.array([a.take(i).log_loss() - b.take(i).log_loss() for i in sets])
    ci_acc, ci_ll = _ci(s_acc), _ci(s_ll)

    def verdict(ci: list[float], higher_is_better: bool) -> str:
        if ci[0] > 0:
            return "win" if higher_is_better else "loss"
        if ci[1] < 0:
            return "loss" if higher_is_better else "win"
        return "tie"

    return {
        "accuracy_diff": d_acc.tolist(), "accuracy_ci": ci_acc,
        "accuracy_verdict": [verdict(c, True) for c in ci_acc],
        "log_loss_diff": d_ll.tolist(), "log_loss_ci": ci_ll,
        "log_loss_verdict": [verdict(c, False) for c in ci_ll],
    }  # fmt: skip
