"""Where the TCN reward sees the mop: embedding distance against the pad's displacement, per axis.

For a take, the imitation and the declared perturbations (:mod:`mimic.policies.pilqr.perturb`) are
executed open loop under one start and one clock through PILQR's own ``MopSim`` (the robot's
first-person view embedded by the TCN at every state). Per candidate:

* ``embedding_distance``: mean over steps of ``‖w_c,t − w_imitation,t‖`` (unit-sphere embeddings,
  in [0, 2]): how far the robot's view moved in embedding space;
* ``tcn_term``: ``Σ_t ‖w_c,t − v_t‖²`` against the human's third-person embeddings (eq. 4.2 with
  α = 1, β = 0): the reward's view of the candidate;
* ``path_distance_m``: mean over steps of the pad's floor distance to the human's path.

:func:`resolution_curve` gives, per axis (``u``: the robot's forward, ``v``: sideways) and offset
(2, 5, 10, 20 cm, both signs averaged), the embedding distance, the TCN term's increase over the
imitation's and the share of the two offsets whose TCN term is below the imitation's (0.5 over many
takes: the reward cannot tell that offset from the human's path); :func:`kendall_tau` the rank
correlation of the TCN term with the path distance over all candidates of a take (1: the reward
orders every candidate as the distance to the human does).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mimic.policies.pilqr.mop import LAYOUT
from mimic.policies.pilqr.perturb import OFFSETS_M
from mimic.robots.ur10e_scene import BOX_NEAR_X_M

Runs = dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]


def candidate_measures(runs: Runs, v: np.ndarray, uv: np.ndarray) -> dict[str, dict[str, float]]:
    """Per candidate: embedding distance to the imitation, TCN term, distance to the human's path
    (in the floor plane, and with the height)."""
    w0 = runs["imitation"][0][:, LAYOUT.w]
    z0 = runs["imitation"][2][:, 2]  # the pad on the floor: the imitation runs at the working height
    human_xy = np.stack([uv[: len(w0), 0] + BOX_NEAR_X_M, uv[: len(w0), 1]], axis=1)
    out = {}
    for name, (X, _, heads) in runs.items():
        w = X[:, LAYOUT.w]
        d_xy = heads[:, :2] - human_xy
        out[name] = {
            "embedding_distance": float(np.linalg.norm(w - w0, axis=1).mean()),
            "tcn_term": float(np.sum((w - v[: len(w)]) ** 2)),
            "path_distance_m": float(np.linalg.norm(d_xy, axis=1).mean()),
            # with the height: the human's mop head on the floor, where the imitation's is
            "path_distance_3d_m": float(np.sqrt((d_xy**2).sum(axis=1) + (heads[:, 2] - z0) ** 2).mean()),
        }
    return out


def resolution_curve(measures: dict[str, dict[str, float]]) -> dict[str, list[dict[str, float]]]:
    """Per axis, per offset (both signs averaged): embedding distance, TCN-term increase, and the share
    of the two signed offsets whose TCN term is strictly below the imitation's."""
    base = measures["imitation"]["tcn_term"]
    curve: dict[str, list[dict[str, float]]] = {}
    for axis in ("u", "v"):
        rows = []
        for d in OFFSETS_M:
            names = [f"{axis}{s}{d * 100:.0f}cm" for s in "+-"]
            rows.append({
                "offset_m": d,
                "embedding_distance": float(np.mean([measures[n]["embedding_distance"] for n in names])),
                "tcn_increase": float(np.mean([measures[n]["tcn_term"] - base for n in names])),
                "beats_imitation": float(np.mean([measures[n]["tcn_term"] < base for n in names])),
            })  # fmt: skip
        curve[axis] = rows
    return curve


def kendall_tau(measures: dict[str, dict[str, float]]) -> float:
    """Kendall's τ-b of the TCN term against the path distance over a take's candidates."""
    from scipy.stats import kendalltau

    tcn = [m["tcn_term"] for m in measures.values()]
    dist = [m["path_distance_m"] for m in measures.values()]
    return float(kendalltau(tcn, dist).statistic)


def closest_to_path(measures: dict[str, dict[str, float]]) -> str:
    """The candidate whose pad runs nearest the human's path, height included (``path_distance_3d_m``:
    a raised pad is off the human's path too): the cheapest under a perfect reward.

    Where it is not the imitation (its open-loop run lags a fast stroke, so the path run a step
    early is nearer), no reward that ranks paths by their distance to the human's makes the
    imitation the cheapest candidate of that take.
    """
    return min(measures, key=lambda n: measures[n]["path_distance_3d_m"])


def take_resolution(runs: Runs, v: np.ndarray, uv: np.ndarray) -> dict[str, Any]:
    """Everything above for one take."""
    m = candidate_measures(runs, v, uv)
    closest = closest_to_path(m)
    return {
        "measures": m, "curve": resolution_curve(m), "kendall_tau": kendall_tau(m),
        "closest_to_path": closest, "imitation_closest": closest == "imitation",
    }  # fmt: skip
