"""Tables I–III and Figure 7 of thesis ch. 2 from measured results, with the thesis's figures beside them."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from mimic.eval.correspondence_metrics import QUAT_COMPONENTS, align_hemisphere
from mimic.eval.report import markdown_table, new_figure, save_figure

LABELS = {
    "linear": "Linear Regression",
    "kernel-poly2": "Kernel Regression (Poly=2)",
    "kernel-rbf": "Kernel Regression (RBF)",
    "svr-poly2": "SVR (Poly=2)",
    "svr-poly3": "SVR (Poly=3)",
    "svr-rbf": "SVR (RBF)",
    "mlp": "Deep Network",
    "true-ik": "True IK (map + IK, no lag)",
}
# Thesis Tables I–III (left, right arm; Table II/III: right-arm offline experiment).
THESIS_T1 = {
    "linear": (0.6430, 0.6699),
    "kernel-poly2": (0.5808, 0.5840),
    "kernel-rbf": (0.5788, 0.6196),
    "svr-poly2": (0.6019, 0.4863),
    "svr-poly3": (0.5716, 0.4758),
    "svr-rbf": (0.4944, 0.4567),
    "mlp": (0.0735, 0.0659),
}
THESIS_T2 = {"linear": 0.3414, "svr-rbf": 0.2173, "mlp": 0.0267}
THESIS_T3 = {
    "linear": (0.467, 0.863, 0.560, 0.160),
    "svr-rbf": (0.628, 0.876, 0.785, 0.428),
    "mlp": (0.986, 0.976, 0.985, 0.959),
}


def _fmt(xs: list[float]) -> str:
    if not xs:
        return "n/a"
    return f"{np.mean(xs):.4f} ± {np.std(xs):.4f}" if len(xs) > 1 else f"{xs[0]:.4f}"


def table1(rmse: dict[str, dict[str, list[float]]], how: str) -> str:
    """``rmse[model][arm]`` → RMSE values (one per fold) → markdown (mean ± sd, thesis beside)."""
    rows = []
    for model, by_arm in rmse.items():
        th = THESIS_T1.get(model)
        rows.append(
            [
                LABELS.get(model, model),
                _fmt(by_arm.get("left", [])),
                _fmt(by_arm.get("right", [])),
                f"{th[0]:.4f}" if th else "",
                f"{th[1]:.4f}" if th else "",
            ]
        )
    head = ["Model", "Left arm (rad)", "Right arm (rad)", "thesis left", "thesis right"]
    return f"Test RMSE of the joint angles ({how}).\n\n" + markdown_table(head, rows)


def paired_differences(rmse: dict[str, dict[str, list[float]]], arm: str) -> list[dict[str, Any]]:
    """Per-fold paired differences of Table I's RMSE for every pair of models on ``arm``.

    The folds are the same test demonstrators for every model, so ``d_k = RMSE_A,k − RMSE_B,k`` is
    paired; its mean with the Student-t 95 % interval ``d̄ ± t_{0.975, K−1} · s_d / √K`` over the K
    folds says whether A and B differ beyond the fold-to-fold noise (the interval contains 0: within
    noise). Pairs with fewer than two folds get no interval.
    """
    from scipy.stats import t as student_t

    models = [m for m in rmse if len(rmse[m].get(arm, [])) > 0]
    out = []
    for i, a in enumerate(models):
        for b in models[i + 1 :]:
            d = np.asarray(rmse[a][arm]) - np.asarray(rmse[b][arm])
            k = len(d)
            if k != len(rmse[b][arm]):
                continue
            mean = float(d.mean())
            half = float(student_t.ppf(0.975, k - 1) * d.std(ddof=1) / np.sqrt(k)) if k > 1 else float("nan")
            lo, hi = mean - half, mean + half
            verdict = (
                "n/a (1 fold)"
                if k < 2
                else "within noise"
                if lo <= 0.0 <= hi
                else f"{a if mean < 0 else b} lower"
            )
            out.append({"a": a, "b": b, "folds": k, "mean": mean, "lo": lo, "hi": hi, "verdict": verdict})
    return out


def paired_table(rows: list[dict[str, Any]]) -> str:
    """Markdown of :func:`paired_differences`."""
    body = [
        [
            f"{LABELS.get(r['a'], r['a'])} − {LABELS.get(r['b'], r['b'])}",
            r["folds"],
            f"{r['mean']:+.4f}",
            f"[{r['lo']:+.4f}, {r['hi']:+.4f}]" if np.isfinite(r["lo"]) else "n/a",
            r["verdict"],
        ]
        for r in rows
    ]
    return markdown_table(["A − B", "folds", "mean (rad)", "95 % CI (t)", "verdict"], body)


def table2(dist: dict[str, dict[str, float]]) -> str:
    """``dist[model][arm]`` (m) → markdown."""
    rows = [
        [
            LABELS.get(m, m),
            by.get("left", float("nan")),
            by.get("right", float("nan")),
            THESIS_T2.get(m, float("nan")),
        ]
        for m, by in dist.items()
    ]
    return markdown_table(["Model", "Left arm (m)", "Right arm (m)", "thesis (m)"], rows)


def table3(cos: dict[str, dict[str, dict[str, float]]], arm: str) -> str:
    """``cos[model][arm][component]`` → one markdown table for ``arm`` (components as rows, thesis beside)."""
    models = [m for m in cos if arm in cos[m]]
    head = [
        "",
        *[LABELS.get(m, m) for m in models],
        *[f"thesis {LABELS[m]}" for m in models if m in THESIS_T3],
    ]
    rows = []
    for k, c in enumerate(QUAT_COMPONENTS):
        rows.append(
            [
                f"{c}_r",
                *[cos[m][arm][c] for m in models],
                *[THESIS_T3[m][k] for m in models if m in THESIS_T3],
            ]
        )
    return markdown_table(head, rows, floatfmt=".3f")


def figure7(
    arm: str, eef_true: np.ndarray, preds: dict[str, np.ndarray], path: Path, fps: float = 40.0
) -> Path:
    """End-effector x y z and quaternion x y z w over time: ground truth vs each model (Figure 7)."""

    fig, ax = new_figure(2, 4, size_in=(15.0, 6.5))
    t = np.arange(len(eef_true)) / fps
    names = ["x_t (m)", "y_t (m)", "z_t (m)", "x_r", "y_r", "z_r", "w_r"]
    for k, name in enumerate(names):
        a = ax.flat[k]
        a.plot(t, eef_true[:, k], color="black", lw=1.2, label="ground truth")
        for model, eef in preds.items():
            e = eef.copy()
            e[:, 3:] = align_hemisphere(e[:, 3:], eef_true[:, 3:])
            a.plot(t, e[:, k], lw=0.9, label=LABELS.get(model, model))
        a.set_title(name)
        a.set_xlabel("time (s)")
    ax.flat[7].axis("off")
    ax.flat[0].legend(loc="best", fontsize=8)
    fig.suptitle(f"Figure 7 ({arm} arm, withheld demonstrator): Baxter end effector, ground truth vs models")
    return save_figure(fig, path)


def notes(info: dict[str, Any]) -> str:
    """How the numbers were made (data sizes, subsampling, MLP convergence)."""
    lines = [f"- {k}: {v}" for k, v in info.items()]
    return "\n".join(lines)
