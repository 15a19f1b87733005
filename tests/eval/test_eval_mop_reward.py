"""Reward specificity: the one-positive ROC AUC, displaced paths, bootstrap intervals."""

from __future__ import annotations

import numpy as np
import pytest

from mimic.eval.mop_metrics import mean_interval
from mimic.eval.mop_reward import TakeSpecificity, displaced_paths, roc_auc_one_positive, summarize
from mimic.robots.ur10e_scene import BOX_DEPTH_M, BOX_WIDTH_M


def test_auc_is_the_mann_whitney_rank_of_the_positive():
    rng = np.random.default_rng(0)
    neg = rng.normal(size=30)
    for pos in (-5.0, 5.0, 0.1, neg[3]):
        # direct: over all (positive, negative) pairs, 1 if the positive is lower, ½ if tied
        pairs = [1.0 if pos < c else 0.5 if pos == c else 0.0 for c in neg]
        assert roc_auc_one_positive(pos, neg) == pytest.approx(np.mean(pairs))
    assert roc_auc_one_positive(-5.0, neg) == 1.0 and roc_auc_one_positive(5.0, neg) == 0.0
    from sklearn.metrics import roc_auc_score  # the library's ROC area, lower cost = positive

    pos = 0.1
    y = np.r_[1, np.zeros(len(neg))]
    assert roc_auc_one_positive(pos, neg) == pytest.approx(roc_auc_score(y, -np.r_[pos, neg]))


def test_displaced_paths_have_the_asked_offsets_inside_the_box():
    t = np.linspace(0, 1, 40)
    uv = np.stack([0.45 + 0.1 * np.sin(6 * t), 0.1 * np.cos(6 * t)], 1)  # well inside: no clipping
    paths, d = displaced_paths(uv, 20, (0.05, 0.2), np.random.default_rng(0))
    np.testing.assert_allclose(d, np.linspace(0.05, 0.2, 20), atol=1e-9)
    off = paths - uv[None]
    np.testing.assert_allclose(off, off[:, :1, :].repeat(40, 1), atol=1e-12)  # a constant shift
    far, d_far = displaced_paths(uv, 20, (0.05, 0.4), np.random.default_rng(1))
    assert far[..., 0].min() >= 0.02 and far[..., 0].max() <= BOX_DEPTH_M - 0.02
    assert np.abs(far[..., 1]).max() <= BOX_WIDTH_M / 2 - 0.02
    assert np.all(d_far <= np.linspace(0.05, 0.4, 20) + 1e-9)  # clipping only shortens


def test_bootstrap_interval_brackets_the_mean_and_shrinks_with_more_takes():
    rng = np.random.default_rng(0)
    few, many = rng.normal(0.6, 0.1, 6), rng.normal(0.6, 0.1, 200)
    m, lo, hi = mean_interval(few)
    assert lo < m < hi and m == pytest.approx(few.mean())
    _, lo2, hi2 = mean_interval(many)
    assert hi2 - lo2 < 0.5 * (hi - lo) and lo2 < 0.6 < hi2
    assert np.isnan(mean_interval([0.5])[1])


def test_summary_curve_bins_relative_costs():
    take = TakeSpecificity(0, "scrub", "0", 10.0, np.array([11.0, 12.0, 9.0, 20.0]),
                           np.array([0.05, 0.15, 0.12, 0.35]), 0.03)  # fmt: skip
    s = summarize([take, take])
    assert s["auc"][0] == pytest.approx(0.75)
    bins = {tuple(c["displacement_m"]): c for c in s["relative_cost_by_displacement"]}
    assert bins[(0.1, 0.2)]["relative_cost"][0] == pytest.approx(0.05)  # (12 − 10)/10 and (9 − 10)/10
    assert bins[(0.3, 0.45)]["n"] == 2
