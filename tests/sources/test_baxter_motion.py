"""baxter-motion: minimum-jerk math, limits and speed of the generated motion, the recorded frames."""

from __future__ import annotations

import numpy as np
import pytest

from mimic.errors import ConfigError
from mimic.sources.baxter_motion import BaxterMotionConfig, BaxterMotionSource, min_jerk


def test_min_jerk_boundary_conditions_and_peak_speed():
    qa, qb = np.array([0.0, 1.0]), np.array([2.0, -1.0])
    s = np.linspace(0, 1, 20001)
    q = min_jerk(qa, qb, s)
    ds = s[1] - s[0]
    v, acc = np.gradient(q, ds, axis=0), np.gradient(np.gradient(q, ds, axis=0), ds, axis=0)
    assert np.allclose(q[0], qa) and np.allclose(q[-1], qb)
    assert np.allclose(v[[0, -1]], 0, atol=1e-3) and np.allclose(acc[[1, -2]], 0, atol=1e-1)  # rest to rest
    assert np.allclose(
        np.abs(v).max(axis=0), 1.875 * np.abs(qb - qa), rtol=1e-6
    )  # peak 1.875 Δq / T at s = 1/2


@pytest.fixture(scope="module")
def source():
    src = BaxterMotionSource(BaxterMotionConfig(episode_s=3.0))
    yield src
    src.close()


def test_targets_are_smooth_within_the_margin_and_collision_free(source):
    c = source.config
    lo, hi = source.adapter.joint_limits()
    q0 = source.adapter.reset(0)["q_rad"]
    q = source.targets(q0, 600, np.random.default_rng(1))  # 30 s at 20 Hz
    assert q.shape == (600, 14)
    assert np.all(q >= np.minimum(lo + c.margin_rad, q0) - 1e-12) and np.all(
        q <= np.maximum(hi - c.margin_rad, q0) + 1e-12
    )
    speed = np.abs(np.diff(np.vstack([q0, q]), axis=0)) * c.fps
    assert speed.max() <= c.max_speed_rad_s * 1.001 and speed.max() > 0.5 * c.max_speed_rad_s
    assert not any(source._in_contact(x) for x in q[::5])
    assert np.std(q, axis=0).min() > 0.05  # every joint explores


def test_episode_frames_are_the_simulated_states_before_each_action(source):
    frames = list(source.episode(0, np.random.default_rng(3)))
    meta = source.episode_meta()
    assert len(frames) == 60 == meta["n_frames"] and len(meta["initial_state"]) == source.adapter.state_size()
    spec = source.spec()
    for f in frames[:2]:
        assert set(f) == set(spec.features) | {"task"}
        assert all(f[k].shape == tuple(spec.features[k]["shape"]) for k in spec.features)
    S = np.array([f["observation.state"] for f in frames])
    A = np.array([f["action"] for f in frames])
    assert np.abs(S[1:, :14] - A[:-1]).max() < 5e-3  # achieved ≈ commanded one control period later
    assert np.abs(S[1:, :14] - A[:-1]).max() > 0  # ... but it is the physics, not a copy
    assert spec.names("action")[0] == "right_s0" and spec.names("observation.state")[14] == "right_s0.vel"
    assert spec.meta["joint_limits"]["names"] == spec.names("action")


def test_bad_recipe_values_are_named():
    with pytest.raises(ConfigError, match="max_speed_rad_s must be > 0, got -1"):
        BaxterMotionConfig(max_speed_rad_s=-1)
    with pytest.raises(ConfigError, match="min_segment_s <= max_segment_s"):
        BaxterMotionConfig(min_segment_s=5, max_segment_s=1)


def test_recipe_file_and_options_reach_the_config(tmp_path):
    import argparse

    from mimic.sources.baxter_motion import make_source

    bad = tmp_path / "bad.toml"
    bad.write_text("[baxter-motion]\nepisode_s = 2.0\nmax_sped_rad_s = 1.0\n")
    with pytest.raises(ConfigError, match="max_sped_rad_s"):
        make_source(argparse.Namespace(config=bad, camera=None, episode_seconds=None))
    good = tmp_path / "good.toml"
    good.write_text("[baxter-motion]\nepisode_s = 2.0\nmargin_rad = 0.2\n")
    src = make_source(argparse.Namespace(config=good, camera=["frontview"], episode_seconds=3.0))
    assert (src.config.episode_s, src.config.margin_rad, src.config.cameras) == (3.0, 0.2, ("frontview",))
    assert "observation.images.frontview" in src.spec().features
    src.close()
