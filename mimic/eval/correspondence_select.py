"""Choosing the learned map by a rule written down first, on training demonstrators only.

The rule (stated in ``policies/correspondence-mlp.toml``, ``[select]``): for every candidate
network of the recipe's list (depth, width, activation, smoothness penalty, ensemble), run
leave-one-demonstrator-out cross-validation over the *training* demonstrators (the protocol's
withheld demonstrator never enters), and on each withheld training demonstrator measure

* the hand error: the mean distance (m) between the predicted Baxter hand position and the
  recorded one (``observation.eef``), over all of their frames;
* the controllability of the predicted hand position over ``points`` of their hand range
  (:func:`mimic.eval.correspondence_control.controllability`, through the model's hand-pose
  prediction; the IK then reaches that pose): the median smallest singular value of
  ``∂ hand target / ∂ hand`` and the share of points with a non-positive real eigenvalue.

The chosen candidate has the lowest mean hand error among those whose pooled median smallest
singular value is at least ``sigma_floor`` and whose non-positive share is at most
``max_nonpositive``; when none qualifies, the one with the largest median smallest singular value.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np

from mimic.errors import ConfigError
from mimic.eval import correspondence_report as rep
from mimic.eval.correspondence_control import jacobians
from mimic.eval.correspondence_rows import model_config
from mimic.eval.report import write_report
from mimic.policies.correspondence.config import CorrespondenceConfig, MLPConfig
from mimic.policies.correspondence.data import CorrespondenceData, loocv_folds, prepare, withheld_demonstrator
from mimic.policies.correspondence.train import Variant, fit_model


def parse_candidate(spec: str, base: MLPConfig) -> MLPConfig:
    """``DEPTHxWIDTH-ACTIVATION[-sSMOOTHNESS][-eENSEMBLE]`` (e.g. ``1x128-tanh-s0.1-e3``) as an
    :class:`MLPConfig` (the other fields from ``base``)."""
    parts = spec.split("-")
    try:
        depth, width = (int(v) for v in parts[0].split("x"))
        over: dict[str, Any] = {"depth": depth, "width": width, "activation": parts[1]}
        for p in parts[2:]:
            key = {"s": "smoothness", "e": "ensemble"}[p[0]]
            over[key] = float(p[1:]) if key == "smoothness" else int(p[1:])
    except (ValueError, KeyError, IndexError) as e:
        raise ConfigError(
            f"select candidate {spec!r}: expected DEPTHxWIDTH-ACTIVATION[-sSMOOTHNESS][-eENSEMBLE], "
            "e.g. 1x128-tanh-s0.1-e3"
        ) from e
    return dataclasses.replace(base, **over)


def score_fold(model: Any, test: CorrespondenceData, arm: str, points: int) -> dict[str, Any]:
    """Hand error (m) over all test frames, and the hand-target Jacobians' numbers at ``points``."""
    pos, _ = model.hand_targets(test.X)
    err = float(np.mean(np.linalg.norm(pos - test.eef[:, :3], axis=1)))
    idx = np.linspace(0, len(test.X) - 1, min(points, len(test.X))).astype(int)
    J, _ = jacobians(lambda s: model.hand_targets(s)[0][0], test.X[idx], arm)
    smin = np.linalg.svd(J, compute_uv=False)[:, -1]
    nonpos = np.any(np.linalg.eigvals(J).real <= 0.0, axis=1)
    return {"hand_err_m": err, "sigma_min": smin.tolist(), "nonpositive": nonpos.tolist()}


def select_mlp(
    data: CorrespondenceData,
    cfg: CorrespondenceConfig,
    candidates: tuple[str, ...],
    sigma_floor: float,
    max_nonpositive: float,
    points: int = 40,
    bar: Any = None,
) -> tuple[str, list[dict[str, Any]]]:
    """The chosen candidate and every candidate's criterion values (module docstring).

    ``data``: the training demonstrators only (prepared for ``cfg``: calibrated / lag-aligned)."""
    if cfg.target != "task":
        raise ConfigError("the selection rule scores hand-pose (target = 'task') models")
    ids = data.demonstrators()
    if len(ids) < 2:
        raise ConfigError(f"{data.root}: the selection needs at least 2 training demonstrators, got {ids}")
    rows: list[dict[str, Any]] = []
    for spec in candidates:
        c = dataclasses.replace(cfg, mlp=parse_candidate(spec, cfg.mlp))
        errs, smin, nonpos = [], [], []
        for train_ids, test_id in loocv_folds(ids):
            model = fit_model(data.select(np.isin(data.demonstrator, train_ids)), c, progress=False)
            s = score_fold(model, data.select(data.demonstrator == test_id), cfg.arm, points)
            errs.append(s["hand_err_m"])
            smin += s["sigma_min"]
            nonpos += s["nonpositive"]
            if bar is not None:
                bar.update(1)
        rows.append(
            {"candidate": spec, "hand_err_m": float(np.mean(errs)), "hand_err_folds_m": errs,
             "sigma_min_median": float(np.median(smin)), "nonpositive_share": float(np.mean(nonpos))}
        )  # fmt: skip
    ok = [
        r for r in rows if r["sigma_min_median"] >= sigma_floor and r["nonpositive_share"] <= max_nonpositive
    ]
    best = min(ok, key=lambda r: r["hand_err_m"]) if ok else max(rows, key=lambda r: r["sigma_min_median"])
    for r in rows:
        r["feasible"] = r in ok
        r["chosen"] = r is best
    return str(best["candidate"]), rows


def select_report(data: CorrespondenceData, args: argparse.Namespace, variant: Variant) -> dict[str, Any]:
    """``--select``: the recipe's rule (:mod:`.correspondence_select`) per arm, training demonstrators only."""
    from tqdm import tqdm

    out: dict[str, Any] = {"arms": {}}
    for arm in args.arm or ("right",):
        cfg = model_config("mlp", arm, args.seed, args.configs, variant)
        d, _ = prepare(data.for_arm(arm), cfg, "--select")
        held = withheld_demonstrator(d.demonstrators(), args.seed)
        train = d.select(d.demonstrator != held)
        n = len(cfg.select.candidates) * len(train.demonstrators())
        with tqdm(total=n, unit="fit", desc=f"select {arm}") as bar:
            chosen, rows = select_mlp(train, cfg, cfg.select.candidates, cfg.select.sigma_floor,
                                      cfg.select.max_nonpositive, cfg.select.points, bar)  # fmt: skip
        out["arms"][arm] = {"chosen": chosen, "rows": rows, "withheld": held, "train": train.demonstrators()}
        out["chosen"] = chosen
    return out


def write_select(res: dict[str, Any], out: Path) -> tuple[Path, list[Path]]:
    sections = [(f"MLP selection ({arm} arm)", rep.select_table(r)) for arm, r in res["arms"].items()]
    report = write_report(out, "Vive → Baxter correspondence: the MLP selection rule", sections)
    (out / "results.json").write_text(json.dumps(rep.jsonable(res), indent=2))
    return report, []
