"""Reward specificity (beyond the thesis): does the TCN cost single out an imitation of the human?

For one held-out take, on PILQR's own simulator, camera, TCN and cost (``MopSim``, eq. 4.2 with
the weights of the PILQR config):

* the **imitation**: the human's *true* mop path sampled at the control rate (the ``horizon``
  steps PILQR imitates), IK of the mop joint as method 1 does, the joint targets played open loop;
  its TCN cost ``c*`` = the eq. 4.2 term summed over the steps;
* ``n`` **displaced controllers**: the same path shifted by a constant offset of length
  ``d_i = linspace(d_min, d_max, n)`` in a direction drawn uniformly (seeded per take), clipped into
  the box (2 cm margin), same IK and rollout: costs ``c_i`` and the realised mean distance from the
  human's path (clipping can make it shorter than ``d_i``).

AUC (one positive against ``n`` negatives, the Mann-Whitney form of the ROC area):
``(#{c_i > c*} + ½ #{c_i = c*}) / n``: the probability that the reward ranks the imitation above a
displaced controller drawn at random. 1 = the reward singles out the imitation, 0.5 = it cannot tell.
The curve: ``(c_i − c*) / c*`` against the realised displacement.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mimic.errors import DatasetError
from mimic.eval.mop_metrics import mean_interval
from mimic.policies.mop_tracking.ik import solve_waypoints
from mimic.policies.mop_tracking.pipeline import waypoints_world
from mimic.policies.pilqr.config import PilqrConfig
from mimic.policies.pilqr.mop import MopSim, human_embeddings
from mimic.policies.pilqr.rollout import make_cost
from mimic.robots.ur10e_scene import BOX_DEPTH_M, BOX_NEAR_X_M, BOX_WIDTH_M, HOME_Q_RAD

BOX_MARGIN_M = 0.02


@dataclass(frozen=True)
class TakeSpecificity:
    episode: int
    task: str
    demonstrator: str
    imitation_cost: float  # c*: eq. 4.2 TCN term of the imitation, summed over the horizon
    displaced_cost: np.ndarray  # (n,) c_i
    displacement_m: np.ndarray  # (n,) realised mean distance of each displaced path from the human's
    imitation_distance_m: float  # the imitation's own mean distance (robot mop vs human's; PD lag, IK)

    @property
    def auc(self) -> float:
        return roc_auc_one_positive(self.imitation_cost, self.displaced_cost)


def roc_auc_one_positive(positive_cost: float, negative_costs: np.ndarray) -> float:
    """ROC AUC of ranking one positive (lower cost is better) against negatives; ties count ½."""
    c = np.asarray(negative_costs, float)
    return float((np.sum(c > positive_cost) + 0.5 * np.sum(c == positive_cost)) / len(c))


def displaced_paths(
    uv_m: np.ndarray, n: int, d_range_m: tuple[float, float], rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """``n`` copies of the path (T, 2) shifted by ``linspace(*d_range_m, n)`` in random directions,
    clipped into the box: ``(paths (n, T, 2), realised mean displacement (n,))``."""
    d = np.linspace(*d_range_m, n)
    phi = rng.uniform(0.0, 2 * np.pi, n)
    offsets = d[:, None] * np.stack([np.cos(phi), np.sin(phi)], 1)
    lo = np.array([BOX_MARGIN_M, -BOX_WIDTH_M / 2 + BOX_MARGIN_M])
    hi = np.array([BOX_DEPTH_M - BOX_MARGIN_M, BOX_WIDTH_M / 2 - BOX_MARGIN_M])
    paths = np.clip(uv_m[None] + offsets[:, None, :], lo, hi)
    return paths, np.linalg.norm(paths - uv_m[None], axis=2).mean(axis=1)


def play(sim: MopSim, q_targets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Open-loop joint targets (T, 6) from the home reset: states ``x_0..x_T`` and mop-head (u, v)."""
    X, heads = [sim.reset()], []
    for q in q_targets:
        X.append(sim.step(q))
        p = sim.robot.observe()["mop_head_pos"]
        heads.append([p[0] - BOX_NEAR_X_M, p[1]])
    return np.array(X), np.array(heads)


def take_specificity(
    root: str | Path,
    episode: int,
    sim: MopSim,
    cfg: PilqrConfig,
    *,
    n: int = 20,
    d_range_m: tuple[float, float] = (0.05, 0.4),
    seed: int = 0,
) -> TakeSpecificity:
    """Cost of the imitation and of ``n`` displaced controllers for one take (see the module doc)."""
    human = human_embeddings(root, episode, sim.tcn, cfg.horizon, cfg.control_hz)
    if human.mop_box_uvz_m is None:
        raise DatasetError(f"{root}: episode {episode} has no ground truth (observation.environment_state)")
    uv = human.mop_box_uvz_m[:, :2]
    cost = make_cost(cfg, human.v)

    def tcn_cost(path_uv: np.ndarray) -> tuple[float, np.ndarray]:
        q = solve_waypoints(waypoints_world(path_uv), HOME_Q_RAD).q_rad
        X, heads = play(sim, q)
        return float(cost.terms(X[None, :-1])["tcn"].sum()), heads

    c_star, heads = tcn_cost(uv)
    paths, dist = displaced_paths(uv, n, d_range_m, np.random.default_rng([seed, episode]))
    costs = np.array([tcn_cost(p)[0] for p in paths])
    return TakeSpecificity(
        episode, human.task, human.demonstrator, c_star, costs, dist,
        float(np.linalg.norm(heads - uv, axis=1).mean()),
    )  # fmt: skip


def summarize(takes: list[TakeSpecificity], bins_m: tuple[float, ...] = (0.0, 0.1, 0.2, 0.3, 0.45)) -> dict:
    """Mean AUC over takes with a 95 % bootstrap interval, and the relative cost by displacement bin."""
    auc = mean_interval([t.auc for t in takes])
    rel = np.concatenate([(t.displaced_cost - t.imitation_cost) / t.imitation_cost for t in takes])
    dist = np.concatenate([t.displacement_m for t in takes])
    curve = []
    for lo, hi in itertools.pairwise(bins_m):
        sel = (dist >= lo) & (dist < hi)
        if sel.any():
            m, a, b = mean_interval(rel[sel])
            curve.append({"displacement_m": [lo, hi], "n": int(sel.sum()), "relative_cost": [m, a, b]})
    return {"takes": len(takes), "auc": list(auc), "relative_cost_by_displacement": curve}
