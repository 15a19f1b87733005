"""``mimic train correspondence``: fit one correspondence model on a ``vive-baxter`` dataset.

By default the protocol's withheld demonstrator (:func:`~.data.withheld_demonstrator`, seeded) is
left out of training, so ``mimic eval correspondence --policies`` can test on it; ``--withhold none``
trains on everybody. ``--search`` runs the MLP depth/width search first (budget in the config).
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, TypedDict

import numpy as np

from mimic.config import to_dict
from mimic.errors import ConfigError
from mimic.policies import runtime
from mimic.policies.correspondence.config import (
    IK_BASELINES,
    INPUTS,
    MODELS,
    POSTURES,
    TARGETS,
    CorrespondenceConfig,
)
from mimic.policies.correspondence.data import (
    CorrespondenceData,
    load_correspondence,
    prepare,
    withheld_demonstrator,
)
from mimic.policies.correspondence.features import arm_pose, input_features, mean_rotation, pose_to_features
from mimic.policies.correspondence.kernels import fit_sklearn
from mimic.policies.correspondence.mapping import CorrespondenceMap
from mimic.policies.correspondence.mlp import EnsembleModel, MLPModel, search_architecture, train_net
from mimic.policies.correspondence.model import Standardiser
from mimic.policies.correspondence.policy import CorrespondencePolicy
from mimic.resources import resources_root


def tail_split(episode: np.ndarray, fraction: float) -> np.ndarray:
    """Boolean mask of the last ``fraction`` of every episode's frames (validation, no shuffling leak)."""
    val = np.zeros(len(episode), dtype=bool)
    for e in np.unique(episode):
        idx = np.flatnonzero(episode == e)
        k = round(fraction * len(idx))
        if k:
            val[idx[-k:]] = True
    return val


def fit_mlp(
    X: np.ndarray,
    Y: np.ndarray,
    episode: np.ndarray,
    cfg: CorrespondenceConfig,
    search: bool = False,
    log: Any = None,
    progress: bool = True,
) -> MLPModel | EnsembleModel:
    """The MLP (or, with ``mlp.ensemble > 1``, the mean of that many nets of seeds ``seed + k``)."""
    if cfg.mlp.ensemble == 1:
        return fit_one_mlp(X, Y, episode, cfg, search, log, progress)
    members = [
        fit_one_mlp(X, Y, episode, dataclasses.replace(cfg, seed=cfg.seed + k), search, log, progress)
        for k in range(cfg.mlp.ensemble)
    ]
    return EnsembleModel(members)


def fit_one_mlp(
    X: np.ndarray,
    Y: np.ndarray,
    episode: np.ndarray,
    cfg: CorrespondenceConfig,
    search: bool = False,
    log: Any = None,
    progress: bool = True,
) -> MLPModel:
    """Train the MLP on standardised data (validation = episode tails); optional architecture search."""
    from tqdm import tqdm

    m = cfg.mlp
    val = tail_split(episode, m.val_fraction) if m.val_fraction > 0 else np.zeros(len(X), bool)
    std = Standardiser.fit(X[~val], Y[~val])
    Zx, Zy = std.zx(X[~val]), std.zy(Y[~val])
    V = (std.zx(X[val]), std.zy(Y[val])) if val.any() else None
    trials: list[dict[str, float]] = []
    depth, width = m.depth, m.width
    if search:
        if V is None:
            raise ConfigError("--search needs a validation split: set mlp.val_fraction > 0")
        depth, width, trials = search_architecture(Zx, Zy, V, m, cfg.seed)
    bar = tqdm(
        total=m.max_epochs, desc=f"mlp {depth}x{width}", unit="epoch", disable=not progress, leave=False
    )

    def on_epoch(epoch: int, tr: float, va: float) -> None:
        bar.update(1)
        bar.set_postfix(train=f"{tr:.5f}", val=f"{va:.5f}")
        if log is not None:
            log.set_time(frame=epoch)
            log.scalars("train/loss", {"train": tr, "val": va} if np.isfinite(va) else {"train": tr})

    t0 = time.perf_counter()
    r = train_net(Zx, Zy, V, depth, width, m, cfg.seed, on_epoch=on_epoch)
    bar.close()
    info = {
        "epochs": len(r.train_loss),
        "converged": r.converged,
        "best_epoch": r.best_epoch,
        "final_train_loss": r.train_loss[-1],
        "final_val_loss": r.val_loss[-1] if r.val_loss else None,
        "train_s": time.perf_counter() - t0,
        "search": trials,
        "activation": m.activation,
        "smoothness": m.smoothness,
    }
    return MLPModel.from_torch(r.net, depth, width, std, info)


def fit_regressor(
    X: np.ndarray,
    Y: np.ndarray,
    episode: np.ndarray,
    cfg: CorrespondenceConfig,
    search: bool = False,
    log: Any = None,
    progress: bool = True,
) -> Any:
    """One regressor of family ``cfg.model`` from ``X (n, n_in)`` to ``Y (n, n_out)``."""
    if cfg.model == "mlp":
        return fit_mlp(X, Y, episode, cfg, search=search, log=log, progress=progress)
    return fit_sklearn(cfg.model, X, Y, cfg)


