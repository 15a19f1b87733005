"""``mimic train pilqr --select-weights``: the cost weights by a stated rule, on training takes only.

The thesis's α, β, γ, a, b are "empirically chosen". Here they are chosen by the criterion written in
``policies/pilqr.toml`` (table ``[select]``), before any result is looked at:

    maximise, over the grid, the mean over *training* takes (people the TCN did not hold out) of the
    imitation's ROC AUC against the declared perturbations (:mod:`.perturb`): the share of
    perturbations whose cost is above the imitation's (ties count ½).

Ties of the criterion go to the first grid point in the order the grid is written (so the simplest
setting listed first wins). The held-out people's takes are never read. Writes ``weights.json`` (the
chosen weights, the criterion's value, per-take AUCs, the grid) and ``pilqr.toml`` (the recipe with
the chosen ``[cost]``) into ``--out``; train with ``--config OUT/pilqr.toml``.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
from pathlib import Path
from typing import Any

import numpy as np

from mimic.data.io import load_dataset
from mimic.data.spec import read_episode_meta
from mimic.errors import ConfigError, DatasetError
from mimic.policies.mop_tracking.pipeline import load_episode, track_human
from mimic.policies.pilqr.config import PilqrConfig, SelectConfig
from mimic.policies.pilqr.mop import MopSim, human_embeddings
from mimic.policies.pilqr.perturb import candidate_rollouts, human_uv_at_steps
from mimic.policies.pilqr.rollout import make_cost

Rollouts = dict[str, tuple[np.ndarray, np.ndarray]]


def training_episodes(root: Path, held_out: list[str]) -> list[int]:
    """Episodes whose demonstrator the TCN did not hold out (in dataset order)."""
    ds = load_dataset(root)
    metas = read_episode_meta(root)
    n = int(ds.meta.total_episodes)
    return [
        k for k in range(n) if str(metas[k].get("demonstrator", "") if k < len(metas) else "") not in held_out
    ]


def take_path(root: Path, episode: int) -> tuple[np.ndarray, np.ndarray]:
    """The human's mop path per video frame (box frame u, v) and which frames have it: the ground
    truth of simulated footage, else method 1's MIL track."""
    _, env, _, _ = load_episode(root, episode)
    ok = np.all(np.isfinite(env[:, :2]), axis=1)
    if np.any(ok):
        return env[:, :2], ok
    track = track_human(root, episode)
    return track.uv_m, np.asarray(track.ok, bool)


def grid(sel: SelectConfig) -> list[dict[str, float]]:
    """The weight settings tried, in the order written (α, β not both 0; a2 ≥ a1)."""
    out = []
    for a, b, g, a1, a2, zo, burn in itertools.product(
        sel.alpha, sel.beta, sel.gamma, sel.a1, sel.a2, sel.z_offset, sel.burn_in_steps
    ):
        if (a == 0 and b == 0) or a2 < a1:
            continue
        out.append(
            {"alpha": a, "beta": b, "gamma": g, "a1": a1, "a2": a2, "z_offset": zo, "burn_in_steps": burn}
        )
    return out


def total_costs(cfg: PilqrConfig, v: np.ndarray, runs: Rollouts) -> dict[str, float]:
    """Each candidate's total cost under ``cfg``'s weights (as PILQR's cost: states x_0..x_{T-1})."""
    cost = make_cost(cfg, v)
    return {k: float(cost(X[None], U[None]).l.sum()) for k, (X, U) in runs.items()}


def imitation_auc(costs: dict[str, float]) -> float:
    """Share of perturbations costing more than the imitation (ties ½)."""
    c0 = costs["imitation"]
    others = np.array([c for k, c in costs.items() if k != "imitation"])
    return float(np.mean((others > c0) + 0.5 * (others == c0)))


