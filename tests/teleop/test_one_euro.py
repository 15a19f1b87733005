"""The One Euro filter (Casiez et al. 2012) against a plain low-pass, and its jitter reduction."""

from __future__ import annotations

import numpy as np
import pytest

from mimic.errors import ConfigError
from mimic.teleop.one_euro import OneEuroConfig, OneEuroFilter


def test_with_beta_zero_it_is_the_first_order_low_pass():
    dt, fc = 0.01, 1.0
    x = np.random.default_rng(0).standard_normal((500, 3))
    f = OneEuroFilter(OneEuroConfig(min_cutoff_hz=fc, beta=0.0), dt)
    got = np.array([f(v) for v in x])
    a = 1.0 / (1.0 + 1.0 / (2 * np.pi * fc * dt))
    ref = [x[0]]
    for v in x[1:]:
        ref.append(a * v + (1 - a) * ref[-1])
    np.testing.assert_allclose(got, np.array(ref), atol=1e-12)
    # white noise through an EMA keeps alpha / (2 - alpha) of its variance
    long = np.random.default_rng(1).standard_normal((20000, 1))
    f.reset()
    y = np.array([f(v) for v in long])[100:]
    assert y.var() == pytest.approx(a / (2 - a), rel=0.1)


def test_speed_raises_the_cutoff_so_a_ramp_lags_less():
    dt = 0.01
    ramp = np.arange(300)[:, None] * dt * 1.0  # 1 rad/s
    lag = {}
    for beta in (0.0, 2.0):
        f = OneEuroFilter(OneEuroConfig(beta=beta), dt)
        lag[beta] = float(ramp[-1, 0] - [f(v) for v in ramp][-1][0])
    assert lag[2.0] < 0.5 * lag[0.0]


def test_disabled_passes_through_and_bad_values_are_named():
    f = OneEuroFilter(OneEuroConfig(enabled=False), 0.01)
    x = np.array([1.0, 2.0])
    np.testing.assert_array_equal(f(x), x)
    with pytest.raises(ConfigError, match=r"beta >= 0, got 1\.0, 1\.0, -1"):
        OneEuroConfig(beta=-1)