FitCache = dict[tuple[Any, ...], Any]
"""Regressors already fit on one training set (:func:`fit_model`'s ``cache``), keyed by what decides them."""


def _cached_regressor(
    cache: FitCache | None,
    kind: str,
    F: np.ndarray,
    Y: np.ndarray,
    data: CorrespondenceData,
    cfg: CorrespondenceConfig,
    search: bool,
    log: Any,
    progress: bool,
) -> Any:
    """``fit_regressor``, or the one ``cache`` already holds for the same family, hyper-parameters,
    seed, inputs, data preparation and target ``kind`` ("task" / "joint") on the same frames: the
    hybrid's hand-pose regressor is the task row's and its posture prior the joint row's."""
    if cache is None:
        return fit_regressor(F, Y, data.episode, cfg, search, log, progress)
    same = dataclasses.replace(cfg, target=kind, posture="comfortable")
    key = (kind, same, search, len(F), tuple(data.demonstrators()), float(np.sum(Y)))
    if key not in cache:
        cache[key] = fit_regressor(F, Y, data.episode, cfg, search, log, progress)
    return cache[key]


def fit_model(
    data: CorrespondenceData,
    cfg: CorrespondenceConfig,
    search: bool = False,
    log: Any = None,
    progress: bool = True,
    cache: FitCache | None = None,
) -> CorrespondenceMap:
    """Fit ``cfg.model`` on ``data`` (already restricted to one arm and the training demonstrators,
    prepared by :func:`~.data.prepare`): the regressor of its layout and target (:mod:`.mapping`).

    ``cache`` (one dict per training set, e.g. per cross-validation fold): regressors that another
    row of the same fold already fit are reused instead of refit (:func:`_cached_regressor`)."""
    if len(data.X) < 20:
        raise ConfigError(
            f"{data.root}: only {len(data.X)} training frames for arm {cfg.arm!r}; need at least 20"
        )
    if cfg.model in IK_BASELINES:
        if data.calibration is None:  # prepare/require_columns name the dataset first
            raise ConfigError(f"{data.root}: {cfg.model} needs the column observation.calibration")
        fixed = None if cfg.model == "ik-calibrated" else np.mean(data.calibration, axis=0)
        return CorrespondenceMap(cfg.model, cfg.arm, cfg.inputs, "task", "comfortable", None, cfg.label,
                                 calibration=fixed)  # fmt: skip
    in_ref = mean_rotation(arm_pose(data.X, cfg.arm)[:, 3:7]) if cfg.inputs == "per-arm" else None
    F = input_features(data.X, cfg.inputs, cfg.arm, in_ref)
    if cfg.target == "joint":
        reg = _cached_regressor(cache, "joint", F, data.Y, data, cfg, search, log, progress)
        return CorrespondenceMap(cfg.model, cfg.arm, cfg.inputs, "joint", cfg.posture, reg, cfg.label, in_ref)
    out_ref = mean_rotation(data.eef[:, 3:7])
    T = pose_to_features(data.eef, out_ref)
    reg = _cached_regressor(cache, "task", F, T, data, cfg, search, log, progress)
    prior = None
    if cfg.posture == "learned":
        prior = _cached_regressor(cache, "joint", F, data.Y, data, cfg, search, log, progress)
    return CorrespondenceMap(cfg.model, cfg.arm, cfg.inputs, "task", cfg.posture, reg, cfg.label, in_ref,
                             out_ref, prior)  # fmt: skip


def training_split(
    data: CorrespondenceData, withhold: str, seed: int
) -> tuple[CorrespondenceData, int | None]:
    """The frames to train on and the withheld demonstrator (``withhold``: "auto", "none" or an id)."""
    if withhold == "none":
        return data, None
    ids = data.demonstrators()
    if withhold == "auto":
        held = withheld_demonstrator(ids, seed)
    else:
        try:
            held = int(withhold)
        except ValueError as e:
            raise ConfigError(f"--withhold must be auto, none or a demonstrator id, got {withhold!r}") from e
        if held not in ids:
            raise ConfigError(f"--withhold {held}: no such demonstrator in {data.root} (has {ids})")
    return data.select(data.demonstrator != held), held


def add_arguments(parser: argparse.ArgumentParser, argv: Sequence[str]) -> None:
    parser.add_argument("--dataset", type=Path, required=True, help="a vive-baxter dataset folder")
    runtime.add_threads_argument(parser)
    parser.add_argument(
        "--model", choices=MODELS, default=None, help="which model (default: the config's, mlp)"
    )
    parser.add_argument("--arm", choices=("right", "left"), default=None, help="which arm (default right)")
    runtime.add_out_argument(parser, "correspondence")
    parser.add_argument(
        "--config",
        type=Path,
        default=None,
        help="hyper-parameters (default: the shipped policies/correspondence-<model>.toml)",
    )
    parser.add_argument(
        "--seed", type=int, default=None, help="seed (subsampling, init, batches, withheld demonstrator)"
    )
    parser.add_argument(
        "--withhold", default="auto", help="demonstrator left out: auto (the protocol's), none, or an id"
    )
    parser.add_argument(
        "--search",
        action="store_true",
        help="MLP: search depth (1-20) and width (x16) by validation loss first",
    )
    parser.add_argument(
        "--inputs",
        choices=INPUTS,
        default=None,
        help="per-arm: the arm's own controller (default); both: both controllers (the thesis's layout)",
    )
    parser.add_argument(
        "--target",
        choices=TARGETS,
        default=None,
        help="task: the Baxter hand pose, joints by IK (default); joint: the joint angles (the thesis)",
    )
    parser.add_argument(
        "--posture",
        choices=POSTURES[:2],
        default=None,
        help="task target, the IK's posture: comfortable (the trainer's habit, default) or learned "
        "(a joint-space model of the same family as the posture prior: the hybrid)",
    )
    add_variant_arguments(parser)


