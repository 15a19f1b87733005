"""Per-operator calibration from Vive poses alone, body-normalised inputs, the population recipe keys."""

from __future__ import annotations

import numpy as np
import pytest

from mimic.config import from_dict
from mimic.errors import ConfigError
from mimic.sources import vive_body as vb
from mimic.sources.vive import ViveBaxterConfig, ViveBaxterSource
from mimic.sources.vive_calibration import (
    CalibrationError,
    measure_calibration,
    normalise_state,
    simulate_calibration,
    true_calibration,
)


def _perfect_holds(body: vb.OperatorBody, drop: float = 1.0) -> dict[str, dict[str, np.ndarray]]:
    """Exact arms-out / arms-down poses (straight arms, still head), room frame; ``drop`` scales the arms-down move."""
    head = body.neck_b() + np.array([vb.HEADSET_FORWARD_M, 0.0, body.eye_above_chin_m])
    rv = np.zeros((1, 3))
    holds = {}
    for pose in ("arms_out", "arms_down"):
        poses = {"headset": vb.body_to_world(body, head[None], rv)}
        for arm in ("left", "right"):
            s = body.shoulder_b(arm)
            if pose == "arms_out":
                p = s + np.array([0.0, vb.side_sign(arm) * body.reach_m, 0.0])
            else:
                p = s + np.array([0.0, vb.side_sign(arm) * body.reach_m * (1 - drop), -drop * body.reach_m])
            poses[arm] = vb.body_to_world(body, p[None], rv)
        holds[pose] = poses
    return holds


def test_calibration_of_exact_poses_is_the_body_itself():
    body = ViveBaxterSource(ViveBaxterConfig()).body(2)
    np.testing.assert_allclose(measure_calibration(_perfect_holds(body)), true_calibration(body), atol=1e-9)


def test_simulated_calibration_measures_reach_and_facing_within_a_few_cm():
    src = ViveBaxterSource(ViveBaxterConfig(demonstrators=8))
    err = np.array(
        [
            measure_calibration(simulate_calibration(src.body(d), np.random.default_rng(d)))
            - true_calibration(src.body(d))
            for d in range(8)
        ]
    )
    rms = np.sqrt((err**2).mean(0))
    assert rms[3] < 0.06 and abs(err[:, 3].mean()) < 0.04  # reach (soft elbows: slightly short)
    assert rms[4] < np.deg2rad(6.0)  # facing
    assert np.all(rms[:3] < 0.07)  # shoulder centre relative to the headset


def test_hands_not_moved_is_a_clear_error():
    body = ViveBaxterSource(ViveBaxterConfig()).body(0)
    with pytest.raises(
        CalibrationError,
        match=r"session 7: calibration pose cannot be measured.*left hand dropped 0\.000 m.*not moved",
    ):
        measure_calibration(_perfect_holds(body, drop=0.0), source="session 7")
    holds = _perfect_holds(body)
    del holds["arms_down"]["right"]
    with pytest.raises(CalibrationError, match="pose 'arms_down' has no 'right' samples"):
        measure_calibration(holds)


def test_normalised_state_puts_the_hand_in_units_of_reach_from_its_shoulder():
    body = ViveBaxterSource(ViveBaxterConfig()).body(1)
    cal = true_calibration(body)
    head_b = body.neck_b() + np.array([vb.HEADSET_FORWARD_M, 0.0, body.eye_above_chin_m])
    rv = vb.neutral_controller_rotation("right").as_rotvec()[None]
    hands = {
        "right": body.shoulder_b("right") + np.array([0.5, 0.0, -0.25]) * body.reach_m,
        "left": body.shoulder_b("left") + np.array([0.0, 0.0, -1.0]) * body.reach_m,
    }
    w = {k: vb.body_to_world(body, p[None], rv)[0] for k, p in hands.items()}
    head = vb.body_to_world(body, head_b[None], np.zeros((1, 3)))[0]
    from mimic.sources.vive import relative_state

    z = normalise_state(relative_state(w["left"], w["right"], head), cal)
    np.testing.assert_allclose(z[7:10], [0.5, 0.0, -0.25], atol=1e-9)
    np.testing.assert_allclose(z[0:3], [0.0, 0.0, -1.0], atol=1e-9)
    R = vb.neutral_controller_rotation("right").as_quat()
    np.testing.assert_allclose(np.abs(z[10:14] @ R), 1.0, atol=1e-9)  # facing removed from the rotation too
    batch = normalise_state(np.tile(relative_state(w["left"], w["right"], head), (3, 1)), cal)
    np.testing.assert_allclose(batch[1], z)


def test_one_row_path_equals_the_batch_path_on_random_rows():
    rng = np.random.default_rng(7)
    X = rng.normal(size=(50, 14))
    X[:, 3:7] /= np.linalg.norm(X[:, 3:7], axis=1, keepdims=True)
    X[:, 10:14] /= np.linalg.norm(X[:, 10:14], axis=1, keepdims=True)
    C = np.column_stack([rng.normal(size=(50, 3)) * 0.2, rng.uniform(0.5, 0.8, 50), rng.uniform(-3, 3, 50)])
    batch = normalise_state(X, C)
    rows = np.array([normalise_state(x, c) for x, c in zip(X, C, strict=True)])
    np.testing.assert_allclose(rows, batch, rtol=0, atol=1e-14)
    assert (batch[:, 13] >= 0).all() and (batch[:, 6] >= 0).all()  # w >= 0 on both paths


def test_population_and_trainer_are_typed_recipe_keys_with_ranges():
    cfg = from_dict(
        ViveBaxterConfig,
        {"population": {"stature_mean_m": 1.55, "stature_min_m": 1.4}, "trainer": {"lag_max_s": 0.2}},
    )
    bodies = [ViveBaxterSource(cfg).body(d) for d in range(20)]
    assert np.mean([b.stature_m for b in bodies]) < 1.62  # another population, no code patched
    with pytest.raises(ConfigError, match=r"unknown key 'stature_mean'.*known: .*stature_mean_m"):
        from_dict(ViveBaxterConfig, {"population": {"stature_mean": 1.6}})
    with pytest.raises(ConfigError, match=r"lag_min_s 0.3 must be <= lag_max_s 0.2"):
        from_dict(ViveBaxterConfig, {"trainer": {"lag_min_s": 0.3, "lag_max_s": 0.2}})
    with pytest.raises(ConfigError, match=r"vive_rot_noise_deg must be in \[0.0, 5.0\], got 9"):
        from_dict(ViveBaxterConfig, {"population": {"vive_rot_noise_deg": 9}})
