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
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mimic.errors import ConfigError
from mimic.eval import correspondence_control as ctl
from mimic.eval import correspondence_rows as rows_mod
from mimic.eval.correspondence_metrics import eef_distance, quat_cosine, rmse
from mimic.eval.correspondence_report import write_outputs
from mimic.eval.correspondence_rows import model_config
from mimic.eval.correspondence_select import select_report, write_select
from mimic.policies.correspondence.config import LEARNED, CorrespondenceConfig
from mimic.policies.correspondence.data import (
    CorrespondenceData,
    load_correspondence,
    loocv_folds,
    prepare,
    require_columns,
    withheld_demonstrator,
)
from mimic.policies.correspondence.mapping import CorrespondenceMap
from mimic.policies.correspondence.policy import CorrespondencePolicy
from mimic.policies.correspondence.train import (
    FitCache,
    Variant,
    add_variant_arguments,
    fit_model,
    variant_overrides,
)
from mimic.policies.runtime import add_threads_argument
from mimic.resources import origin, resource_path
from mimic.runlog import RunLog
from mimic.sources import vive_body as vb
from mimic.sources.vive import fk_eef

OFFLINE_MODELS = ("linear", "svr-rbf", "mlp")  # Tables II–III (thesis)
JITTER_SAMPLES = 60  # 1.5 s of resting-hand drift at 40 Hz per jitter point


def offline_metrics(model: Any, test: CorrespondenceData, arm: str, frames: int) -> dict[str, Any]:
    """RMSE on all test frames; FK distance and cosines on the first ``frames`` (the Figure-7 trajectory).

    The model starts fresh (a task-space model's IK warm start reset) and runs the test trajectory
    in order."""
    if hasattr(model, "reset"):
        model.reset()
    Y_pred = model.predict(test.X)
    k = min(frames, len(test.X))
    eef_pred = fk_eef(arm, Y_pred[:k])
    return {
        "rmse": rmse(Y_pred, test.Y),
        "eef_m": eef_distance(eef_pred, test.eef[:k]),
        "cos": quat_cosine(eef_pred, test.eef[:k]),
        "eef_pred": eef_pred,
    }


@dataclass(frozen=True)
class Row:
    """One row of the tables: a model family with a layout variant, or a baseline (:mod:`.correspondence_rows`)."""

    name: str  # the row label
    cfg: CorrespondenceConfig | None  # None: the oracle (not fit)

    @property
    def prep(self) -> tuple[bool, bool]:
        """How its pairs are prepared: (calibrated, align_lag)."""
        c = self.cfg
        return (False, False) if c is None else (c.calibrated, c.align_lag)


def make_rows(
    models: Sequence[str],
    variants: Sequence[str],
    baselines: Sequence[str],
    arm: str,
    seed: int,
    config_dir: Path | None,
    variant: Variant | None = None,
) -> list[Row]:
    """The learned rows (every family × layout variant) and the baselines, in table order."""
    rows = []
    for m in models:
        base = model_config(m, arm, seed, config_dir, variant)
        for v in variants:
            cfg = rows_mod.variant_config(base, v)
            rows.append(Row(cfg.label, cfg))
    lag = bool((variant or {}).get("align_lag", False))
    for b in baselines:
        rows.append(Row(b, None if b == rows_mod.ORACLE else rows_mod.baseline_config(b, arm, seed, lag)))
    return rows


class Prepared:
    """The arm's pairs prepared once per (calibrated, align_lag), raw states kept for the control metrics."""

    def __init__(self, data: CorrespondenceData, arm: str, align_lag: bool) -> None:
        self.raw = data.for_arm(arm)
        self.arm = arm
        self.align_lag = align_lag
        self.lags: dict[int, float] = {}
        self._cache: dict[tuple[bool, bool], CorrespondenceData] = {}

    def get(self, row: Row) -> CorrespondenceData:
        key = row.prep if row.cfg is not None else (False, self.align_lag)
        if key not in self._cache:
            cfg = CorrespondenceConfig(arm=self.arm, calibrated=key[0], align_lag=key[1])
            self._cache[key], lags = prepare(self.raw, cfg, "--cv")
            self.lags |= lags
        return self._cache[key]


def fit_row(
    row: Row,
    train: CorrespondenceData,
    raw: CorrespondenceData,
    test_id: int,
    arm: str,
    cache: FitCache | None = None,
) -> Any:
    """The row's model fit on ``train`` (the oracle: built from the test demonstrator's true body);
    ``cache`` (one per training set) shares the regressors rows have in common (the hybrid's)."""
    if row.cfg is None:
        return rows_mod.oracle_for(raw, test_id, arm)
    return fit_model(train, row.cfg, progress=False, cache=cache)


