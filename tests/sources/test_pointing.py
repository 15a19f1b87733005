"""The simulated pointing teleoperation: enumeration, human-like reaches, noise, assistance."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest

from mimic.data.kinds.pointing import MODES
from mimic.errors import ConfigError, MimicError
from mimic.sources.pointing import GOAL_NAMES, SKELETON_NAMES, PointingConfig, PointingSource, features
from mimic.sources.pointing_human import MotorConfig, min_jerk, primary_gain, sample_operator
from mimic.sources.pointing_sim import HandPlan, simulate_episode


@pytest.fixture(scope="module")
def source() -> PointingSource:
    return PointingSource(PointingConfig(operators=2))


def test_full_scale_enumerates_every_operator_goal_mode_repeat_once() -> None:
    src = PointingSource(PointingConfig(scale="full"))
    assert (src.n_train, src.default_episodes - src.n_train) == (180, 1080)
    test = [src.describe(i) for i in range(src.n_train, src.default_episodes)]
    keys = Counter((d["operator"], d["goal"], d["mode"], d["repeat"]) for d in test)
    assert len(keys) == 18 * 10 * 3 * 2 and set(keys.values()) == {1}
    assert {d["layout"] for d in test} == {"test"}
    assert {src.describe(i)["mode"] for i in range(src.n_train)} == {"none"}
    with pytest.raises(MimicError, match="episode 1260 does not exist"):
        src.describe(1260)


def test_features_name_every_dimension() -> None:
    f = features()
    assert (
        f["observation.skeleton"]["shape"] == (45,) and f["observation.skeleton"]["names"] == SKELETON_NAMES
    )
    assert f["goal_positions"]["shape"] == (30,) and f["goal_positions"]["names"][:2] == GOAL_NAMES[:2]
    assert f["action"]["shape"] == (7,) and f["observation.eef_pos"]["shape"] == (3,)


def test_config_rejects_bad_values() -> None:
    with pytest.raises(ConfigError, match=r"fps must be 5\.\.120, got 1"):
        PointingConfig(fps=1)


def test_layouts_are_separated_and_differ_between_train_and_test(source: PointingSource) -> None:
    for goals in source.layouts.values():
        d = np.linalg.norm(goals[:, None] - goals[None], axis=-1) + np.eye(10)
        assert goals.shape == (10, 3) and d.min() >= 0.15
    assert np.abs(source.layouts["train"] - source.layouts["test"]).max() > 0.05


def test_reaches_are_bell_shaped_noisy_and_reach_the_goal(source: PointingSource) -> None:
    goals, qg = source.layouts["test"], source.goal_joints["test"]
    op = source.operator(0)
    ep = simulate_episode(op, source.correspondence, goals, 6, qg, "none", np.random.default_rng(1))
    assert ep.reached and np.linalg.norm(ep.eef_pos[-1] - goals[6]) < 0.06
    assert 40 <= len(ep.eef_pos) <= 240
    raw = np.linalg.norm(np.diff(ep.eef_pos, axis=0), axis=1) * 30
    speed = np.convolve(raw, np.ones(9) / 9, mode="valid")  # smooth out the Kinect jitter
    peak = int(speed.argmax())
    assert speed[0] < 0.4 * speed.max() and speed[-1] < 0.6 * speed.max()
    assert 0.1 * len(speed) < peak < 0.9 * len(speed)
    torso = ep.skeleton[:, 2]  # Kinect noise on a nearly still joint: a few cm
    assert 0.005 < torso.std(axis=0).mean() < 0.05
    assert np.all(ep.alpha == 0)
    assert min_jerk(np.array([0.0, 0.5, 1.0])).tolist() == [0.0, 0.5, 1.0]


def test_assistance_blends_toward_the_predicted_goal_and_shortens_reaches(source: PointingSource) -> None:
    goals, qg = source.layouts["test"], source.goal_joints["test"]
    times: dict[str, list[int]] = {m: [] for m in MODES}
    active: dict[str, list[bool]] = {m: [] for m in MODES}
    for m in MODES:
        for g in (1, 4, 7, 8):
            ep = simulate_episode(
                source.operator(1), source.correspondence, goals, g, qg, m, np.random.default_rng(g)
            )
            times[m].append(len(ep.eef_pos))
            active[m].append(bool(ep.alpha.max() > 0))
    assert not any(active["none"]) and sum(active["step"]) >= 2 and all(active["sigmoid"])
    assert np.mean(times["step"]) < np.mean(times["none"])
    assert np.mean(times["sigmoid"]) < np.mean(times["none"])


def test_operators_differ_in_body_and_style() -> None:
    ops = [sample_operator(i, np.random.default_rng(i)) for i in range(6)]
    assert len({round(o.height_m, 3) for o in ops}) == 6 and len({round(o.duration_s, 3) for o in ops}) == 6


def test_reaches_pause_for_the_reaction_time_and_primaries_over_or_undershoot() -> None:
    rng = np.random.default_rng(0)
    op = sample_operator(0, rng)
    assert 0.2 <= op.reaction_s <= 0.3  # [pointing.motor] reaction_s
    plan = HandPlan(op, np.zeros(3), 30.0, rng)
    assert plan.end == round(op.reaction_s * 30)  # the hand stays still before moving
    gains = np.array([primary_gain(op, rng) for _ in range(4000)])
    # N(0.96, 0.06): P(gain > 1) = 1 − Φ(0.667) = 0.252 (overshoot), the mean an undershoot
    assert 0.22 < (gains > 1).mean() < 0.28 and gains.mean() == pytest.approx(0.96, abs=0.005)
    with pytest.raises(ConfigError, match=r"motor.reaction_s must be a range"):
        MotorConfig(reaction_s=(0.3, 0.2))
