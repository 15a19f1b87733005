"""Tables I–III and Figure 7 of thesis ch. 2 from measured results, with the thesis's figures beside them."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from mimic.eval.correspondence_metrics import QUAT_COMPONENTS, align_hemisphere
from mimic.eval.report import markdown_table, new_figure, save_figure, write_report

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
SUFFIXES = {
    "-2c-joint": "both controllers → joints, the thesis's layout",
    "-2c-task": "both controllers → hand pose + IK",
    "-hybrid": "own controller → hand pose + IK, learned posture",
    "-joint": "own controller → joints",
}
BASELINE_LABELS = {
    "ik-calibrated": "IK, body from the operator's calibration",
    "ik-average": "IK, fixed average body",
    "oracle": "IK, true body (oracle)",
}


def split_row(name: str) -> tuple[str, str]:
    """``(family, suffix)`` of a row label (suffix "" for the default layout; options like ``-cal`` kept)."""
    for suf in SUFFIXES:
        if suf in name:
            fam, rest = name.split(suf, 1)
            return fam, suf + rest
    for fam in sorted(LABELS, key=len, reverse=True):
        if name.startswith(fam):
            return fam, name[len(fam) :]
    return name, ""


def row_label(name: str) -> str:
    """A readable row name: ``Linear Regression (own controller → hand pose + IK)`` etc."""
    if name in BASELINE_LABELS:
        return BASELINE_LABELS[name]
    fam, suf = split_row(name)
    opts = suf
    desc = "own controller → hand pose + IK"
    for k, v in SUFFIXES.items():
        if suf.startswith(k):
            desc, opts = v, suf[len(k) :]
    return f"{LABELS.get(fam, fam)} ({desc}{', ' + opts.strip('-') if opts else ''})"


def thesis_key(name: str) -> str | None:
    """The thesis's figure for a row: its family's, on the thesis's layout only (``<family>-2c-joint``)."""
    fam, suf = split_row(name)
    return fam if suf == "-2c-joint" else None


FIGURE_ROWS = ("linear", "mlp", "linear-2c-joint", "mlp-2c-joint")  # Figure 7: defaults and the thesis's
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
        th = THESIS_T1.get(thesis_key(model) or "")
        rows.append(
            [
                row_label(model),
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
            f"{row_label(r['a'])} − {row_label(r['b'])}",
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
            row_label(m),
            by.get("left", float("nan")),
            by.get("right", float("nan")),
            THESIS_T2.get(thesis_key(m) or "", float("nan")),
        ]
        for m, by in dist.items()
    ]
    return markdown_table(["Model", "Left arm (m)", "Right arm (m)", "thesis (m)"], rows)


