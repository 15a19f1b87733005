"""The online predictor reproduces the offline posterior (both protocols) and its O(t) recomputation."""

from __future__ import annotations

import numpy as np
import pytest

from mimic.errors import MimicError
from mimic.policies.goal_ioc import lqr, objective, params
from mimic.policies.goal_ioc.horizon import HorizonPrior
from mimic.policies.goal_ioc.model import GoalIOCModel
from mimic.policies.goal_ioc.predictor import GoalPredictor

DT = 1 / 30


def _model_and_trajectory(n_states: int = 40) -> tuple[GoalIOCModel, np.ndarray, np.ndarray, int]:
    rng = np.random.default_rng(4)
    prior = HorizonPrior.from_lengths(rng.integers(25, 45, 30), 12)
    model = GoalIOCModel(params.initial_params(DT), DT, beta=3.0, objective="trajectory", horizon=prior)
    goals = rng.uniform(-0.4, 0.4, (5, 3))
    s0 = np.zeros(10)
    s0[lqr.ONE] = 1.0
    states = lqr.sample_trajectory(model.policy(80), s0, goals[2], n_states, DT, rng)
    return model, goals, states, 2


def test_online_updates_equal_the_offline_known_length_posterior() -> None:
    model, goals, states, g = _model_and_trajectory()
    offline = np.exp(model.log_posteriors(objective.TrajectorySet([states], [goals], np.array([g])))[0])
    pred = GoalPredictor(model, goals, horizon_states=len(states))
    online = np.array([pred.update(p) for p in states[:, :3]])
    np.testing.assert_allclose(online, offline, rtol=1e-8, atol=1e-12)
    assert online[-1].argmax() == g
    np.testing.assert_allclose(pred.recompute(states[:25, :3]), online[24], rtol=1e-8, atol=1e-12)


@pytest.mark.parametrize("n_states", [30, 70])  # 70: past every length hypothesis of the prior
def test_marginal_predictor_equals_the_online_protocol_and_its_recomputation(n_states: int) -> None:
    model, goals, states, g = _model_and_trajectory(n_states)
    offline = np.exp(
        model.log_posteriors(objective.TrajectorySet([states], [goals], np.array([g])), "online")[0]
    )
    pred = GoalPredictor(model, goals)
    online = np.array([pred.update(p) for p in states[:, :3]])
    np.testing.assert_allclose(online, offline, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(online.sum(1), 1.0, rtol=1e-12)
    for t in (1, 10, n_states - 1):
        np.testing.assert_allclose(pred.recompute(states[: t + 1, :3]), online[t], rtol=1e-9, atol=1e-12)
    pred.reset()
    np.testing.assert_allclose([pred.update(p) for p in states[:5, :3]], online[:5], rtol=1e-12)


def test_predictor_keeps_the_last_policy_beyond_its_horizon() -> None:
    model, goals, states, _ = _model_and_trajectory()
    pred = GoalPredictor(model, goals, horizon_states=20)
    post = [pred.update(p) for p in states[:, :3]]
    assert np.isfinite(post).all() and np.allclose(np.sum(post, axis=1), 1.0)
    np.testing.assert_allclose(pred.recompute(states[:, :3]), post[-1], rtol=1e-8, atol=1e-12)


def test_duplicate_goals_are_refused_by_index() -> None:
    model, goals, _, _ = _model_and_trajectory()
    goals = np.vstack([goals, goals[1:2]])
    with pytest.raises(MimicError, match=r"goals 1 and 5 are the same point"):
        GoalPredictor(model, goals)
