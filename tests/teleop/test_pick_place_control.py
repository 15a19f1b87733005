"""Controllability next to Table IV: the table, the rank correlation, the plot."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mimic.robots.baxter_model import NEUTRAL_RIGHT_RAD
from mimic.teleop.operator import HandRange
from mimic.teleop.pick_place import operator_bodies, true_ik_policy
from mimic.teleop.pick_place_control import (
    controllability_table,
    measure_controllability,
    plot_control_vs_success,
    rank_correlation,
)
from mimic.teleop.pick_place_report import TrialResult, table4_rows


def _rows() -> list[dict]:
    rs = [TrialResult("true-ik", 0, t, True, 7.0, "retreat", 0.01) for t in range(4)]
    rs += [TrialResult("linear", 0, t, t < 2, 20.0, "reach", 0.1) for t in range(4)]
    rs += [TrialResult("mlp", 0, t, False, 60.0, "reach", 0.2) for t in range(4)]
    return table4_rows(rs)


METRICS = {
    "true-ik": {"sigma_min_median": 0.9, "nonpositive_share": 0.0, "jitter_m": 0.013},
    "linear": {"sigma_min_median": 0.43, "nonpositive_share": 0.0, "jitter_m": 0.024},
    "mlp": {"sigma_min_median": 0.0, "nonpositive_share": 0.5, "jitter_m": 0.059},
}


def test_rank_correlation_is_spearmans_rho_with_average_ranks():
    assert rank_correlation([1, 2, 3, 4], [10, 20, 30, 40]) == pytest.approx(1.0)
    assert rank_correlation([1, 2, 3], [3, 2, 1]) == pytest.approx(-1.0)
    assert rank_correlation([1, 2, 3, 4], [1, 1, 2, 2]) == pytest.approx(math.sqrt(0.8))
    assert math.isnan(rank_correlation([1, 2], [1, 2])) and math.isnan(rank_correlation([1, 2, 3], [5, 5, 5]))


def test_controllability_table_lays_each_metric_next_to_the_success_rate():
    md = controllability_table(METRICS, _rows())
    assert "| mlp | 0.00 | 50.00 | 5.90 | 0 (0/4) |" in md
    assert "| linear | 0.43 | 0.00 | 2.40 | 50 (2/4) |" in md
    assert "offset from calibrated IK" not in md  # no policy has it: no column


def test_the_plot_is_one_panel_per_metric(tmp_path):
    path = plot_control_vs_success(METRICS, _rows(), tmp_path / "control.png")
    assert path is not None and path.stat().st_size > 5_000
    assert plot_control_vs_success({}, _rows(), tmp_path / "none.png") is None


def test_measured_controllability_of_a_frozen_arm_and_of_the_oracle():
    bodies = operator_bodies(2, 0)
    hr = HandRange(np.array([0.35, -0.3, -0.4]), np.array([0.6, 0.0, -0.1]), 1.0)
    frozen = measure_controllability(lambda: lambda s, op: NEUTRAL_RIGHT_RAD.copy(), bodies, hr, None)
    assert frozen["sigma_min_median"] == 0.0 and frozen["nonpositive_share"] == 1.0
    assert frozen["other_gain_median"] == 0.0 and "offset_from_calibrated_ik_m" not in frozen
    oracle = measure_controllability(true_ik_policy, bodies, hr, None, reference=true_ik_policy)
    assert oracle["sigma_min_median"] > 0.3 and oracle["nonpositive_share"] == 0.0
    assert oracle["other_gain_median"] < 1e-6 and oracle["offset_from_calibrated_ik_m"] < 0.01
