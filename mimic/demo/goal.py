"""Demo step 3: goal prediction end to end — record pointing → train both objectives → Table V, Figure 10.

Runs the real commands in child processes, as a user would type them:
``mimic record pointing`` (quick: 1 operator, 5 balls reached: 5 training-layout + 15 test-layout
reaches; otherwise the small scale), ``mimic train goal-ioc`` with the trajectory objective, then
with the goal objective started from it (each to its stopping rule or the demo's iteration cap,
which the report states), and ``mimic eval goal-ioc`` under the online protocol, whose report
(Table V with bootstrap intervals, the paired comparison, calibration, Figure 10 and the online
posteriors) becomes the section.
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

from mimic.demo import DemoContext, DemoSection, run_mimic


def run(ctx: DemoContext) -> DemoSection:
    root = ctx.out_dir / "datasets" / "pointing"
    pol = ctx.out_dir / "policies"
    report = ctx.out_dir / "goal-ioc"
    if root.exists():
        shutil.rmtree(root)
    if ctx.quick:
        size, episodes, iters = ["--operators", "1", "--goals-used", "5"], 20, ("60", "40")
    else:
        size, episodes, iters = ["--scale", "small"], 160, ("300", "200")
    rec = run_mimic(
        "record", "pointing", "--root", str(root), "--episodes", str(episodes), "--seed", str(ctx.seed), *size
    )
    common = ["train", "goal-ioc", "--dataset", str(root)]
    run_mimic(*common, "--objective", "trajectory", "--out", str(pol / "goal-traj"), "--traj-iters", iters[0],
              "--overwrite")  # fmt: skip
    run_mimic(*common, "--objective", "goal", "--init", str(pol / "goal-traj"), "--out", str(pol / "goal-goal"),
           "--goal-iters", iters[1], "--overwrite")  # fmt: skip
    out = run_mimic("eval", "goal-ioc", "--dataset", str(root), "--policies", str(pol / "goal-traj"),
                 str(pol / "goal-goal"), "--out", str(report))  # fmt: skip
    md = (report / "report.md").read_text().replace("](figure10.png)", f"]({report.name}/figure10.png)")
    md = md.replace("](online_posteriors_online.png)", f"]({report.name}/online_posteriors_online.png)")
    rec_line = next((ln for ln in rec.splitlines() if ln.startswith("recorded")), "")
    found = re.search(r"accuracy at 60 %: (.*?);", out)
    summary = f"goal-ioc accuracy at 60 %: {found.group(1) if found else '?'}"
    text = (
        f"Simulated Kinect pointing teleoperation ({rec_line.split(' -> ')[0]}); inverse LQR trained by "
        "trajectory likelihood, then by goal likelihood from that optimum; evaluated on the re-hung "
        "(test) ball layout.\n\n" + md
    )
    figures = [Path(report.name) / "figure10.png", Path(report.name) / "online_posteriors_online.png"]
    return DemoSection("Goal prediction (thesis ch. 3)", text, figures, summary)
