"""The TCN's spatial resolution measures of ``mimic eval mop --resolution`` on known embeddings."""

from __future__ import annotations

import numpy as np
import pytest

from mimic.eval.mop_resolution import candidate_measures, kendall_tau, resolution_curve, take_resolution
from mimic.policies.pilqr.mop import LAYOUT
from mimic.policies.pilqr.perturb import OFFSETS_M
from mimic.robots.ur10e_scene import BOX_NEAR_X_M

T = 5


def _run(shift_uv: tuple[float, float], w_scale: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A candidate whose pad is offset by ``shift_uv`` and whose embedding moves w_scale · |offset|."""
    X = np.zeros((T, LAYOUT.dim))
    X[:, LAYOUT.w.start] = w_scale * np.hypot(*shift_uv)
    heads = np.zeros((T, 3))
    heads[:, 0] = BOX_NEAR_X_M + 0.3 + shift_uv[0]
    heads[:, 1] = shift_uv[1]
    return X, np.zeros((T, 6)), heads


def test_curve_and_rank_correlation_of_an_embedding_blind_sideways():
    """u offsets move the embedding by 2·d, v offsets not at all: the curve says so, τ is below 1."""
    runs = {"imitation": _run((0.0, 0.0), 2.0)}
    for d in OFFSETS_M:
        for s in (1, -1):
            runs[f"u{'+' if s > 0 else '-'}{d * 100:.0f}cm"] = _run((s * d, 0.0), 2.0)
            runs[f"v{'+' if s > 0 else '-'}{d * 100:.0f}cm"] = _run((0.0, s * d), 0.0)
    uv = np.tile([0.3, 0.0], (T + 1, 1))
    m = candidate_measures(runs, np.zeros((T, LAYOUT.embed_dim)), uv)
    assert m["u+10cm"]["path_distance_m"] == pytest.approx(0.10)
    curve = resolution_curve(m)
    assert [p["embedding_distance"] for p in curve["u"]] == pytest.approx([2 * d for d in OFFSETS_M])
    assert [p["embedding_distance"] for p in curve["v"]] == pytest.approx([0.0] * 4)
    assert curve["u"][3]["tcn_increase"] == pytest.approx(T * 0.4**2)
    tau = kendall_tau(m)
    assert 0.0 < tau < 1.0
    u_only = {k: v for k, v in m.items() if not k.startswith("v")}
    assert kendall_tau(u_only) == pytest.approx(1.0)


def test_the_curve_counts_the_offsets_that_the_reward_prefers_to_the_imitation():
    """With the human's embedding at 0.1 along the axis the u offsets move (by 1 per m), the 2, 5 and
    10 cm u offsets are nearer to it than the imitation (at 0); 20 cm is as far (a tie is not
    counted); the v offsets do not move the embedding and tie."""
    runs = {"imitation": _run((0.0, 0.0), 2.0)}
    for d in OFFSETS_M:
        for s in (1, -1):
            runs[f"u{'+' if s > 0 else '-'}{d * 100:.0f}cm"] = _run((s * d, 0.0), 1.0)
            runs[f"v{'+' if s > 0 else '-'}{d * 100:.0f}cm"] = _run((0.0, s * d), 0.0)
    v = np.zeros((T, LAYOUT.embed_dim))
    v[:, 0] = 0.1
    curve = resolution_curve(candidate_measures(runs, v, np.tile([0.3, 0.0], (T + 1, 1))))
    assert [p["beats_imitation"] for p in curve["u"]] == [1.0, 1.0, 1.0, 0.0]
    assert [p["beats_imitation"] for p in curve["v"]] == [0.0] * 4
    assert curve["u"][0]["tcn_increase"] == pytest.approx(T * ((0.02 - 0.1) ** 2 - 0.1**2))


def test_the_ceiling_names_the_candidate_nearest_the_human_path():
    """A perfect reward ranks by the pad's distance to the human's path: the imitation is its cheapest
    candidate unless another candidate runs nearer (here an imitation lagging 3 cm behind, and the
    path run a step early 0.5 cm off). The height counts: a pad raised 3 cm is off the path even
    where it runs nearer in the floor plane."""

    def runs_around(lag_m: float) -> dict:
        raised = _run((0.004, 0.0), 1.0)
        raised[2][:, 2] += 0.03
        runs = {"imitation": _run((lag_m, 0.0), 1.0), "shift-1": _run((0.005, 0.0), 1.0), "raised": raised}
        for d in OFFSETS_M:
            for s in (1, -1):
                runs[f"u{'+' if s > 0 else '-'}{d * 100:.0f}cm"] = _run((lag_m + s * d, 0.0), 1.0)
                runs[f"v{'+' if s > 0 else '-'}{d * 100:.0f}cm"] = _run((lag_m, s * d), 1.0)
        return runs

    v = np.zeros((T, LAYOUT.embed_dim))
    uv = np.tile([0.3, 0.0], (T + 1, 1))
    res = take_resolution(runs_around(0.03), v, uv)
    assert res["measures"]["raised"]["path_distance_m"] == pytest.approx(0.004)
    assert res["measures"]["raised"]["path_distance_3d_m"] == pytest.approx(np.hypot(0.004, 0.03))
    assert res["closest_to_path"] == "shift-1" and res["imitation_closest"] is False
    res = take_resolution(runs_around(0.0), v, uv)
    assert res["closest_to_path"] == "imitation" and res["imitation_closest"] is True
