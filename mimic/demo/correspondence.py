"""Demo step 2: Vive → Baxter correspondence end to end (thesis ch. 2), a few minutes on 2 cores.

record ``vive-baxter`` (small) → the offline protocol for linear regression, SVR-RBF and the MLP
(Tables I–III, Figure 7; LOOCV folds capped) → train the MLP on all but the withheld demonstrator →
one pick-and-place teleoperation trial each with the MLP and the true-IK oracle (Table IV, short).
``ctx.quick=False`` records more, runs every fold and trains the MLP to convergence.
"""

from __future__ import annotations

import json
from pathlib import Path

from mimic.demo import DemoContext, DemoSection, run_mimic
from mimic.policies.correspondence.policy import CorrespondencePolicy
from mimic.teleop.pick_place import model_policy, operator_bodies, run_trial, true_ik_policy
from mimic.teleop.pick_place_report import table4

MLP_QUICK = 'model = "mlp"\n[mlp]\ndepth = 1\nwidth = 128\nbatch_size = 256\npatience = 10\nmax_epochs = 25\n'  # the shipped recipe's net, fewer epochs


def _record(ctx: DemoContext, root: Path) -> None:
    if (root / "meta" / "info.json").is_file():
        return  # reuse a dataset recorded by an earlier demo run
    demos, secs = ("4", "15") if ctx.quick else ("5", "40")
    args = ["record", "vive-baxter", "--root", str(root), "--demonstrators", demos, "--session-seconds", secs]
    run_mimic(*args, "--seed", str(ctx.seed))


def _teleop(ctx: DemoContext, mlp_dir: Path) -> str:
    body = operator_bodies(1, ctx.seed)[0]
    limit = 30.0 if ctx.quick else 60.0
    results = [
        run_trial(true_ik_policy(), body, seed=ctx.seed, max_seconds=limit, name="true-ik"),
        run_trial(
            model_policy(CorrespondencePolicy.from_pretrained(mlp_dir).model),
            body,
            seed=ctx.seed,
            max_seconds=limit,
            name="mlp",
        ),
    ]
    return (
        table4(results)
        + f"\n\nOne trial each, one operator, {limit:.0f} s limit (the full Table IV: `mimic teleop pick-place`)."
    )


def run(ctx: DemoContext) -> DemoSection:
    out = Path(ctx.out_dir)
    root = out / "datasets" / "vive-baxter"
    _record(ctx, root)
    cfg_dir = out / "policies" / "correspondence-config"
    cfg_dir.mkdir(parents=True, exist_ok=True)
    if ctx.quick:
        (cfg_dir / "correspondence-mlp.toml").write_text(MLP_QUICK)
    report = out / "correspondence-report"
    ev = [
        "eval",
        "correspondence",
        "--dataset",
        str(root),
        "--cv",
        "--models",
        "linear",
        "svr-rbf",
        "mlp",
        "--configs",
        str(cfg_dir),
        "--out",
        str(report),
        "--seed",
        str(ctx.seed),
    ]
    if ctx.quick:
        ev += ["--arm", "right", "--max-folds", "2", "--variants", "task", "2c-joint", "--baselines",
               "ik-calibrated", "oracle", "--control-points", "10"]  # fmt: skip
    run_mimic(*ev)
    mlp_dir = out / "policies" / "correspondence-mlp"
    tr = [
        "train",
        "correspondence",
        "--dataset",
        str(root),
        "--model",
        "mlp",
        "--out",
        str(mlp_dir),
        "--seed",
        str(ctx.seed),
    ]
    run_mimic(*tr, *(["--config", str(cfg_dir / "correspondence-mlp.toml")] if ctx.quick else []))
    tables = (
        (report / "report.md")
        .read_text()
        .split("\n", 2)[2]
        .replace("](figure7", "](correspondence-report/figure7")
    )
    t4 = _teleop(ctx, mlp_dir)
    res = json.loads((report / "results.json").read_text())
    rmse = {m: sum(v["right"]) / len(v["right"]) for m, v in res["t1"].items() if v.get("right")}
    summary = ", ".join(f"{m} {x:.3f} rad" for m, x in rmse.items())
    md = tables + "\n\n### Table IV (short)\n\n" + t4
    return DemoSection("Vive → Baxter correspondence (chapter 2)", md, [], f"right-arm LOOCV RMSE: {summary}")
