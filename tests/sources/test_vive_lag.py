"""The trainer lag estimated from the data alone; lag-aligned pairs."""

from __future__ import annotations

import numpy as np
import pytest

from mimic.errors import DatasetError
from mimic.sources import vive_body as vb
from mimic.sources import vive_trainer as vt
from mimic.sources.vive import ViveBaxterConfig, ViveBaxterSource
from mimic.sources.vive_lag import align_pairs, estimate_lag

FPS = 40.0


def test_a_known_shift_is_recovered_below_one_frame():
    rng = np.random.default_rng(0)
    t = np.arange(1600) / FPS
    hand = np.stack([np.sin(0.7 * t + k) + 0.5 * np.sin(1.9 * t + 2 * k) for k in range(3)], axis=1) * 0.2
    lag = 0.2875  # not a whole number of frames
    eef = 1.6 * np.stack([np.interp(t - lag, t, hand[:, j]) for j in range(3)], axis=1)
    eef += 0.002 * rng.standard_normal(eef.shape)
    assert estimate_lag(hand, eef, FPS) == pytest.approx(lag, abs=0.006)


def test_trainer_delay_is_estimated_from_the_vive_and_end_effector_tracks():
    """The simulated trainer's delay (reaction lag + follower's 2/ω_n) from the measured tracks only."""
    src = ViveBaxterSource(ViveBaxterConfig())
    errs = []
    for d in range(3):
        body, rng = src.body(d), np.random.default_rng(10 + d)
        hand_p, hand_r = vb.controlling_hand_motion(
            body, "right", vt.human_start_b(body, "right"), 1200, 1 / FPS, rng
        )
        vive, _ = vb.vive_measure(vb.body_to_world(body, hand_p, hand_r), 1 / FPS, rng)
        tr = vt.trainer_targets(vt.WorkspaceMap(body, "right"), hand_p, hand_r, 1 / FPS, rng)
        truth = tr.lag_s.mean() + vt.TrainerParams().smoothing_delay_s
        errs.append(estimate_lag(vive[:, :3], tr.target_pos_m, FPS) - truth)
    assert np.sqrt(np.mean(np.square(errs))) < 0.08, errs


def test_aligned_pairs_undo_the_delay_and_drop_the_tail():
    t = np.arange(400) / FPS
    Y = np.stack([np.sin(t), np.cos(0.5 * t)], axis=1)
    Y_late = np.stack([np.interp(t - 0.25, t, Y[:, j]) for j in range(2)], axis=1)
    A, m = align_pairs(Y_late, 0.25, FPS)
    assert m == 400 - 10
    np.testing.assert_allclose(A[20:], Y[20:m], atol=1e-3)


def test_too_short_a_session_is_reported():
    with pytest.raises(DatasetError, match="at least 160 frames"):
        estimate_lag(np.zeros((50, 3)), np.zeros((50, 3)), FPS)
