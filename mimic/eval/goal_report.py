"""Markdown tables and PNG figures of the goal-prediction evaluation (Table V/VI, Figure 10).

Figures use the shared Agg helpers of :mod:`mimic.eval.report`; the Table V/VI layout (methods ×
measures × fractions, with the thesis's accuracy rows interleaved) is formatted here.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from mimic.eval.goal_metrics import FRACTIONS

COLORS = {"Trajectory likelihood": "black", "Goal likelihood": "tab:green", "Nearest goal": "tab:gray",
          "Logistic regression": "tab:blue"}  # fmt: skip


def markdown_table(
    tables: dict[str, dict[str, list[float]]], thesis: dict[str, list[float]] | None = None
) -> str:
    head = "| Method | Measure | " + " | ".join(f"{int(f * 100)} %" for f in FRACTIONS) + " |"
    lines = [head, "|" + "---|" * (2 + len(FRACTIONS))]
    for name, rows in tables.items():
        for k, (measure, vals) in enumerate(rows.items()):
            lines.append(
                f"| {name if k == 0 else ''} | {measure} | " + " | ".join(f"{v:.1f}" for v in vals) + " |"
            )
        if thesis and name in thesis:
            lines.append("| | *thesis accuracy* | " + " | ".join(f"*{v:.1f}*" for v in thesis[name]) + " |")
    return "\n".join(lines)


def figure10(ev: Any, out: Path) -> Path:
    from mimic.eval.goal import GRID
    from mimic.eval.report import new_figure, save_figure

    models = [n for n in ("Trajectory likelihood", "Goal likelihood") if n in ev.log_loss]
    n_panels = 1 + (len(models) if ev.kind == "pointing" else 0)
    fig, axes = new_figure(1, n_panels, size_in=(4.2 * n_panels, 3.4))
    ax = axes[0, 0]
    for name, curve in ev.log_loss.items():
        # the nearest goal is a hard 0/1 prediction: its log loss (≈ 13 nats when wrong) hides the others
        if name == "Nearest goal":
            continue
        ax.plot(GRID * 100, curve, label=name, color=COLORS.get(name), lw=2 if name in models else 1)
    ax.set(
        xlabel="% of trajectory",
        ylabel="log loss of the true goal",
        title="(a)" if ev.kind == "pointing" else "(d)",
    )
    ax.legend(fontsize=7)
    for k, name in enumerate(models if ev.kind == "pointing" else []):
        ax = axes[0, 1 + k]
        p = np.asarray(ev.example[name])
        t = np.linspace(0, 100, len(p))
        for g in range(p.shape[1]):
            true = g == ev.example["goal"]
            ax.plot(t, p[:, g], lw=2.5 if true else 0.9, label=f"goal {g}" + (" (true)" if true else ""))
        ax.set(xlabel="% of trajectory", ylabel="P(goal | prefix)", ylim=(0, 1), title=f"({'bc'[k]}) {name}")
        ax.legend(fontsize=6, ncol=2)
    return save_figure(fig, out / ("figure10.png" if ev.kind == "pointing" else "figure10d.png"))


def write_report(ev: Any, out: Path) -> str:
    from mimic.eval.goal import THESIS_V, THESIS_VI

    out.mkdir(parents=True, exist_ok=True)
    fig = figure10(ev, out)
    pointing = ev.kind == "pointing"
    title = "Table V (pointing test layout)" if pointing else "Table VI (CAD-120-format data)"
    lines = [
        f"### {title}: {ev.n_test} test trajectories, {ev.n_train} training trajectories",
        "",
        markdown_table(ev.tables, THESIS_V if pointing else THESIS_VI),
        "",
        "| Method | ECE (%) | mean P(true goal) ≥ 0.5 from | log loss at 20 / 60 % |",
        "|---|---|---|---|",
    ]
    for name in ev.tables:
        r50 = ev.reach_50[name]
        ll = ev.log_loss[name]
        lines.append(
            f"| {name} | {100 * ev.ece[name]:.1f} | {'never' if r50 is None else f'{100 * r50:.0f} %'} | "
            f"{ll[3]:.2f} / {ll[11]:.2f} |"
        )
    lines += ["", f"![Figure 10]({fig.name})", ""]
    md = "\n".join(lines)
    (out / "report.md").write_text(md)
    return md
