"""Training both inverse-LQR objectives, the two gradient paths, and the checkpoint round trip."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import torch

from mimic.policies.goal_ioc import lqr, objective, params
from mimic.policies.goal_ioc.config import GoalIOCConfig
from mimic.policies.goal_ioc.model import GoalIOCModel
from mimic.policies.goal_ioc.train_loop import fit

DT = 1 / 30
FR = (0.2, 0.4, 0.6, 0.8)


@pytest.fixture(scope="module")
def data() -> objective.TrajectorySet:
    rng = np.random.default_rng(5)
    true = params.initial_params(DT, action_std=0.03, goal_std=0.03)
    pol = lqr.solve_goal_lqr(*true.matrices(), DT, 30)
    goals = rng.uniform(-0.3, 0.3, (4, 3))
    s0 = np.zeros(10)
    s0[lqr.ONE] = 1.0
    states = [lqr.sample_trajectory(pol, s0, goals[i % 4], 22 + i % 8, DT, rng) for i in range(8)]
    return objective.TrajectorySet(states, [goals] * 8, np.arange(8) % 4)


def test_trajectory_then_goal_training_improve_their_objectives(data: objective.TrajectorySet) -> None:
    torch.set_num_threads(1)
    cfg = GoalIOCConfig(batch_size=8, lr=0.02, beta=2.0, l1=0.0)
    p0 = params.initial_params(DT, action_std=0.1, goal_std=0.1)
    kw = {"dt": DT, "beta": 2.0}
    J0 = objective.evaluate(p0, data, "trajectory", **kw).J
    p1, _, _ = fit(p0, data, "trajectory", cfg, DT, 40)
    J1 = objective.evaluate(p1, data, "trajectory", **kw).J
    assert J1 > J0 + 0.5
    G1 = objective.evaluate(p1, data, "goal", fractions=FR, **kw).J
    p2, _, _ = fit(p1, data, "goal", dataclasses.replace(cfg, min_fraction=0.2, lr=0.01), DT, 30)
    assert objective.evaluate(p2, data, "goal", fractions=FR, **kw).J > G1


def test_one_step_is_the_same_with_analytic_and_autodiff_gradients(data: objective.TrajectorySet) -> None:
    cfg = GoalIOCConfig(batch_size=8, beta=2.0)
    p0 = params.initial_params(DT)
    a, _, _ = fit(p0, data, "goal", cfg, DT, 1)
    b, _, _ = fit(p0, data, "goal", dataclasses.replace(cfg, gradient="autodiff"), DT, 1)
    np.testing.assert_allclose(a.theta, b.theta, rtol=1e-9, atol=1e-12)


def test_checkpoint_round_trip_keeps_the_posteriors(data: objective.TrajectorySet, tmp_path: Path) -> None:
    m = GoalIOCModel(params.initial_params(DT), DT, 2.0, "goal", {"median_length": 25})
    m.save(tmp_path / "ck", {"beta": 2.0})
    back = GoalIOCModel.load(tmp_path / "ck")
    assert (back.objective, back.beta, back.history["median_length"]) == ("goal", 2.0, 25)
    for a, b in zip(m.log_posteriors(data), back.log_posteriors(data), strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-12)
