"""Demo step 4: mopping from human video end to end — footage → import → tracking + IK → Table VII.

Runs the real commands in child processes, as a user would type them: ``mimic record mop-video``
(quick: 2 demonstrators × scrub × 1 take, short takes at 128×96; otherwise 3 × 4 motions × 2 takes
at the recipe's size), ``mimic import mop-videos`` (blue-sheet sync; the detected vs generated
clapper offsets are reported), ``mimic train mop-tracking``, a short ``mimic train tcn`` +
``mimic train pilqr`` run (2 iterations × 4 rollouts in the quick version; skipped with a note if
it fails), and ``mimic eval mop``, whose report (Table VII, frames, trajectories) becomes the section.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from mimic.data.spec import read_episode_meta
from mimic.demo import DemoContext, DemoSection, run_mimic
from mimic.errors import MimicError


def _recipe(ctx: DemoContext) -> str:
    if ctx.quick:
        return '[mop-video]\ndemonstrators = 2\nmotions = ["scrub"]\ntakes = 1\nwidth = 128\nheight = 96\nrepeats = 1\n'
    return "[mop-video]\ndemonstrators = 3\ntakes = 2\n"


def _sync_lines(root: Path) -> list[str]:
    lines = []
    for m in read_episode_meta(root):
        found = {c: v["clapper_frame"] for c, v in m["sync"].items()}
        gen = m.get("generated_clapper_frames", {})
        lines.append(
            f"| {m['take_id']} | {found['third_person']} / {gen.get('third_person')} | {found['first_person']} / {gen.get('first_person')} |"
        )
    return [
        "| take | clapper frame, third person (found / generated) | first person (found / generated) |",
        "|:---|---:|---:|",
        *lines,
    ]


def _pilqr(ctx: DemoContext, root: Path, pol: Path) -> str:
    """A short TCN + PILQR run; returns a note (empty when it worked)."""
    steps, iters, samples = ("150", "2", "4") if ctx.quick else ("800", "15", "10")
    try:
        run_mimic(
            "train",
            "tcn",
            "--dataset",
            str(root),
            "--out",
            str(pol / "tcn"),
            "--task",
            "scrub",
            "--steps",
            steps,
        )
        run_mimic("train", "pilqr", "--dataset", str(root), "--tcn", str(pol / "tcn"), "--motion", "scrub",
               "--out", str(pol / "pilqr"), "--iterations", iters, "--samples", samples)  # fmt: skip
    except MimicError as e:
        return f"TCN + PILQR was skipped: {e}"
    return ""


def run(ctx: DemoContext) -> DemoSection:
    raw, root, pol, report = (
        ctx.out_dir / "raw-mop",
        ctx.out_dir / "datasets" / "mop-video",
        ctx.out_dir / "policies",
        ctx.out_dir / "mop",
    )
    for p in (raw, root, pol / "pilqr"):
        if p.exists():
            shutil.rmtree(p)
    ctx.out_dir.mkdir(parents=True, exist_ok=True)
    recipe = ctx.out_dir / "mop-video.toml"
    recipe.write_text(_recipe(ctx))
    run_mimic("record", "mop-video", "--raw", str(raw), "--config", str(recipe), "--seed", str(ctx.seed))
    imp = run_mimic(
        "import", "mop-videos", str(raw), "--root", str(root), "--size", "96" if ctx.quick else "128"
    )
    run_mimic(
        "train", "mop-tracking", "--dataset", str(root), "--task", "scrub", "--out", str(pol / "mop-tracking")
    )
    note = _pilqr(ctx, root, pol)
    out = run_mimic("eval", "mop", "--checkpoint", str(pol / "mop-tracking"), "--pilqr", str(pol / "pilqr"), "--out", str(report),
                 "--size", "96" if ctx.quick else "128")  # fmt: skip
    md = (report / "report.md").read_text().split("## Results", 1)[-1]
    for fig in ("frames.png", "trajectories.png", "cosines.png"):
        md = md.replace(f"]({fig})", f"]({report.name}/{fig})")
    extra = json.loads((pol / "mop-tracking" / "config.json").read_text())["extra"]
    imp_line = next((ln for ln in imp.splitlines() if ln.startswith("imported")), "")
    table_line = next((ln for ln in out.splitlines() if ln.startswith("| Method 1")), "")
    text = "\n".join([
        "Simulated demonstrators mop inside the yellow box, filmed by a static third-person and a head-strap "
        f"first-person camera with random start times; {imp_line.split(' -> ')[0]}.", "", *_sync_lines(root), "",
        f"Tracking + IK: MIL tracking error {extra.get('tracking_error_mean_m') or float('nan'):.3f} m against the "
        f"simulation's truth, IK success {extra['ik_success_rate']:.0%}." + (f"\n\n{note}" if note else ""), "", md.strip(),
    ])  # fmt: skip
    figs = [Path(report.name) / f for f in ("frames.png", "trajectories.png", "cosines.png")]
    cells = [c.strip() for c in table_line.split("|")]
    summary = (
        f"Table VII tracking+IK: cosine {cells[2]}, distance {cells[3]} m"
        if len(cells) > 3
        else "Table VII written"
    )
    return DemoSection("Mopping from human video (thesis ch. 4)", text, figs, summary)
