"""``mimic train pilqr --init-tracking``: the initial controller replays method 1's joint targets."""

from __future__ import annotations

import numpy as np
import pytest

from mimic.errors import ConfigError
from mimic.policies.mop_tracking.policy import TrackingConfig, TrackingPolicy, expected_shapes
from mimic.policies.pilqr.mop import LAYOUT
from mimic.policies.pilqr.train import tracking_controller


def _checkpoint(tmp_path, episode: int, frames: int = 50):
    rng = np.random.default_rng(0)
    t = {k: rng.normal(size=s) for k, s in expected_shapes(frames).items()}
    return TrackingPolicy(TrackingConfig("ds", episode), t, {"frames": frames}).save_pretrained(
        tmp_path / "c"
    ), t


def test_the_initial_controller_is_method_1s_targets_at_the_end_of_each_step(tmp_path):
    """One clock: the target of step t is method 1's target for the frame at the step's end (t + 1);
    the run starts (end of the lead-in) at method 1's target for frame 0."""
    ckpt, t = _checkpoint(tmp_path, episode=3)
    idx = np.array([0, 3, 6, 9, 12, 15])
    pol, start = tracking_controller(ckpt, 3, idx, 0.01)
    np.testing.assert_array_equal(pol.k, t["q_rad"][[3, 6, 9, 12, 15, 18]])
    np.testing.assert_array_equal(start, t["q_rad"][0])
    assert pol.K.shape == (6, 6, LAYOUT.dim) and not pol.K.any()
    np.testing.assert_array_equal(pol.Sigma, np.tile(0.01 * np.eye(6), (6, 1, 1)))


def test_another_takes_checkpoint_or_too_few_frames_is_named(tmp_path):
    ckpt, _ = _checkpoint(tmp_path, episode=3, frames=10)
    with pytest.raises(ConfigError, match="episode 3, but PILQR imitates episode 4"):
        tracking_controller(ckpt, 4, np.arange(5), 0.01)
    with pytest.raises(ConfigError, match="10 frames of joint targets, PILQR's horizon needs frame 15"):
        tracking_controller(ckpt, 3, np.arange(0, 15, 3), 0.01)
