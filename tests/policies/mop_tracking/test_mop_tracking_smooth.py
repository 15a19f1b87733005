"""The optional low-pass of the tracked path: identity at 0, removes jitter without lagging."""

from __future__ import annotations

import numpy as np
import pytest

from mimic.policies.mop_tracking.pipeline import smooth_path


def test_zero_sigma_is_the_raw_track() -> None:
    uv = np.random.default_rng(0).normal(size=(50, 2))
    np.testing.assert_array_equal(smooth_path(uv, 0.0, 30.0), uv)


def test_smoothing_removes_tracker_jitter_without_lag() -> None:
    t = np.arange(300) / 30.0
    truth = np.stack([0.4 + 0.2 * np.sin(2 * np.pi * 0.5 * t), 0.3 * np.cos(2 * np.pi * 0.5 * t)], 1)
    noisy = truth + np.random.default_rng(1).normal(0.0, 0.03, truth.shape)  # ~3 cm/frame jitter
    out = smooth_path(noisy, 0.05, 30.0)
    err_raw = np.linalg.norm(noisy - truth, axis=1).mean()
    err = np.linalg.norm(out - truth, axis=1).mean()
    assert err < 0.5 * err_raw
    lags = range(-5, 6)
    d = [np.linalg.norm(np.roll(out, L, axis=0)[10:-10] - truth[10:-10], axis=1).mean() for L in lags]
    assert list(lags)[int(np.argmin(d))] == 0  # zero phase: the smoothed path is not delayed


def test_negative_sigma_is_refused() -> None:
    with pytest.raises(ValueError, match=r"sigma_s must be >= 0, got -0\.1"):
        smooth_path(np.zeros((3, 2)), -0.1, 30.0)