def add_variant_arguments(parser: argparse.ArgumentParser) -> None:
    """``--calibrated`` and ``--align-lag`` (train, eval --cv): beyond-the-thesis input options."""
    parser.add_argument(
        "--calibrated",
        action="store_true",
        default=None,
        help="body-normalised inputs from the session's calibration (observation.calibration)",
    )
    parser.add_argument(
        "--align-lag",
        action="store_true",
        default=None,
        help="train on pairs re-aligned by each session's trainer lag, estimated from the data",
    )


class Variant(TypedDict, total=False):
    """The :class:`CorrespondenceConfig` keys ``--calibrated`` / ``--align-lag`` set."""

    calibrated: bool
    align_lag: bool


def variant_overrides(args: argparse.Namespace) -> Variant:
    """The config keys ``--calibrated`` / ``--align-lag`` set (only those given)."""
    out: Variant = {}
    if (calibrated := getattr(args, "calibrated", None)) is not None:
        out["calibrated"] = bool(calibrated)
    if (align_lag := getattr(args, "align_lag", None)) is not None:
        out["align_lag"] = bool(align_lag)
    return out


def load_config(args: argparse.Namespace) -> CorrespondenceConfig:
    over: dict[str, Any] = {"model": args.model, "arm": args.arm, "seed": args.seed}
    over |= {k: getattr(args, k, None) for k in ("inputs", "target", "posture")}
    over |= variant_overrides(args)
    if args.model == "ik-calibrated" and over.get("calibrated") is None:
        over["calibrated"] = True  # it reads the operator's calibration by definition
    return runtime.load_recipe(CorrespondenceConfig, args.config, over, default=shipped_recipe(args.model))


def shipped_recipe(model: str | None) -> str | None:
    """``policies/correspondence-<model>.toml`` shipped with mimic (the default recipe), if there is one."""
    name = f"policies/correspondence-{model or CorrespondenceConfig.model}.toml"
    return name if (resources_root() / name).is_file() else None


def train_error(model: CorrespondenceMap, data: CorrespondenceData) -> dict[str, float]:
    """The fit on its own target: joint RMSE (rad) or, for a hand-pose target, the hand position RMSE
    (m) of the predicted pose before IK (no IK on every training frame)."""
    if model.target == "joint":
        return {"train_rmse_rad": float(np.sqrt(np.mean((model.predict(data.X) - data.Y) ** 2)))}
    pos, _ = model.hand_targets(data.X)
    return {"train_hand_rmse_m": float(np.sqrt(np.mean(np.sum((pos - data.eef[:, :3]) ** 2, axis=1))))}


def run(args: argparse.Namespace) -> int:
    runtime.set_threads(args.threads)
    cfg = load_config(args)
    data, lags = prepare(load_correspondence(args.dataset).for_arm(cfg.arm), cfg, f"--model {cfg.model}")
    train, held = training_split(data, args.withhold, cfg.seed)
    with runtime.train_log("correspondence", to_dict(cfg), cfg.seed) as log:
        t0 = time.perf_counter()
        model = fit_model(train, cfg, search=args.search, log=log)
        dt = time.perf_counter() - t0
        err = train_error(model, train)
        extra = {
            "dataset": str(args.dataset),
            "arm": cfg.arm,
            "train_demonstrators": train.demonstrators(),
            "withheld_demonstrator": held,
            "n_train": len(train.X),
            "train_s": dt,
            **err,
            "label": cfg.label,
            "estimated_lag_s": {str(e): v for e, v in lags.items()},  # per episode, --align-lag only
        }
        policy = CorrespondencePolicy(model, cfg, extra)
        out = runtime.finish(log, policy, args.out, f"{cfg.label} correspondence checkpoint ({cfg.arm} arm)",
                             train_s=dt, n_train=len(train.X), **err)  # fmt: skip
    fit = ", ".join(f"{k.removeprefix('train_')} {v:.4f}" for k, v in err.items())
    text = (f"{cfg.label} ({cfg.arm} arm; inputs {cfg.inputs}, target {cfg.target}) on {len(train.X)} frames "
            f"of demonstrators {train.demonstrators()} in {dt:.1f} s, train {fit}")  # fmt: skip
    print(runtime.summary_line("correspondence", text, out, log))
    return 0
