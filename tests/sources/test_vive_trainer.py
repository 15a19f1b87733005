"""The trainer's heavy-arm follower (exact discretisation) and the quaternion check of `record`."""

from __future__ import annotations

import numpy as np
import pytest

from mimic.data.kinds.vive_baxter import check_quaternions
from mimic.errors import DatasetError
from mimic.sources.vive_trainer import TrainerParams, critically_damped


@pytest.mark.parametrize("hz", [0.5, 2.5, 6.0, 20.0])
def test_the_follower_is_the_exact_critically_damped_step_response_at_every_accepted_rate(hz):
    dt, n = 1.0 / 40, 400
    x = np.zeros((n, 2))
    x[1:] = [1.0, -2.0]  # a step held from frame 1
    y = critically_damped(x, 2 * np.pi * hz, dt)
    w, t = 2 * np.pi * hz, dt * np.arange(n - 1)
    exact = 1.0 - (1.0 + w * (t + dt)) * np.exp(-w * (t + dt))  # frame i answers the step held since frame 1
    np.testing.assert_allclose(y[1:, 0], exact, atol=1e-12)
    np.testing.assert_allclose(y[1:, 1], -2.0 * exact, atol=1e-12)
    assert np.all(np.diff(y[:, 0]) >= -1e-15) and y[:, 0].max() <= 1.0  # no overshoot, no divergence


def test_the_follower_stays_bounded_on_noise_at_the_top_rate():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(4000, 3))
    y = critically_damped(x, 2 * np.pi * 20.0, 1.0 / 40)
    assert np.all(np.isfinite(y)) and np.abs(y).max() < 5.0
    with pytest.raises(ValueError, match=r"smoothing_hz must be in \[0.5, 20.0\], got 25"):
        TrainerParams(smoothing_hz=25)


def test_a_zero_norm_quaternion_is_named_not_a_crash():
    q = np.array([[0.0, 0.0, 0.0, 2.0], [0.0, 0.0, 0.0, 0.0], [np.nan, 0, 0, 1]])
    with pytest.raises(DatasetError, match=r"trainer hand target: 2 frame\(s\) have a zero-norm or non-finite "
                       r"quaternion \(first: frame 1, \[0.0, 0.0, 0.0, 0.0\]\)"):  # fmt: skip
        check_quaternions(q, "trainer hand target")
    np.testing.assert_allclose(check_quaternions(q[:1], "x"), [[0, 0, 0, 1.0]])