def table3(cos: dict[str, dict[str, dict[str, float]]], arm: str) -> str:
    """``cos[model][arm][component]`` → one markdown table for ``arm`` (components as rows, thesis beside)."""
    models = [m for m in cos if arm in cos[m]]
    th = [m for m in models if thesis_key(m) in THESIS_T3]
    head = ["", *[row_label(m) for m in models], *[f"thesis {LABELS[str(thesis_key(m))]}" for m in th]]
    rows = []
    for k, c in enumerate(QUAT_COMPONENTS):
        rows.append(
            [
                f"{c}_r",
                *[cos[m][arm][c] for m in models],
                *[THESIS_T3[str(thesis_key(m))][k] for m in th],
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
            a.plot(t, e[:, k], lw=0.9, label=row_label(model))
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


def _interval(xs: list[float]) -> str:
    """Mean [Student-t 95 % interval] over folds (the mean alone for one fold)."""
    from scipy.stats import t as student_t

    x = np.asarray(xs, dtype=float)
    if len(x) == 0:
        return "n/a"
    if len(x) == 1:
        return f"{x[0]:.4f}"
    h = float(student_t.ppf(0.975, len(x) - 1) * x.std(ddof=1) / np.sqrt(len(x)))
    return f"{x.mean():.4f} [{x.mean() - h:.4f}, {x.mean() + h:.4f}]"


def fold_table(folds: dict[str, dict[str, dict[str, list[float]]]]) -> str:
    """``folds[row][arm]`` → per-fold joint RMSE, hand distance and mean quaternion cosine, each as the
    mean and Student-t 95 % interval over the LOOCV folds."""
    rows = []
    for name, by_arm in folds.items():
        for arm, f in by_arm.items():
            rows.append([row_label(name), arm, _interval(f["rmse"]), _interval(f["eef_m"]),
                         _interval(f["cos"]), len(f["rmse"])])  # fmt: skip
    head = ["Row", "Arm", "Table I: joint RMSE (rad)", "Table II: hand distance (m)",
            "Table III: mean quaternion cosine", "folds"]  # fmt: skip
    return (
        "Each fold tests one training demonstrator left out; mean [95 % interval] over folds. Rows: "
        "`<family>` = own controller → hand pose + comfortable-posture IK, `-hybrid` = with the "
        "joint-space model as posture prior, `-joint` = own controller → joints, `-2c-joint` = both "
        "controllers → joints (the thesis); ik-calibrated / ik-average = IK on the body from the "
        "operator's calibration / a fixed average body; oracle = IK on the true body.\n\n"
        + markdown_table(head, rows)
    )


def control_table(control: dict[str, dict[str, dict[str, float]]]) -> str:
    """``control[row][arm]`` (:class:`~mimic.eval.correspondence_control.Controllability` fields) → markdown."""
    rows = [
        [row_label(n), arm, c["sigma_min_median"], c["sigma_min_p10"], 100 * c["nonpositive_eig_share"],
         c["other_gain_median"], 100 * c["jitter_own_m"], 100 * c["jitter_other_m"], 100 * c["offset_m"]]
        for n, by in control.items() for arm, c in by.items()
    ]  # fmt: skip
    head = ["Row", "Arm", "σ_min median (m/m)", "σ_min p10", "Re λ ≤ 0 (%)", "other-hand gain (m/m)",
            "jitter, own hand (cm)", "jitter, other hand (cm)", "offset from calibrated IK (cm)"]  # fmt: skip
    return (
        "Through the whole model (IK and FK included), over the withheld demonstrator's hand range: "
        "the smallest singular value of ∂gripper/∂hand, the share of points with an eigenvalue of "
        "non-positive real part, the gripper's motion per metre of the *other* controller, the RMS "
        "gripper motion while a resting hand drifts (OU, 1.5 cm, 2 s) on the controlling or the "
        "other controller, and the mean distance from IK on the calibrated body.\n\n"
        + markdown_table(head, rows, floatfmt=".3f")
    )


def select_table(r: dict[str, Any]) -> str:
    """The selection rule's criterion values per candidate (:mod:`mimic.eval.correspondence_select`)."""
    rows = [
        [c["candidate"], c["hand_err_m"], c["sigma_min_median"], 100 * c["nonpositive_share"],
         "yes" if c["feasible"] else "no", "**chosen**" if c["chosen"] else ""]
        for c in r["rows"]
    ]  # fmt: skip
    head = ["Candidate", "hand error (m)", "σ_min median (m/m)", "Re λ ≤ 0 (%)", "meets the floor", ""]
    return (
        f"Leave-one-demonstrator-out over the training demonstrators {r['train']} (withheld "
        f"demonstrator {r['withheld']} never used). Chosen: {r['chosen']}.\n\n"
        + markdown_table(head, rows, floatfmt=".3f")
    )


def jsonable(v: Any) -> Any:
    if isinstance(v, dict):
        return {str(k): jsonable(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    return v


def write_outputs(res: dict[str, Any], out: Path, how: str) -> tuple[Path, list[Path]]:
    """report.md, results.json and one Figure-7 PNG per arm."""
    off = res["offline"]
    sections = [("Table I: joint RMSE", table1(res["t1"], how))]
    arms_t1 = sorted({a for by in res["t1"].values() for a, v in by.items() if len(v) > 1})
    paired = {arm: paired_differences(res["t1"], arm) for arm in arms_t1}
    for arm, rows in paired.items():
        sections.append(
            (
                f"Table I, paired differences per fold ({arm} arm)",
                "Per-fold RMSE differences (same test demonstrators), mean and Student-t 95 % interval; "
                "'within noise' when the interval contains 0.\n\n" + paired_table(rows),
            )
        )
    t23 = list(off)  # every measured row (--models picks the families)
    sections.append(
        (
            "Table II: end-effector distance (withheld demonstrator)",
            table2({m: {a: off[m][a]["eef_m"] for a in off[m]} for m in t23}),
        )
    )
    if res.get("folds"):
        sections.append(("Tables I–III per fold, 95 % intervals", fold_table(res["folds"])))
    if res.get("control"):
        sections.append(
            ("Controllability (withheld demonstrator's hand range)", control_table(res["control"]))
        )
    figures = []
    for arm, w in res["withheld"].items():
        cos = {m: {arm: off[m][arm]["cos"]} for m in t23 if arm in off[m]}
        sections.append((f"Table III: quaternion cosine similarity ({arm} arm)", table3(cos, arm)))
        fig_models = {m: off[m][arm]["eef_pred"] for m in FIGURE_ROWS if m in off and arm in off[m]}
        path = figure7(
            arm,
            w["eef_true"],
            fig_models or {m: off[m][arm]["eef_pred"] for m in t23 if arm in off[m]},
            out / f"figure7_{arm}.png",
        )
        figures.append(path)
        sections.append((f"Figure 7 ({arm} arm)", f"![Figure 7 {arm}]({path.name})"))
    info = {
        f"{arm} arm": {k: v for k, v in w.items() if k != "eef_true"} for arm, w in res["withheld"].items()
    }
    sections.append(("How these were measured", notes(info | {"models": jsonable(res["info"])})))
    report = write_report(out, "Vive → Baxter correspondence (thesis ch. 2, simulated)", sections)
    doc = {
        "t1": res["t1"],
        "t1_paired": paired,
        "folds": res.get("folds", {}),
        "control": res.get("control", {}),
        "lags": res.get("lags", {}),
        "offline": {
            m: {a: {k: v for k, v in r.items() if k != "eef_pred"} for a, r in by.items()}
            for m, by in off.items()
        },
        "withheld": jsonable(info),
        "info": jsonable(res["info"]),
    }
    (out / "results.json").write_text(json.dumps(jsonable(doc), indent=2))
    return report, figures
