"""Markdown tables and PNG figures of the goal-prediction evaluation (Table V/VI, Figure 10).

Figures use the shared Agg helpers of :mod:`mimic.eval.report`; the Table V/VI layout (methods ×
measures × fractions, with the thesis's accuracy rows interleaved) is formatted here.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from mimic.eval.goal_metrics import FRACTIONS, GRID, THESIS_V, THESIS_VI
from mimic.eval.goal_time import time_figure, time_lines
from mimic.eval.report import new_figure, save_figure

COLORS = {"Trajectory likelihood": "black", "Goal likelihood": "tab:green", "Nearest goal": "tab:gray",
          "Logistic regression": "tab:blue", "Goal likelihood (trained known-length)": "tab:olive",
          "Goal likelihood (trained online)": "tab:olive"}  # fmt: skip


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


PROTOCOL_TEXT = {
    "online": "online protocol: every method sees only the prefix; the inverse-LQR models marginalise "
    "the unknown length with their training-length prior",
    "known-length": "known-length protocol (the thesis's): the inverse-LQR models are given each test "
    "trajectory's true length; the baselines see only the prefix",
}


def online_figure(ev: Any, out: Path) -> Path | None:
    """Online posteriors along one test trajectory per operator (rows) and IOC model (columns)."""

    models = [n for n in ("Trajectory likelihood", "Goal likelihood") if ev.examples and n in ev.examples[0]]
    if not models:
        return None
    rows = len(ev.examples)
    fig, axes = new_figure(rows, len(models), size_in=(4.2 * len(models), 2.6 * rows))
    for r, ex in enumerate(ev.examples):
        for c, name in enumerate(models):
            ax, p = axes[r, c], np.asarray(ex[name])
            t = np.linspace(0, 100, len(p))
            for g in range(p.shape[1]):
                true = g == ex["goal"]
                ax.plot(t, p[:, g], lw=2.5 if true else 0.8, color="tab:green" if true else None)
            ax.set(ylim=(0, 1), title=f"operator {ex['operator']}: {name} (true goal bold)")
            ax.set_ylabel("P(goal | prefix)")
            ax.set_xlabel("% of trajectory")
    return save_figure(fig, out / f"online_posteriors_{ev.protocol}.png")


def interval_lines(ev: Any) -> list[str]:
    fr = " | ".join(f"{int(f * 100)} %" for f in FRACTIONS)
    lines = [f"Bootstrap 95 % intervals over the {ev.n_test} test trajectories"
             + (f" (second line: over the {ev.n_operators} operators)" if ev.operator_intervals else "") + ":",
             "", f"| Method | Measure | {fr} | ECE (%) |", "|" + "---|" * (3 + len(FRACTIONS))]  # fmt: skip
    for name, iv in ev.intervals.items():
        acc, ll = iv["values"]["Accuracy"], iv["values"]["Log loss"]
        for k, (src, label) in enumerate(
            ((iv, "trajectories"), (ev.operator_intervals.get(name), "operators"))
        ):
            if src is None:
                continue
            a = " | ".join(
                f"{v:.1f} [{lo:.1f}, {hi:.1f}]" for v, (lo, hi) in zip(acc, src["Accuracy"], strict=True)
            )
            e = src["ECE (%)"]
            lines.append(f"| {name if k == 0 else ''} | accuracy ({label}) | {a} | {iv['values']['ECE (%)']:.1f} "
                         f"[{e[0]:.1f}, {e[1]:.1f}] |")  # fmt: skip
            lo_hi = " | ".join(
                f"{v:.2f} [{lo:.2f}, {hi:.2f}]" for v, (lo, hi) in zip(ll, src["Log loss"], strict=True)
            )
            lines.append(f"| | log loss ({label}) | {lo_hi} | |")
    return lines


def paired_lines(ev: Any) -> list[str]:
    if not ev.paired:
        return []
    p = ev.paired
    fr = " | ".join(f"{int(f * 100)} %" for f in FRACTIONS)
    acc = " | ".join(f"{d:+.1f} [{lo:+.1f}, {hi:+.1f}] **{v}**" for d, (lo, hi), v in
                     zip(p["accuracy_diff"], p["accuracy_ci"], p["accuracy_verdict"], strict=True))  # fmt: skip
    ll = " | ".join(f"{d:+.3f} [{lo:+.3f}, {hi:+.3f}] **{v}**" for d, (lo, hi), v in
                    zip(p["log_loss_diff"], p["log_loss_ci"], p["log_loss_verdict"], strict=True))  # fmt: skip
    return ["Goal − trajectory likelihood, paired over the same test trajectories (95 % interval; win/loss "
            "only when the interval excludes 0):", "", f"| Measure | {fr} |", "|" + "---|" * (1 + len(FRACTIONS)),
            f"| accuracy (points) | {acc} |", f"| log loss (nats, lower is better) | {ll} |"]  # fmt: skip


def training_lines(ev: Any) -> list[str]:
    if not ev.training:
        return []
    lines = ["| Model | stage | optimizer | iterations (cap) | converged | final J | protocol note |",
             "|---|---|---|---|---|---|---|"]  # fmt: skip
    for name, t in ev.training.items():
        for k, (obj, st) in enumerate(t["stages"].items()):
            conv = (
                "yes"
                if st.get("converged")
                else "**no: hit the cap**"
                if st.get("converged") is False
                else "?"
            )
            fj = st.get("final_objective")
            lines.append(f"| {name if k == 0 else ''} | {obj} | {st.get('optimizer')} | {st.get('iters')} "
                         f"({st.get('cap')}) | {conv} | {'' if fj is None else f'{fj:.4f}'} | "
                         f"{t['note'] if k == len(t['stages']) - 1 else ''} |")  # fmt: skip
    return lines


def write_report(ev: Any, out: Path) -> str:

    out.mkdir(parents=True, exist_ok=True)
    fig = figure10(ev, out)
    online_fig = online_figure(ev, out)
    pointing = ev.kind == "pointing"
    title = "Table V (pointing test layout)" if pointing else "Table VI (CAD-120-format data)"
    lines = [
        f"### {title}: {ev.n_test} test trajectories, {ev.n_train} training trajectories",
        "",
        f"**{PROTOCOL_TEXT.get(ev.protocol, ev.protocol)}.** With {ev.n_test} test trajectories one trajectory "
        f"is {100 / max(ev.n_test, 1):.1f} accuracy points.",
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
    lines += ["", *interval_lines(ev), "", *paired_lines(ev), "", *time_lines(ev.time_from_onset)]
    lines += ["", *training_lines(ev), "", f"![Figure 10]({fig.name})", ""]
    time_fig = time_figure(ev.time_from_onset, out, COLORS)
    if time_fig is not None:
        lines += [f"![accuracy against time from movement onset]({time_fig.name})", ""]
    if online_fig is not None:
        lines += [f"![online posteriors, one test trajectory per operator]({online_fig.name})", ""]
    md = "\n".join(lines)
    (out / "report.md").write_text(md)
    return md