def with_weights(cfg: PilqrConfig, w: dict[str, float]) -> PilqrConfig:
    return dataclasses.replace(cfg, cost=dataclasses.replace(cfg.cost, **{k: type(getattr(cfg.cost, k))(x)
                                                                            for k, x in w.items()}))  # fmt: skip


def select(cfg: PilqrConfig, takes: dict[int, tuple[np.ndarray, Rollouts]]) -> dict[str, Any]:
    """The grid point maximising the mean training-take AUC (first one on ties); its per-take AUCs."""
    best: dict[str, Any] | None = None
    for w in grid(cfg.select):
        c = with_weights(cfg, w)
        aucs = {k: imitation_auc(total_costs(c, v, runs)) for k, (v, runs) in takes.items()}
        value = float(np.mean(list(aucs.values())))
        if best is None or value > best["criterion"]:
            best = {"weights": w, "criterion": value, "auc_per_take": aucs}
    if best is None:
        raise ConfigError("select: the grid is empty (alpha and beta both 0, or every a2 < a1)")
    return best


def collect(
    args: Any, cfg: PilqrConfig, tcn: Any, held_out: list[str]
) -> dict[int, tuple[np.ndarray, Rollouts]]:
    """(v, candidate rollouts) of every training take; refuses fewer than two."""
    from tqdm import tqdm

    root = Path(args.dataset)
    eps = training_episodes(root, held_out)
    if len(eps) < 2:
        raise DatasetError(
            f"{root}: --select-weights needs at least two training takes (people the TCN did not hold out), "
            f"found {len(eps)} (held out: {', '.join(held_out) or 'none'})"
        )
    sim = MopSim(str(Path(args.tcn).resolve()), cfg.control_hz, cfg.image_size)
    out = {}
    try:
        for k in tqdm(eps, desc="select weights: training takes", unit="take"):
            human = human_embeddings(root, k, tcn, cfg.horizon, cfg.control_hz)
            uv_frames, ok = take_path(root, k)
            uv = human_uv_at_steps(uv_frames, ok, human.frame_index, f"{root} episode {k}")
            out[k] = (human.v, candidate_rollouts(sim, uv, cfg.horizon))
    finally:
        sim.close()
    return out


def toml_text(cfg: PilqrConfig, header: str) -> str:
    """A recipe file of ``cfg`` (scalars and flat tables only)."""

    def val(x: Any) -> str:
        if isinstance(x, bool):
            return "true" if x else "false"
        if isinstance(x, str):
            return json.dumps(x)
        if isinstance(x, list):
            return "[" + ", ".join(val(i) for i in x) + "]"
        return repr(x)

    d = dataclasses.asdict(cfg)
    lines = [f"# {line}" for line in header.splitlines()]
    lines += [f"{k} = {val(x)}" for k, x in d.items() if not isinstance(x, dict)]
    for table in (k for k, x in d.items() if isinstance(x, dict)):
        lines += ["", f"[{table}]"] + [f"{k} = {val(x)}" for k, x in d[table].items()]
    return "\n".join(lines) + "\n"


def write_selection(out: Path, cfg: PilqrConfig, result: dict[str, Any], n_grid: int) -> PilqrConfig:
    """``weights.json`` and ``pilqr.toml`` in ``out`` (written whole, after the selection)."""
    chosen = with_weights(cfg, result["weights"])
    out.mkdir(parents=True, exist_ok=True)
    doc = {**result, "criterion_name": "mean over training takes of the imitation's AUC against the declared "
           "perturbations (ties 1/2; grid order breaks ties)", "grid_points": n_grid,
           "cost": dataclasses.asdict(chosen.cost)}  # fmt: skip
    doc["auc_per_take"] = {str(k): v for k, v in result["auc_per_take"].items()}
    (out / "weights.json").write_text(json.dumps(doc, indent=1))
    header = f"policies/pilqr.toml with [cost] chosen by `mimic train pilqr --select-weights` (criterion {result['criterion']:.4f})"
    (out / "pilqr.toml").write_text(toml_text(chosen, header))
    return chosen
