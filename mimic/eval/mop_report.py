"""The Table VII report: the table, side-by-side frames, mop trajectories, per-frame cosines."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from mimic.eval.report import new_figure, save_figure, write_report


def side_by_side(results: dict[str, Any], ctx: dict[str, Any], path: Path, n: int = 5) -> Path:
    """Rows: human third-person, then each method's robot third-person, at ``n`` instants."""
    T = len(ctx["frames"])
    rows = [("human", ctx["frames"], np.arange(T))]
    rows += [
        (m, r["run"].frames, r["human_index"])
        for m, r in results.items()
        if r and r["human_episode"] == ctx["episode"]
    ]
    idx = np.linspace(0, min(T, *(hi[-1] + 1 for _, _, hi in rows)) - 1, n).astype(int)
    fig, axes = new_figure(len(rows), n, size_in=(2.0 * n, 2.1 * len(rows)))
    for i, (name, frames, human_index) in enumerate(rows):
        for j, t in enumerate(idx):
            ax = axes[i][j]
            ax.imshow(
                frames[int(np.argmin(np.abs(human_index - t)))]
            )  # the robot frame paired with human frame t
            ax.set_xticks([])
            ax.set_yticks([])
            if i == 0:
                ax.set_title(f"t = {t / ctx['fps']:.1f} s", fontsize=8)
            if j == 0:
                ax.set_ylabel(name, fontsize=8)
    return save_figure(fig, path)


def trajectories(results: dict[str, Any], ctx: dict[str, Any], path: Path) -> Path:
    """Mop paths in the box (u, v) and over time, human (tracked, true) vs robots (simulated)."""
    fig, axes = new_figure(1, 3, size_in=(13.0, 4.0))
    th = np.arange(len(ctx["human_uv"])) / ctx["fps"]
    series = [("human (tracked)", th, ctx["human_uv"], "k-"), ("human (true)", th, ctx["truth_uv"], "k:")]
    series += [
        (f"robot: {m}", r["human_index"] / ctx["fps"], r["robot_uv"], "-") for m, r in results.items() if r
    ]
    for label, t, uv, style in series:
        if not np.isfinite(uv).all():
            continue
        n = min(len(t), len(uv))
        axes[0][0].plot(uv[:n, 1], uv[:n, 0], style, label=label, lw=1)
        axes[0][1].plot(t[:n], uv[:n, 0], style, label=label, lw=1)
        axes[0][2].plot(t[:n], uv[:n, 1], style, label=label, lw=1)
    axes[0][0].set(
        xlabel="v (m, left +)",
        ylabel="u (m, forward)",
        title="mop path in the box",
        xlim=(0.61, -0.61),
        ylim=(0, 0.9144),
    )
    axes[0][0].set_aspect("equal")
    axes[0][1].set(xlabel="t (s)", ylabel="u (m)", title="forward")
    axes[0][2].set(xlabel="t (s)", ylabel="v (m)", title="sideways")
    axes[0][0].legend(fontsize=7)
    return save_figure(fig, path)


def cosines(results: dict[str, Any], ctx: dict[str, Any], path: Path) -> Path:
    fig, axes = new_figure(1, 1, size_in=(8.0, 3.0))
    for m, r in results.items():
        if r:
            c = r["scores"].per_frame_cos
            axes[0][0].plot(r["human_index"][1 : len(c) + 1] / ctx["fps"], c, ".", ms=2, label=m)
    axes[0][0].set(
        xlabel="t (s)",
        ylabel="cosine of mean flows",
        ylim=(-1.05, 1.05),
        title="per-frame flow cosine (moving frames)",
    )
    axes[0][0].legend(fontsize=7)
    return save_figure(fig, path)


def write_mop_report(out: Path, results: dict[str, Any], ctx: dict[str, Any], table_md: str) -> Path:
    out = Path(out)
    figs = [
        side_by_side(results, ctx, out / "frames.png"),
        trajectories(results, ctx, out / "trajectories.png"),
        cosines(results, ctx, out / "cosines.png"),
    ]
    lines = [
        f"Demonstration: episode {ctx['episode']} ({ctx['task']}) of `{ctx['dataset']}`, {len(ctx['frames'])} frames at {ctx['fps']} fps.",
        "",
        table_md,
        "",
        "Cosine: Farneback flow inside the yellow box (both videos warped to the box's orthographic view), "
        "mean vector per frame, cosine human vs robot averaged over frames where both move. Distance: mean "
        "‖human mop (tracked) − robot mop (simulated)‖ in the box plane. Thesis figures are from a real UR10e.",
    ]
    for m, r in results.items():
        if r:
            s = r["scores"]
            force = float(np.mean(r["run"].contact_n))
            force_s = f"; mean pad contact force {force:.1f} N" if np.isfinite(force) else ""
            lines.append(f"- {m}: cosine over {s.cosine_frames} moving frames{force_s}.")
    lines += ["", *[f"![{p.stem}]({p.name})" for p in figs]]
    scores = {
        m: {"cosine": r["scores"].cosine, "distance_m": r["scores"].distance_m,
            "distance_truth_m": r["scores"].distance_truth_m, "cosine_frames": r["scores"].cosine_frames,
            "human_episode": int(r["human_episode"])}
        for m, r in results.items() if r
    }  # fmt: skip
    out.mkdir(parents=True, exist_ok=True)
    doc = {
        "episode": int(ctx["episode"]),
        "task": ctx["task"],
        "dataset": str(ctx["dataset"]),
        "methods": scores,
    }
    (out / "results.json").write_text(json.dumps(doc, indent=1))
    return write_report(
        out, "Table VII: robot mopping vs the human demonstration", [("Results", "\n".join(lines))]
    )
