"""The online predictor reproduces the offline posterior and its O(t) recomputation."""

from __future__ import annotations

import numpy as np

from mimic.policies.goal_ioc import lqr, objective, params
from mimic.policies.goal_ioc.model import GoalIOCModel
from mimic.policies.goal_ioc.predictor import GoalPredictor

DT = 1 / 30


def _model_and_trajectory() -> tuple[GoalIOCModel, np.ndarray, np.ndarray, int]:
    rng = np.random.default_rng(4)
    cp = params.initial_params(DT)
    model = GoalIOCModel(cp, DT, beta=3.0, objective="trajectory")
    goals = rng.uniform(-0.4, 0.4, (5, 3))
    pol = model.policy(40)
    s0 = np.zeros(10)
    s0[lqr.ONE] = 1.0
    states = lqr.sample_trajectory(pol, s0, goals[2], 40, DT, rng)
    return model, goals, states, 2


def test_online_updates_equal_the_offline_posterior() -> None:
    model, goals, states, g = _model_and_trajectory()
    offline = np.exp(model.log_posteriors(objective.TrajectorySet([states], [goals], np.array([g])))[0])
    pred = GoalPredictor(model, goals, horizon_states=len(states))
    online = np.array([pred.update(p) for p in states[:, :3]])
    np.testing.assert_allclose(online, offline, rtol=1e-8, atol=1e-12)
    assert online[-1].argmax() == g
    np.testing.assert_allclose(pred.recompute(states[:25, :3]), online[24], rtol=1e-8, atol=1e-12)


def test_predictor_keeps_the_last_policy_beyond_its_horizon() -> None:
    model, goals, states, _ = _model_and_trajectory()
    pred = GoalPredictor(model, goals, horizon_states=20)
    post = [pred.update(p) for p in states[:, :3]]
    assert np.isfinite(post).all() and np.allclose(np.sum(post, axis=1), 1.0)
    np.testing.assert_allclose(pred.recompute(states[:, :3]), post[-1], rtol=1e-8, atol=1e-12)
