"""The batched torch online goal objective against the analytic one, and its Hessian against finite differences."""

from __future__ import annotations

import numpy as np
import pytest

from mimic.policies.goal_ioc import batched, lqr, objective, params
from mimic.policies.goal_ioc.horizon import HorizonPrior

DT = 1 / 30


def _data() -> objective.TrajectorySet:
    """Trajectories of several lengths over layouts of 4 and 3 goals (the batch pads both)."""
    rng = np.random.default_rng(5)
    pol = lqr.solve_goal_lqr(*params.initial_params(DT, action_std=0.03, goal_std=0.03).matrices(), DT, 30)
    layouts = [rng.uniform(-0.3, 0.3, (4, 3)), rng.uniform(-0.3, 0.3, (3, 3))]
    s0 = np.zeros(10)
    s0[lqr.ONE] = 1.0
    states, goals, idx = [], [], []
    for i in range(7):
        g = layouts[i % 2]
        states.append(lqr.sample_trajectory(pol, s0, g[i % len(g)], 18 + 2 * i, DT, rng))
        goals.append(g)
        idx.append(i % len(g))
    return objective.TrajectorySet(states, goals, np.array(idx))


def _setup(held: bool) -> tuple[objective.TrajectorySet, list[list[int]], HorizonPrior, params.CostParams]:
    data = _data()
    # held: every hypothesis shorter than the data, so late prefixes keep the longest, holding
    prior = (
        HorizonPrior(np.array([12, 16]), np.log([0.4, 0.6]))
        if held
        else HorizonPrior.from_lengths([len(s) for s in data.states], 5)
    )
    rng = np.random.default_rng(3)
    p0 = params.initial_params(DT)
    p0 = params.CostParams(p0.theta + rng.normal(0, 0.3, p0.theta.shape), p0.eps)
    ends = objective.draw_prefix_ends(np.array([len(s) for s in data.states]), 3, 0.2, rng)
    return data, ends, prior, p0


@pytest.mark.parametrize(("held", "l1_delta"), [(False, 0.0), (True, 0.0), (True, 0.05)])
def test_batched_objective_and_gradient_equal_the_analytic_online_objective(
    held: bool, l1_delta: float
) -> None:
    data, ends, prior, p0 = _setup(held)
    kw = {"dt": DT, "beta": 2.0, "l1": 1e-2, "ends": ends, "prior": prior, "l1_delta": l1_delta}
    v = objective.evaluate(p0, data, "goal", **kw)  # type: ignore[arg-type]
    batch = batched.GoalBatch.build(data, ends, prior, beta=2.0)
    value, g = batched.value_and_grad(p0.theta, batch, DT, 1e-2, p0.eps, p0.eps_f, l1_delta)
    assert value == pytest.approx(v.J, rel=1e-12)
    np.testing.assert_allclose(g, v.grad, rtol=1e-9, atol=1e-10 * np.abs(v.grad).max())


def test_batched_hessian_matches_finite_differences_of_the_gradient() -> None:
    data, ends, prior, p0 = _setup(held=True)
    batch = batched.GoalBatch.build(data, ends, prior, beta=2.0)
    H = batched.hessian(p0.theta, batch, DT, 0.0, p0.eps, p0.eps_f, chunk=50)
    np.testing.assert_allclose(H, H.T, atol=1e-12 * np.abs(H).max())
    rng = np.random.default_rng(0)
    h = 1e-5
    for j in rng.choice(len(p0.theta), 12, replace=False):
        e = np.zeros_like(p0.theta)
        e[j] = h
        gp = batched.value_and_grad(p0.theta + e, batch, DT, 0.0, p0.eps, p0.eps_f)[1]
        gm = batched.value_and_grad(p0.theta - e, batch, DT, 0.0, p0.eps, p0.eps_f)[1]
        np.testing.assert_allclose(H[:, j], (gp - gm) / (2 * h), rtol=1e-5, atol=1e-6 * np.abs(H).max())


def test_batched_gradient_with_the_smoothed_l1_matches_finite_differences() -> None:
    data, ends, prior, p0 = _setup(held=True)
    batch = batched.GoalBatch.build(data, ends, prior, beta=2.0)
    args = (batch, DT, 1e-2, p0.eps, p0.eps_f, 0.05)
    g = batched.value_and_grad(p0.theta, *args)[1]
    rng = np.random.default_rng(1)
    h = 1e-5
    for j in rng.choice(len(p0.theta), 12, replace=False):
        e = np.zeros_like(p0.theta)
        e[j] = h
        fd = (
            batched.value_and_grad(p0.theta + e, *args)[0] - batched.value_and_grad(p0.theta - e, *args)[0]
        ) / (2 * h)
        assert g[j] == pytest.approx(fd, rel=1e-5, abs=1e-8)


def test_smoothed_abs_is_within_delta_of_abs_and_its_gradient_is_its_slope() -> None:
    m = np.array([[-2.0, -1e-4], [0.0, 3e-3]])
    a, da = params.smooth_abs(m, 1e-3)
    assert abs(a - np.abs(m).sum()) <= m.size * 1e-3
    a0, da0 = params.smooth_abs(m, 0.0)
    assert a0 == np.abs(m).sum() and (da0 == np.sign(m)).all()
    h = 1e-7
    for idx in np.ndindex(m.shape):
        e = np.zeros_like(m)
        e[idx] = h
        fd = (params.smooth_abs(m + e, 1e-3)[0] - params.smooth_abs(m - e, 1e-3)[0]) / (2 * h)
        assert da[idx] == pytest.approx(fd, rel=1e-6, abs=1e-9)


def test_batched_goal_free_objective_and_gradient_equal_the_analytic_ones() -> None:
    """The goal-free running cost (no position rows in M) through the batched pass as through
    Theorem 3.3.2, including held prefixes; the masked entries get no gradient."""
    data, ends, prior, _ = _setup(held=True)
    rng = np.random.default_rng(3)
    p0 = params.initial_params(DT, running_cost="goal-free")
    p0 = p0.with_theta(p0.theta + rng.normal(0, 0.3, p0.theta.shape))
    kw = {"dt": DT, "beta": 2.0, "l1": 1e-2, "ends": ends, "prior": prior, "l1_delta": 0.05}
    v = objective.evaluate(p0, data, "goal", **kw)  # type: ignore[arg-type]
    batch = batched.GoalBatch.build(data, ends, prior, beta=2.0)
    value, g = batched.value_and_grad(p0.theta, batch, DT, 1e-2, p0.eps, p0.eps_f, 0.05, "goal-free")
    assert value == pytest.approx(v.J, rel=1e-12)
    np.testing.assert_allclose(g, v.grad, rtol=1e-9, atol=1e-10 * np.abs(v.grad).max())
    n = len(params.TRIL_M[0])
    assert not g[:n][np.isin(params.TRIL_M[0], params.X_POS)].any()
    assert not g[n:][np.isin(params.TRIL_F[0], np.arange(lqr.ACC.start, lqr.ACC.stop))].any()
