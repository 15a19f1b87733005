"""Goal-prediction metrics of thesis §3.4.7 (Tables V-VI, Figure 10) plus calibration.

Every method yields, per test trajectory, ``log P(g | s_{0:t})`` (T, G) for every prefix. At a
fraction f of a trajectory of T states the prefix ends at ``t = round(f (T−1))`` (at least 1).
The predicted goal is the arg-max (eq. 3.16). Macro precision / recall average the per-class
scores over the classes present (true or predicted; a class never predicted has precision 0).
Expected calibration error (ECE): the arg-max confidences at the fractions are binned in 10
equal bins; ECE = Σ_b (n_b / N) |accuracy_b − confidence_b|.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from sklearn.metrics import precision_score, recall_score

FRACTIONS = (0.2, 0.4, 0.6, 0.8, 1.0)
THESIS_V = {  # thesis Table V accuracy (%) at 20/40/60/80/100 %
    "Nearest goal": [21.4, 28.6, 58.6, 100, 100],
    "Trajectory likelihood": [28.6, 28.6, 64.3, 100, 100],
    "Goal likelihood": [28.6, 35.7, 92.8, 100, 100],
}
THESIS_VI = {
    "Trajectory likelihood": [80.9, 82.5, 84.1, 90.4, 100],
    "Goal likelihood": [81.8, 86.4, 90.1, 100, 100],
}
GRID = np.linspace(0.05, 1.0, 20)  # observed fractions of Figure 10's curves


def prefix_index(T: int, f: float) -> int:
    return max(1, round(f * (T - 1)))


def predictions(logposts: Sequence[np.ndarray], f: float) -> tuple[np.ndarray, np.ndarray]:
    """``(predicted index, confidence)`` at fraction ``f`` of every trajectory."""
    rows = [lp[prefix_index(len(lp), f)] for lp in logposts]
    return np.array([r.argmax() for r in rows]), np.array([np.exp(r.max()) for r in rows])


def table(
    logposts: Sequence[np.ndarray], truth: np.ndarray, classes: Sequence[np.ndarray] | None = None,
    fractions: Sequence[float] = FRACTIONS,
) -> dict[str, list[float]]:  # fmt: skip
    """Accuracy, macro precision, macro recall (%) at each fraction.

    ``classes[i]`` maps trajectory i's goal indices to class labels (default: the indices).
    """
    out: dict[str, list[float]] = {"Accuracy": [], "Macro Prec.": [], "Macro Recall": []}
    for f in fractions:
        pred, _ = predictions(logposts, f)
        if classes is not None:
            y_true = np.array([c[t] for c, t in zip(classes, truth, strict=True)])
            y_pred = np.array([c[p] for c, p in zip(classes, pred, strict=True)])
        else:
            y_true, y_pred = np.asarray(truth), pred
        out["Accuracy"].append(100.0 * float(np.mean(y_true == y_pred)))
        out["Macro Prec."].append(
            100.0 * float(precision_score(y_true, y_pred, average="macro", zero_division=0))
        )
        out["Macro Recall"].append(
            100.0 * float(recall_score(y_true, y_pred, average="macro", zero_division=0))
        )
    return out


def log_loss_curve(logposts: Sequence[np.ndarray], truth: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """Mean ``−log P(true goal | s_{0:t})`` at each fraction of ``grid`` (Figure 10 a, d)."""
    return np.array(
        [
            np.mean([-lp[prefix_index(len(lp), f), g] for lp, g in zip(logposts, truth, strict=True)])
            for f in grid
        ]
    )


def true_goal_probability(logposts: Sequence[np.ndarray], truth: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """Mean ``P(true goal | s_{0:t})`` at each fraction of ``grid``."""
    return np.array(
        [
            np.mean([np.exp(lp[prefix_index(len(lp), f), g]) for lp, g in zip(logposts, truth, strict=True)])
            for f in grid
        ]
    )


def first_fraction(values: np.ndarray, grid: np.ndarray, threshold: float) -> float | None:
    """The first fraction of ``grid`` from which ``values`` stay ≥ ``threshold`` (None: never)."""
    ok = values >= threshold
    for i in range(len(grid)):
        if ok[i:].all():
            return float(grid[i])
    return None


def expected_calibration_error(
    logposts: Sequence[np.ndarray], truth: np.ndarray, fractions: Sequence[float] = FRACTIONS, bins: int = 10
) -> float:
    conf, hit = [], []
    for f in fractions:
        pred, c = predictions(logposts, f)
        conf.append(c)
        hit.append(pred == truth)
    conf_a, hit_a = np.concatenate(conf), np.concatenate(hit).astype(float)
    edges = np.linspace(0, 1, bins + 1)
    which = np.clip(np.digitize(conf_a, edges[1:-1]), 0, bins - 1)
    ece = 0.0
    for b in range(bins):
        m = which == b
        if m.any():
            ece += m.mean() * abs(hit_a[m].mean() - conf_a[m].mean())
    return float(ece)