def strided(d: CorrespondenceData, stride: int) -> CorrespondenceData:
    """Every ``stride``-th frame (the test trajectory, thinned: IK per frame is the cost of a task-space row)."""
    return d if stride <= 1 else d.select(np.arange(len(d.X)) % stride == 0)


def cross_validate(
    prep: Prepared,
    rows: Sequence[Row],
    rest: list[int],
    max_folds: int | None,
    frames: int,
    bar: Any,
    stride: int = 1,
) -> dict[str, dict[str, list[Any]]]:
    """Leave-one-demonstrator-out scores of each row on ``rest`` (the withheld one excluded):
    per fold the joint RMSE, the hand distance and the mean quaternion cosine (of ``frames`` frames)."""
    out: dict[str, dict[str, list[Any]]] = {r.name: {"rmse": [], "eef_m": [], "cos": []} for r in rows}
    for train_ids, test_id in loocv_folds(rest, max_folds):
        cache: FitCache = {}
        for r in rows:
            d = prep.get(r)
            train = d.select(np.isin(d.demonstrator, train_ids))
            test = strided(d.select(d.demonstrator == test_id), stride)
            if set(train.demonstrators()) & set(test.demonstrators()):
                raise AssertionError("LOOCV fold leaks a demonstrator")  # unreachable by construction
            bar.set_description(f"{prep.arm} fold test={test_id} {r.name}")
            model = fit_row(r, train, prep.raw, test_id, prep.arm, cache)
            s = offline_metrics(model, test, prep.arm, frames)
            out[r.name]["rmse"].append(s["rmse"])
            out[r.name]["eef_m"].append(s["eef_m"])
            out[r.name]["cos"].append(float(np.mean(list(s["cos"].values()))))
            bar.update(1)
    return out


def control_metrics(
    model: Any, row: Row, raw_test: CorrespondenceData, arm: str, points: int, jitter_points: int = 4
) -> dict[str, float]:
    """:func:`~mimic.eval.correspondence_control.controllability` of a fitted row on the withheld
    demonstrator's hand range: ``points`` states (evenly spaced over their session), the resting-hand
    drift of :mod:`mimic.sources.vive_body` (OU, σ = 1.5 cm, τ = 2 s; :data:`JITTER_SAMPLES` frames at
    40 Hz, the same drift for every row) on ``jitter_points`` of them, and the offset from IK on their
    calibrated body (needs observation.calibration; nan without)."""
    S = raw_test.X[np.linspace(0, len(raw_test.X) - 1, points).astype(int)]
    cal = None if raw_test.calibration is None else raw_test.calibration[0]
    calibrated = row.cfg is not None and row.cfg.calibrated
    grip = ctl.policy_grip(rows_mod.state_predictor(model, calibrated, cal), arm)
    ref = None
    if cal is not None:
        ik = CorrespondenceMap("ik-calibrated", arm, "per-arm", "task", "comfortable", None, "ik-calibrated")
        ref = ctl.policy_grip(rows_mod.state_predictor(ik, True, cal), arm)
    drift = vb.ou_process(np.random.default_rng(7), JITTER_SAMPLES, 3, 0.015, 2.0, 1.0 / 40)
    if hasattr(model, "reset"):
        model.reset()
    c = ctl.controllability(grip, S, arm, reference=ref)
    k = max(1, min(jitter_points, len(S)))
    jit = ctl.controllability(grip, S[np.linspace(0, len(S) - 1, k).astype(int)], arm, drift=drift)
    return c.as_dict() | {"jitter_own_m": jit.jitter_own_m, "jitter_other_m": jit.jitter_other_m}


