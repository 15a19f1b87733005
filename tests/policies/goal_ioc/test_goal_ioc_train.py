"""Training both inverse-LQR objectives to their stopping rule, both optimisers, the checkpoint round trip."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import torch

from mimic.errors import SolverError
from mimic.policies.goal_ioc import lqr, objective, params, train_loop
from mimic.policies.goal_ioc.config import GoalIOCConfig
from mimic.policies.goal_ioc.horizon import HorizonPrior
from mimic.policies.goal_ioc.model import GoalIOCModel
from mimic.policies.goal_ioc.train_loop import fit, stopped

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


def test_lbfgs_runs_the_trajectory_objective_to_the_stopping_rule(data: objective.TrajectorySet) -> None:
    cfg = GoalIOCConfig(beta=2.0, prefixes=3, min_fraction=0.2)  # the default stopping rule
    p0 = params.initial_params(DT, action_std=0.1, goal_std=0.1)
    kw = {"dt": DT, "beta": 2.0, "l1": cfg.l1, "l1_delta": cfg.l1_delta}  # the objective fit maximises
    J0 = objective.evaluate(p0, data, "trajectory", **kw).J
    r1 = fit(p0, data, "trajectory", cfg, DT, 500)
    assert r1.converged and r1.iters < 500 and r1.grad_norm <= cfg.grad_tol
    assert r1.final_objective == pytest.approx(objective.evaluate(r1.params, data, "trajectory", **kw).J)
    assert r1.final_objective > J0 + 0.5
    # 8 trajectories to 4 goals are separable: the goal likelihood approaches 1 without a maximum,
    # so a short capped run must improve it and say that it did not converge
    prior = HorizonPrior.from_lengths([len(s) for s in data.states], 6)
    G1 = objective.evaluate(r1.params, data, "goal", fractions=FR, prior=prior, **kw).J
    r2 = fit(r1.params, data, "goal", cfg, DT, 15, prior=prior)
    assert (r2.iters, r2.converged) == (15, False)
    assert objective.evaluate(r2.params, data, "goal", fractions=FR, prior=prior, **kw).J > G1


def test_a_run_that_hits_its_cap_says_so(data: objective.TrajectorySet) -> None:
    cfg = GoalIOCConfig(beta=2.0, l1=0.0)
    r = fit(params.initial_params(DT, action_std=0.1, goal_std=0.1), data, "trajectory", cfg, DT, 5)
    assert (r.iters, r.converged, len(r.curve)) == (5, False, 5)
    assert "NOT CONVERGED: hit the cap of 5 iterations" in r.line("traj", 5)


def test_nadam_improves_its_objectives_and_reports_its_window(data: objective.TrajectorySet) -> None:
    torch.set_num_threads(1)
    cfg = GoalIOCConfig(optimizer="nadam", batch_size=8, lr=0.02, beta=2.0, l1=0.0, window=5)
    p0 = params.initial_params(DT, action_std=0.1, goal_std=0.1)
    kw = {"dt": DT, "beta": 2.0}
    r1 = fit(p0, data, "trajectory", cfg, DT, 40)
    assert (
        objective.evaluate(r1.params, data, "trajectory", **kw).J
        > objective.evaluate(p0, data, "trajectory", **kw).J + 0.5
    )
    assert r1.iters == 40 and not r1.converged and len(r1.grad_curve) == 40
    G1 = objective.evaluate(r1.params, data, "goal", fractions=FR, **kw).J
    cfg2 = dataclasses.replace(cfg, min_fraction=0.2, lr=0.01, protocol="known-length")
    r2 = fit(r1.params, data, "goal", cfg2, DT, 30)
    assert objective.evaluate(r2.params, data, "goal", fractions=FR, **kw).J > G1


def test_stopping_rule_needs_both_a_flat_objective_and_a_small_gradient() -> None:
    cfg = GoalIOCConfig(window=2, rel_tol=1e-3, grad_tol=0.1)
    assert not stopped([1.0, 1.0], 0.0, cfg)  # fewer than window + 1 values
    assert stopped([1.0, 1.0, 1.0005], 0.05, cfg)
    assert not stopped([1.0, 1.0, 1.0005], 0.2, cfg)  # gradient too large
    assert not stopped([1.0, 1.0, 1.01], 0.05, cfg)  # still moving


def test_algorithm_1_draws_prefix_fractions_per_trajectory() -> None:
    rng = np.random.default_rng(0)
    ends = objective.draw_prefix_ends(np.full(200, 101), 1, 0.1, rng)
    t = np.array([e[0] for e in ends])
    assert len(np.unique(t)) > 50 and t.min() >= 10 and t.max() <= 100  # each trajectory its own t_i


def test_one_nadam_step_is_the_same_with_analytic_and_autodiff_gradients(
    data: objective.TrajectorySet,
) -> None:
    cfg = GoalIOCConfig(optimizer="nadam", batch_size=8, beta=2.0, protocol="known-length")
    p0 = params.initial_params(DT)
    a = fit(p0, data, "goal", cfg, DT, 1).params
    b = fit(p0, data, "goal", dataclasses.replace(cfg, gradient="autodiff"), DT, 1).params
    np.testing.assert_allclose(a.theta, b.theta, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize(("optimizer", "name"), [("lbfgs", "L-BFGS"), ("bfgs", "BFGS")])
def test_lbfgs_names_the_iteration_when_the_objective_is_not_finite(
    data: objective.TrajectorySet, optimizer: str, name: str
) -> None:
    bad = data.subset(range(len(data)))
    bad.states[3] = bad.states[3].copy()
    bad.states[3][5, lqr.VEL] = np.inf
    with pytest.raises(
        SolverError, match=rf"^{name} iteration 0 \(trajectory likelihood\): objective .* not finite"
    ):
        fit(params.initial_params(DT), bad, "trajectory", GoalIOCConfig(optimizer=optimizer), DT, 10)


@pytest.mark.parametrize("running", ["goal-free", "goal-relative"])
def test_checkpoint_round_trip_keeps_the_posteriors(
    data: objective.TrajectorySet, tmp_path: Path, running: str
) -> None:
    prior = HorizonPrior.from_lengths([len(s) for s in data.states], 5)
    p0 = params.initial_params(DT, running_cost=running)  # type: ignore[arg-type]
    p0 = p0.with_theta(p0.theta * np.random.default_rng(0).uniform(0.5, 1.5, p0.theta.shape))
    m = GoalIOCModel(p0, DT, 2.0, "goal", {"median_length": 25}, prior, "online")
    m.save(tmp_path / "ck", {"beta": 2.0})
    back = GoalIOCModel.load(tmp_path / "ck")
    assert back.params.running_cost == running
    assert (back.objective, back.beta, back.history["median_length"], back.protocol) == (
        "goal",
        2.0,
        25,
        "online",
    )
    for protocol in ("online", "known-length"):
        for a, b in zip(m.log_posteriors(data, protocol), back.log_posteriors(data, protocol), strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-12)


@pytest.mark.parametrize(("optimizer", "name"), [("lbfgs", "L-BFGS"), ("bfgs", "BFGS")])
def test_lbfgs_names_the_iteration_when_its_line_search_fails(
    data: objective.TrajectorySet, monkeypatch: pytest.MonkeyPatch, optimizer: str, name: str
) -> None:
    # a gradient that points the wrong way (as a bug or a discontinuous objective would give):
    # no step along it raises J, so scipy's line search gives up before the stopping rule fires
    true_value_and_grad = train_loop.value_and_grad

    def wrong_way(*args: object, **kw: object) -> tuple[float, np.ndarray]:
        J, g = true_value_and_grad(*args, **kw)  # type: ignore[arg-type]
        return J, -g

    monkeypatch.setattr(train_loop, "value_and_grad", wrong_way)
    with pytest.raises(SolverError, match=rf"^{name} \(trajectory likelihood\) stopped at iteration \d+ without "
                       r"meeting the stopping rule"):  # fmt: skip
        fit(params.initial_params(DT), data, "trajectory", GoalIOCConfig(optimizer=optimizer), DT, 50)


def test_goal_training_refuses_an_init_of_the_other_running_cost(data: objective.TrajectorySet) -> None:
    from mimic.errors import CheckpointError
    from mimic.policies.goal_ioc.train import train_model

    init = GoalIOCModel(params.initial_params(DT, running_cost="goal-relative"), DT, 2.0, "trajectory", {})
    with pytest.raises(CheckpointError, match=r"running_cost=.goal-relative.*.goal-free."):
        train_model(data, DT, "goal", GoalIOCConfig(running_cost="goal-free", goal_iters=1), init, None)
