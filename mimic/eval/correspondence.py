"""``mimic eval correspondence``: the offline protocol of thesis ch. 2 (§2.4.3, §2.4.6.1), Tables I–III, Figure 7.

Protocol (``--cv``): per arm, one demonstrator is withheld (seeded random choice, as in the thesis);
on the others, leave-one-demonstrator-out cross-validation trains every model on all but one and
tests on that one (Table I: mean ± sd over folds). Each model is then trained on all of them and
tested on the withheld demonstrator's trajectory (first ``--frames`` frames, thesis: 2500):
Table II (end-effector distance), Table III (quaternion cosine) and Figure 7.

With ``--policies DIR...`` the given checkpoints are tested on the demonstrator their training
withheld (or ``--test-demonstrator``); Table I then holds that single test RMSE.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mimic.errors import ConfigError
from mimic.eval import correspondence_report as rep
from mimic.eval.correspondence_metrics import eef_distance, quat_cosine, rmse
from mimic.eval.report import write_report
from mimic.policies.correspondence.config import MODELS, CorrespondenceConfig
from mimic.policies.correspondence.data import (
    CorrespondenceData,
    load_correspondence,
    loocv_folds,
    prepare,
    require_columns,
    withheld_demonstrator,
)
from mimic.policies.correspondence.policy import CorrespondencePolicy
from mimic.policies.correspondence.train import Variant, add_variant_arguments, fit_model, variant_overrides
from mimic.policies.runtime import add_threads_argument, load_recipe
from mimic.resources import origin, resource_path, resources_root
from mimic.runlog import RunLog
from mimic.sources.vive import fk_eef

OFFLINE_MODELS = ("linear", "svr-rbf", "mlp")  # Tables II–III (thesis)


def model_config(
    model: str, arm: str, seed: int, config_dir: Path | None, variant: Variant | None = None
) -> CorrespondenceConfig:
    """``config_dir/correspondence-<model>.toml`` if it exists (else defaults), or mimic's shipped one
    when ``config_dir`` is None; model/arm/seed (and the ``calibrated`` / ``align_lag`` options in
    ``variant``) set."""

    name = f"correspondence-{model}.toml"
    default: str | Path | None = config_dir / name if config_dir else f"policies/{name}"
    if isinstance(default, str) and not (resources_root() / default).is_file():
        default = None  # a model without a shipped recipe uses the built-in defaults
    over = {"model": model, "arm": arm, "seed": seed, **(variant or {})}
    return load_recipe(CorrespondenceConfig, None, over, default=default)


def offline_metrics(model: Any, test: CorrespondenceData, arm: str, frames: int) -> dict[str, Any]:
    """RMSE on all test frames; FK distance and cosines on the first ``frames`` (the Figure-7 trajectory)."""
    Y_pred = model.predict(test.X)
    k = min(frames, len(test.X))
    eef_pred = fk_eef(arm, Y_pred[:k])
    return {
        "rmse": rmse(Y_pred, test.Y),
        "eef_m": eef_distance(eef_pred, test.eef[:k]),
        "cos": quat_cosine(eef_pred, test.eef[:k]),
        "eef_pred": eef_pred,
    }


def cross_validate(
    data: CorrespondenceData,
    arm: str,
    models: Sequence[str],
    rest: list[int],
    seed: int,
    config_dir: Path | None,
    max_folds: int | None,
    bar: Any,
    variant: Variant | None = None,
) -> dict[str, list[float]]:
    """Leave-one-demonstrator-out test RMSE of each model on ``rest`` (the withheld one excluded)."""

    out: dict[str, list[float]] = {m: [] for m in models}
    for train_ids, test_id in loocv_folds(rest, max_folds):
        train = data.select(np.isin(data.demonstrator, train_ids))
        test = data.select(data.demonstrator == test_id)
        if set(train.demonstrators()) & set(test.demonstrators()):
            raise AssertionError("LOOCV fold leaks a demonstrator")  # unreachable by construction
        for m in models:
            bar.set_description(f"{arm} fold test={test_id} {m}")
            model = fit_model(train, model_config(m, arm, seed, config_dir, variant), progress=False)
            out[m].append(rmse(model.predict(test.X), test.Y))
            bar.update(1)
    return out


def run_protocol(
    data: CorrespondenceData,
    arms: Sequence[str],
    models: Sequence[str],
    seed: int,
    config_dir: Path | None,
    max_folds: int | None,
    frames: int,
    log: Any = None,
    variant: Variant | None = None,
) -> dict[str, Any]:
    """The whole protocol; returns the numbers behind Tables I–III and the Figure-7 trajectories.

    ``variant`` (``calibrated`` / ``align_lag``) applies to every model alike, baselines included;
    the pairs are prepared once per arm (:func:`~mimic.policies.correspondence.data.prepare`), so
    test demonstrators are scored on pairs prepared the same way as the training ones.
    """
    from tqdm import tqdm

    variant = variant or {}

    res: dict[str, Any] = {
        "t1": {m: {} for m in models},
        "offline": {},
        "withheld": {},
        "traj": {},
        "info": {},
    }
    for arm in arms:
        d, lags = prepare(data.for_arm(arm), CorrespondenceConfig(arm=arm, **variant), "--cv")
        if lags:
            res.setdefault("lags", {})[arm] = lags
        held = withheld_demonstrator(d.demonstrators(), seed)
        rest = [i for i in d.demonstrators() if i != held]
        folds = len(list(loocv_folds(rest, max_folds)))
        with tqdm(total=folds * len(models) + len(models), unit="fit", desc=arm) as bar:
            cv = cross_validate(d, arm, models, rest, seed, config_dir, max_folds, bar, variant)
            for m, vals in cv.items():
                res["t1"][m][arm] = vals
            train, test = d.select(d.demonstrator != held), d.select(d.demonstrator == held)
            for m in models:
                bar.set_description(f"{arm} withheld={held} {m}")
                t0 = time.perf_counter()
                model = fit_model(train, model_config(m, arm, seed, config_dir, variant), progress=False)
                r = offline_metrics(model, test, arm, frames)
                r["train_s"] = time.perf_counter() - t0
                res["offline"].setdefault(m, {})[arm] = r
                res["info"].setdefault(m, {})[arm] = getattr(model, "info", {}) | {"train_s": r["train_s"]}
                if log is not None:
                    log.text("eval", f"{arm} {m}: withheld RMSE {r['rmse']:.4f} rad, eef {r['eef_m']:.4f} m")
                bar.update(1)
        res["withheld"][arm] = {
            "demonstrator": held,
            "n_test": len(test.X),
            "n_train": len(train.X),
            "loocv_on": rest,
            "folds": folds,
            "eef_true": test.eef[:frames],
        }
    return res


def evaluate_policies(
    data: CorrespondenceData, dirs: Sequence[Path], test_demo: int | None, frames: int
) -> dict[str, Any]:
    """Test saved checkpoints on the demonstrator their training withheld (or ``test_demo``)."""

    res: dict[str, Any] = {"t1": {}, "offline": {}, "withheld": {}, "info": {}}
    # mimic's or lerobot-train's layout; every checkpoint checked before anything is computed or written
    policies = {ckpt: CorrespondencePolicy.from_pretrained(ckpt) for ckpt in dirs}
    for ckpt, pol in policies.items():
        require_columns(data, pol.config, f"checkpoint {ckpt}")
    for ckpt in dirs:
        policy = policies[ckpt]
        name, arm = policy.model.name, policy.arm
        held = test_demo if test_demo is not None else policy.extra.get("withheld_demonstrator")
        if held is None:
            raise ConfigError(
                f"{ckpt}: trained on every demonstrator (--withhold none); pass --test-demonstrator ID"
            )
        d = data.for_arm(arm)
        test, _ = prepare(d.select(d.demonstrator == held), policy.config, f"checkpoint {ckpt}")
        if len(test.X) == 0:
            raise ConfigError(f"{ckpt}: demonstrator {held} has no {arm}-arm frames in {data.root}")
        r = offline_metrics(policy.model, test, arm, frames)
        res["t1"].setdefault(name, {})[arm] = [r["rmse"]]
        res["offline"].setdefault(name, {})[arm] = r
        res["withheld"][arm] = {"demonstrator": held, "n_test": len(test.X), "eef_true": test.eef[:frames]}
        res["info"].setdefault(name, {})[arm] = policy.model.info | {"checkpoint": str(ckpt)}
    return res


def write_outputs(res: dict[str, Any], out: Path, how: str) -> tuple[Path, list[Path]]:
    """report.md, results.json and one Figure-7 PNG per arm."""
    off = res["offline"]
    sections = [("Table I: joint RMSE", rep.table1(res["t1"], how))]
    arms_t1 = sorted({a for by in res["t1"].values() for a, v in by.items() if len(v) > 1})
    paired = {arm: rep.paired_differences(res["t1"], arm) for arm in arms_t1}
    for arm, rows in paired.items():
        sections.append(
            (
                f"Table I, paired differences per fold ({arm} arm)",
                "Per-fold RMSE differences (same test demonstrators), mean and Student-t 95 % interval; "
                "'within noise' when the interval contains 0.\n\n" + rep.paired_table(rows),
            )
        )
    t23 = [m for m in off if m in OFFLINE_MODELS] or list(off)
    sections.append(
        (
            "Table II: end-effector distance (withheld demonstrator)",
            rep.table2({m: {a: off[m][a]["eef_m"] for a in off[m]} for m in t23}),
        )
    )
    figures = []
    for arm, w in res["withheld"].items():
        cos = {m: {arm: off[m][arm]["cos"]} for m in t23 if arm in off[m]}
        sections.append((f"Table III: quaternion cosine similarity ({arm} arm)", rep.table3(cos, arm)))
        fig_models = {m: off[m][arm]["eef_pred"] for m in ("linear", "mlp") if m in off and arm in off[m]}
        path = rep.figure7(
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
    sections.append(("How these were measured", rep.notes(info | {"models": _jsonable(res["info"])})))
    report = write_report(out, "Vive → Baxter correspondence (thesis ch. 2, simulated)", sections)
    doc = {
        "t1": res["t1"],
        "t1_paired": paired,
        "lags": res.get("lags", {}),
        "offline": {
            m: {a: {k: v for k, v in r.items() if k != "eef_pred"} for a, r in by.items()}
            for m, by in off.items()
        },
        "withheld": _jsonable(info),
        "info": _jsonable(res["info"]),
    }
    (out / "results.json").write_text(json.dumps(_jsonable(doc), indent=2))
    return report, figures


def _jsonable(v: Any) -> Any:
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    return v


def add_arguments(parser: argparse.ArgumentParser, argv: Sequence[str]) -> None:
    parser.add_argument("--dataset", type=Path, required=True, help="a vive-baxter dataset folder")

    add_threads_argument(parser)
    g = parser.add_mutually_exclusive_group(required=True)
    g.add_argument("--policies", type=Path, nargs="+", help="checkpoint folders to test")
    g.add_argument(
        "--cv", action="store_true", help="train and evaluate the whole protocol (LOOCV + withheld)"
    )
    parser.add_argument(
        "--arm", action="append", choices=("right", "left"), help="arm(s) for --cv (default both)"
    )
    parser.add_argument(
        "--models", nargs="+", choices=MODELS, default=None, help="models for --cv (default all 7)"
    )
    parser.add_argument("--max-folds", type=int, default=None, help="--cv: at most this many LOOCV folds")
    parser.add_argument(
        "--configs",
        type=Path,
        default=None,
        help="folder with correspondence-<model>.toml hyper-parameters (default: the ones shipped with mimic)",
    )
    parser.add_argument("--seed", type=int, default=0, help="seed (withheld demonstrator, subsampling, init)")
    parser.add_argument(
        "--test-demonstrator", type=int, default=None, help="--policies: test on this demonstrator"
    )
    parser.add_argument(
        "--frames", type=int, default=2500, help="frames of the withheld trajectory for Tables II-III, Fig. 7"
    )
    parser.add_argument("--out", type=Path, default=None, help="report folder (default: the run-log folder)")

    add_variant_arguments(parser)  # --cv: for every model alike


def run(args: argparse.Namespace) -> int:

    if args.configs is not None and not args.configs.is_dir():
        raise ConfigError(
            f"--configs {args.configs}: not a folder (expected one holding correspondence-<model>.toml)"
        )
    if args.max_folds is not None and args.max_folds < 1:
        raise ConfigError(f"--max-folds must be >= 1, got {args.max_folds}")
    import torch

    torch.set_num_threads(max(1, args.threads))

    data = load_correspondence(args.dataset)
    variant = variant_overrides(args)
    if variant and not args.cv:
        raise ConfigError(
            "--calibrated / --align-lag apply to --cv; a checkpoint (--policies) carries its own options"
        )
    require_columns(data, CorrespondenceConfig(**variant), "--cv")  # before anything is written
    cfg = {
        "dataset": str(args.dataset),
        "cv": args.cv,
        "models": args.models,
        "max_folds": args.max_folds,
        "seed": args.seed,
        **variant,
    }
    with RunLog("eval-correspondence", config=cfg, seed=args.seed) as log:
        for m in args.models or MODELS if args.cv else ():
            name = f"correspondence-{m}.toml"
            path = args.configs / name if args.configs else resource_path(f"policies/{name}")
            if path.is_file():
                log.add_input(path, f"{m} hyper-parameters ({origin(path)})")
        if args.cv:
            res = run_protocol(
                data,
                args.arm or ("right", "left"),
                args.models or MODELS,
                args.seed,
                args.configs,
                args.max_folds,
                args.frames,
                log,
                variant,
            )
            how = "leave-one-demonstrator-out CV, mean ± sd over folds" + "".join(
                f", {k.replace('_', '-')}" for k, v in variant.items() if v
            )
        else:
            res = evaluate_policies(data, args.policies, args.test_demonstrator, args.frames)
            how = "withheld demonstrator"
        out = args.out or log.dir / "report"
        report, figures = write_outputs(res, out, how)
        for f in [report, *figures]:
            log.add_output(f, "correspondence report")
        summary = {
            f"{m}_{a}_rmse": float(np.mean(v)) for m, by in res["t1"].items() for a, v in by.items() if v
        }
        log.summary(**summary)
    print(report.read_text())
    best = ", ".join(f"{k} {v:.4f}" for k, v in summary.items())
    print(f"eval correspondence: {best}; report in {report}")
    return 0