def _withheld(
    prep: Prepared,
    rows: Sequence[Row],
    held: int,
    frames: int,
    points: int,
    res: dict[str, Any],
    bar: Any,
    log: Any,
    stride: int = 1,
) -> None:
    """Every row trained on all the training demonstrators and tested on the withheld one."""
    arm = prep.arm
    cache: FitCache = {}
    for r in rows:
        d = prep.get(r)
        train, test = d.select(d.demonstrator != held), strided(d.select(d.demonstrator == held), stride)
        bar.set_description(f"{arm} withheld={held} {r.name}")
        t0 = time.perf_counter()
        model = fit_row(r, train, prep.raw, held, arm, cache)
        s = offline_metrics(model, test, arm, frames)
        s["train_s"] = time.perf_counter() - t0
        res["offline"].setdefault(r.name, {})[arm] = s
        res["info"].setdefault(r.name, {})[arm] = dict(getattr(model, "info", {})) | {"train_s": s["train_s"]}
        if points > 0:
            raw_test = prep.raw.select(prep.raw.demonstrator == held)
            res["control"].setdefault(r.name, {})[arm] = control_metrics(model, r, raw_test, arm, points)
        if log is not None:
            log.text("eval", f"{arm} {r.name}: withheld RMSE {s['rmse']:.4f} rad, eef {s['eef_m']:.4f} m")
        bar.update(1)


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
    variants: Sequence[str] = ("2c-joint",),
    baselines: Sequence[str] = (),
    points: int = 0,
    stride: int = 1,
) -> dict[str, Any]:
    """The whole protocol; returns the numbers behind Tables I–III, the controllability and Figure 7.

    ``variant`` (``calibrated`` / ``align_lag``) applies to every learned row alike; the pairs are
    prepared once per arm and option set (:class:`Prepared`), so test demonstrators are scored on
    pairs prepared the same way as the training ones.
    """
    from tqdm import tqdm

    res: dict[str, Any] = {"t1": {}, "folds": {}, "offline": {}, "withheld": {}, "traj": {}, "info": {},
                           "control": {}}  # fmt: skip
    for arm in arms:
        prep = Prepared(data, arm, bool((variant or {}).get("align_lag", False)))
        rows = make_rows(models, variants, baselines, arm, seed, config_dir, variant)
        ids = prep.raw.demonstrators()
        held = withheld_demonstrator(ids, seed)
        rest = [i for i in ids if i != held]
        folds = len(list(loocv_folds(rest, max_folds)))
        with tqdm(total=(folds + 1) * len(rows), unit="fit", desc=arm) as bar:
            cv = cross_validate(prep, rows, rest, max_folds, frames, bar, stride)
            for name, by in cv.items():
                res["t1"].setdefault(name, {})[arm] = by["rmse"]
                res["folds"].setdefault(name, {})[arm] = by
            _withheld(prep, rows, held, frames, points, res, bar, log, stride)
        if prep.lags:
            res.setdefault("lags", {})[arm] = prep.lags
        d = prep.get(rows[0])
        test = d.select(d.demonstrator == held)
        res["withheld"][arm] = {
            "demonstrator": held,
            "n_test": len(test.X),
            "n_train": int(np.sum(d.demonstrator != held)),
            "loocv_on": rest,
            "folds": folds,
            "test_stride": stride,
            "eef_true": strided(test, stride).eef[:frames],
        }
    return res


def evaluate_policies(
    data: CorrespondenceData, dirs: Sequence[Path], test_demo: int | None, frames: int, points: int = 0
) -> dict[str, Any]:
    """Test saved checkpoints on the demonstrator their training withheld (or ``test_demo``);
    ``points > 0``: their controllability there too."""

    res: dict[str, Any] = {"t1": {}, "offline": {}, "withheld": {}, "info": {}, "control": {}}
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
        if points > 0:
            raw = d.select(d.demonstrator == held)
            res["control"].setdefault(name, {})[arm] = control_metrics(
                policy.model, Row(name, policy.config), raw, arm, points
            )
    return res


def add_arguments(parser: argparse.ArgumentParser, argv: Sequence[str]) -> None:
    parser.add_argument("--dataset", type=Path, required=True, help="a vive-baxter dataset folder")

    add_threads_argument(parser)
    g = parser.add_mutually_exclusive_group(required=True)
    g.add_argument("--policies", type=Path, nargs="+", help="checkpoint folders to test")
    g.add_argument(
        "--cv", action="store_true", help="train and evaluate the whole protocol (LOOCV + withheld)"
    )
    g.add_argument(
        "--select",
        action="store_true",
        help="run the MLP selection rule of the recipe's [select] on the training demonstrators",
    )
    parser.add_argument(
        "--arm", action="append", choices=("right", "left"), help="arm(s) for --cv (default both)"
    )
    parser.add_argument(
        "--models", nargs="+", choices=LEARNED, default=None, help="model families for --cv (default all 7)"
    )
    parser.add_argument(
        "--variants",
        nargs="+",
        choices=tuple(rows_mod.VARIANTS),
        default=list(rows_mod.DEFAULT_VARIANTS),
        help="--cv layouts per family: task (own controller -> hand pose + IK, the default), hybrid, "
        "joint, 2c-joint (the thesis), 2c-task (default: task hybrid joint 2c-joint)",
    )
    parser.add_argument(
        "--baselines",
        nargs="*",
        choices=rows_mod.BASELINES,
        default=list(rows_mod.BASELINES),
        help="--cv IK rows: ik-calibrated, ik-average, oracle (true body) (default all; none: give the flag alone)",
    )
    _add_protocol_arguments(parser)
    add_variant_arguments(parser)  # --cv: for every model alike


