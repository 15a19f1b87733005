"""Demo step 1: record a small ``baxter-motion`` dataset, validate it, replay it dynamically.

The step runs the real ``mimic`` commands in child processes, exactly as a user would type them
(``mimic record`` → ``mimic dataset validate`` → ``mimic replay --mode dynamic`` per episode), so
each leaves its own run folder (rerun ``.rrd`` + ``.mcap`` + ``run.json``); the section reports the
per-episode divergence figures read back from the replays' ``run.json`` summaries.
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path
from typing import Any

from mimic.demo import DemoContext, DemoSection, run_mimic
from mimic.runlog import read_manifest

CAMERA = "frontview"


def _mimic(*args: str) -> tuple[str, Path | None]:
    """Run ``mimic ARGS`` in a child process; return its stdout and the run folder it printed."""
    stdout = run_mimic(*args, ok_codes=(0, 1))  # 1 = a replay past its threshold: reported, not a crash
    found = re.findall(r"run log (\S+)", stdout)
    return stdout, Path(found[-1]) if found else None


def _summary(run_dir: Path | None) -> dict[str, Any]:
    return read_manifest(run_dir)["summary"] if run_dir else {}


def run(ctx: DemoContext) -> DemoSection:
    episodes, seconds = (2, 5.0) if ctx.quick else (5, 15.0)
    root = ctx.out_dir / "datasets" / "baxter-motion"
    rec_args = [
        "record",
        "baxter-motion",
        "--root",
        str(root),
        "--episodes",
        str(episodes),
        "--seed",
        str(ctx.seed),
        "--episode-seconds",
        str(seconds),
        "--camera",
        CAMERA,
    ]
    if root.exists():
        shutil.rmtree(root)
    _, rec_run = _mimic(*rec_args)
    val_out, _ = _mimic("dataset", "validate", str(root))
    rows, runs = [], [("record", rec_run)]
    for k in range(episodes):
        _, rep_run = _mimic("replay", str(root), "--episode", str(k), "--mode", "dynamic", "--camera", CAMERA)
        s = _summary(rep_run)
        runs.append((f"replay episode {k}", rep_run))
        rows.append(
            f"| {k} | {s.get('frames')} | {s.get('joint_rms_rad_max', float('nan')):.3g} | "
            f"{s.get('joint_rms_rad_mean', float('nan')):.3g} | {s.get('eef_mm_max', float('nan')):.3g} | "
            f"{s.get('eef_mm_mean', float('nan')):.3g} | {'yes' if s.get('passed') else 'NO'} |"
        )
    md = [
        f"Recorded {episodes} episodes of {seconds:.0f} s of smooth random joint-space motion of both Baxter arms "
        f"through the simulator (20 Hz joint-position control, camera `{CAMERA}` at 128x128), validated the "
        "dataset and replayed every episode dynamically from its recorded initial state.",
        "",
        f"`mimic {' '.join(rec_args)}`",
        "",
        f"Validation: {val_out.strip().splitlines()[-1] if val_out.strip() else '(no output)'}",
        "",
        "| episode | frames | joint RMS max (rad) | joint RMS mean (rad) | end effector max (mm) | mean (mm) | within threshold |",
        "|---|---|---|---|---|---|---|",
        *rows,
        "",
        "Dynamic replay on the same model and MuJoCo build is deterministic; what remains is the float32 "
        "storage of the recorded states. Thresholds: 0.01 rad joint RMS, 10 mm end effector.",
        "",
        "Run logs (open with `mimic view DIR`):",
        "",
        *[f"- {what}: `{path}`" for what, path in runs],
    ]
    return DemoSection(
        title="Foundation: record, validate, replay",
        markdown="\n".join(md),
        summary=f"{episodes} episodes recorded and replayed; run logs in {runs[-1][1].parent if runs[-1][1] else '?'}",
    )
