"""``mimic train correspondence``: fit one correspondence model on a ``vive-baxter`` dataset.

By default the protocol's withheld demonstrator (:func:`~.data.withheld_demonstrator`, seeded) is
left out of training, so ``mimic eval correspondence --policies`` can test on it; ``--withhold none``
trains on everybody. ``--search`` runs the MLP depth/width search first (budget in the config).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, TypedDict

import numpy as np

from mimic.config import to_dict
from mimic.errors import ConfigError
from mimic.policies import runtime
from mimic.policies.correspondence.config import MODELS, CorrespondenceConfig
from mimic.policies.correspondence.data import (
    CorrespondenceData,
    load_correspondence,
    prepare,
    withheld_demonstrator,
)
from mimic.policies.correspondence.kernels import fit_sklearn
from mimic.policies.correspondence.mlp import MLPModel, search_architecture, train_net
from mimic.policies.correspondence.model import CorrespondenceModel, Standardiser
from mimic.policies.correspondence.policy import CorrespondencePolicy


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
    }
    return MLPModel.from_torch(r.net, depth, width, std, info)


def fit_model(
    data: CorrespondenceData,
    cfg: CorrespondenceConfig,
    search: bool = False,
    log: Any = None,
    progress: bool = True,
) -> CorrespondenceModel:
    """Fit ``cfg.model`` on ``data`` (already restricted to one arm and the training demonstrators)."""
    if len(data.X) < 20:
        raise ConfigError(
            f"{data.root}: only {len(data.X)} training frames for arm {cfg.arm!r}; need at least 20"
        )
    if cfg.model == "mlp":
        return fit_mlp(data.X, data.Y, data.episode, cfg, search=search, log=log, progress=progress)
    return fit_sklearn(cfg.model, data.X, data.Y, cfg)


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
        "--config", type=Path, default=None, help="hyper-parameters, e.g. policies/correspondence-mlp.toml"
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
    over |= variant_overrides(args)
    return runtime.load_recipe(CorrespondenceConfig, args.config, over)


def run(args: argparse.Namespace) -> int:
    runtime.set_threads(args.threads)
    cfg = load_config(args)
    data, lags = prepare(load_correspondence(args.dataset).for_arm(cfg.arm), cfg, f"--model {cfg.model}")
    train, held = training_split(data, args.withhold, cfg.seed)
    with runtime.train_log("correspondence", to_dict(cfg), cfg.seed) as log:
        t0 = time.perf_counter()
        model = fit_model(train, cfg, search=args.search, log=log)
        dt = time.perf_counter() - t0
        rmse = float(np.sqrt(np.mean((model.predict(train.X) - train.Y) ** 2)))
        extra = {
            "dataset": str(args.dataset),
            "arm": cfg.arm,
            "train_demonstrators": train.demonstrators(),
            "withheld_demonstrator": held,
            "n_train": len(train.X),
            "train_s": dt,
            "train_rmse_rad": rmse,
            "estimated_lag_s": {str(e): v for e, v in lags.items()},  # per episode, --align-lag only
        }
        policy = CorrespondencePolicy(model, cfg, extra)
        out = runtime.finish(log, policy, args.out, f"{cfg.model} correspondence checkpoint ({cfg.arm} arm)",
                             train_rmse_rad=rmse, train_s=dt, n_train=len(train.X))  # fmt: skip
    text = (f"{cfg.model} ({cfg.arm} arm) on {len(train.X)} frames of demonstrators {train.demonstrators()} "
            f"in {dt:.1f} s, train RMSE {rmse:.4f} rad")  # fmt: skip
    print(runtime.summary_line("correspondence", text, out, log))
    return 0