def _add_protocol_arguments(parser: argparse.ArgumentParser) -> None:
    """Sizes, seeds and outputs of the protocol (folds, strides, frames, hyper-parameter files)."""
    parser.add_argument(
        "--control-points",
        type=int,
        default=30,
        help="hand-range points per model for the controllability metrics (0: skip)",
    )
    parser.add_argument("--max-folds", type=int, default=None, help="--cv: at most this many LOOCV folds")
    parser.add_argument(
        "--test-stride",
        type=int,
        default=1,
        help="--cv: score every k-th test frame (a task-space row solves IK per frame; default 1: all)",
    )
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


def _check_args(args: argparse.Namespace) -> Variant:
    """Every bad option reported before anything is read or written; the --calibrated/--align-lag keys."""
    if args.configs is not None and not args.configs.is_dir():
        raise ConfigError(
            f"--configs {args.configs}: not a folder (expected one holding correspondence-<model>.toml)"
        )
    if args.max_folds is not None and args.max_folds < 1:
        raise ConfigError(f"--max-folds must be >= 1, got {args.max_folds}")
    if args.test_stride < 1:
        raise ConfigError(f"--test-stride must be >= 1, got {args.test_stride}")
    if args.control_points < 0:
        raise ConfigError(f"--control-points must be >= 0, got {args.control_points}")
    variant = variant_overrides(args)
    if variant and args.policies:
        raise ConfigError(
            "--calibrated / --align-lag apply to --cv; a checkpoint (--policies) carries its own options"
        )
    return variant


def _protocol(
    args: argparse.Namespace, data: CorrespondenceData, variant: Variant, log: Any
) -> tuple[dict[str, Any], str]:
    """The results of --cv, --select or --policies and how they were measured."""
    if args.select:
        return select_report(data, args, variant), "MLP selection rule, training demonstrators only"
    if args.cv:
        res = run_protocol(data, args.arm or ("right", "left"), args.models or LEARNED, args.seed, args.configs,
                           args.max_folds, args.frames, log, variant, args.variants, args.baselines,
                           args.control_points, args.test_stride)  # fmt: skip
        how = "leave-one-demonstrator-out CV, mean ± sd over folds" + "".join(
            f", {k.replace('_', '-')}" for k, v in variant.items() if v
        )
        return res, how
    res = evaluate_policies(data, args.policies, args.test_demonstrator, args.frames, args.control_points)
    return res, "withheld demonstrator"


def run(args: argparse.Namespace) -> int:
    variant = _check_args(args)
    import torch

    torch.set_num_threads(max(1, args.threads))
    data = load_correspondence(args.dataset)
    require_columns(data, CorrespondenceConfig(**variant), "--cv")  # before anything is written
    if args.cv and set(args.baselines or ()) & {"ik-calibrated", "ik-average"}:
        require_columns(
            data, CorrespondenceConfig(model="ik-average"), "--baselines ik-calibrated/ik-average"
        )
    cfg = {"dataset": str(args.dataset), "cv": args.cv, "select": args.select, "models": args.models,
           "variants": args.variants, "baselines": args.baselines, "max_folds": args.max_folds,
           "seed": args.seed, **variant}  # fmt: skip
    with RunLog("eval-correspondence", config=cfg, seed=args.seed) as log:
        for m in args.models or LEARNED if args.cv else ():
            name = f"correspondence-{m}.toml"
            path = args.configs / name if args.configs else resource_path(f"policies/{name}")
            if path.is_file():
                log.add_input(path, f"{m} hyper-parameters ({origin(path)})")
        res, how = _protocol(args, data, variant, log)
        out = args.out or log.dir / "report"
        report, figures = write_select(res, out) if args.select else write_outputs(res, out, how)
        for f in [report, *figures]:
            log.add_output(f, "correspondence report")
        summary = {
            f"{m}_{a}_rmse": float(np.mean(v))
            for m, by in res.get("t1", {}).items()
            for a, v in by.items()
            if v
        }
        log.summary(**(summary or {"chosen": res.get("chosen", "")}))
    print(report.read_text())
    best = ", ".join(f"{k} {v:.4f}" for k, v in summary.items()) or f"chosen {res.get('chosen')}"
    print(f"eval correspondence: {best}; report in {report}")
    return 0
