"""Controllability of a correspondence (mimic.eval.correspondence_control), checked on known maps."""

from __future__ import annotations

import numpy as np
import pytest

from mimic.eval.correspondence_control import controllability, hand_still_jitter, jacobians


def _linear(A: np.ndarray, B: np.ndarray, c: np.ndarray):
    """grip = A · right hand + B · left hand + c (state layout: left 0:7, right 7:14)."""
    return lambda s: A @ s[7:10] + B @ s[0:3] + c


def test_a_linear_map_has_its_exact_singular_values_and_eigenvalues():
    rng = np.random.default_rng(0)
    U, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    V, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    A = U @ np.diag([1.5, 0.8, 0.25]) @ V.T
    B = np.diag([0.3, 0.0, 0.0])
    states = rng.normal(0, 0.2, (7, 14))
    J_own, J_other = jacobians(_linear(A, B, np.ones(3)), states)
    np.testing.assert_allclose(J_own, np.broadcast_to(A, (7, 3, 3)), atol=1e-10)
    np.testing.assert_allclose(J_other, np.broadcast_to(B, (7, 3, 3)), atol=1e-10)
    c = controllability(_linear(A, B, np.ones(3)), states)
    assert c.sigma_min_median == pytest.approx(0.25, abs=1e-9)
    assert c.other_gain_median == pytest.approx(0.3, abs=1e-9)
    want = float(np.any(np.linalg.eigvals(A).real <= 0))
    assert c.nonpositive_eig_share == want
    assert np.isnan(c.jitter_own_m) and np.isnan(c.offset_m)


def test_a_reflected_axis_is_a_non_positive_eigenvalue_and_a_flat_one_a_zero_singular_value():
    states = np.zeros((4, 14))
    flip = controllability(_linear(np.diag([1.0, -1.0, 1.0]), np.zeros((3, 3)), np.zeros(3)), states)
    assert flip.nonpositive_eig_share == 1.0 and flip.sigma_min_median == pytest.approx(1.0)
    flat = controllability(_linear(np.diag([1.0, 0.0, 1.0]), np.zeros((3, 3)), np.zeros(3)), states)
    assert flat.sigma_min_median == pytest.approx(0.0, abs=1e-12) and flat.nonpositive_eig_share == 1.0
    ident = controllability(_linear(np.eye(3), np.zeros((3, 3)), np.zeros(3)), states)
    assert ident.nonpositive_eig_share == 0.0 and ident.other_gain_median == 0.0


def test_jitter_is_the_gain_times_the_drift_and_the_offset_the_distance():
    drift = np.array([[0.01, 0.0, 0.0], [-0.01, 0.0, 0.0]])  # RMS 1 cm about the mean
    grip = _linear(2.0 * np.eye(3), 0.5 * np.eye(3), np.zeros(3))
    s = np.zeros(14)
    assert hand_still_jitter(grip, s, drift, np.arange(7, 10)) == pytest.approx(0.02)
    c = controllability(grip, s[None], drift=drift, reference=lambda x: grip(x) + np.array([0.0, 0.03, 0.04]))
    assert c.jitter_own_m == pytest.approx(0.02) and c.jitter_other_m == pytest.approx(0.005)
    assert c.offset_m == pytest.approx(0.05)
