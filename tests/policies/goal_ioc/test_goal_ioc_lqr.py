"""The soft LQR, its likelihood and the gradients of both objectives, checked as math."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
import torch
from scipy.stats import multivariate_normal

from mimic.errors import SolverError
from mimic.policies.goal_ioc import autodiff, lqr, objective, params

DT = 1 / 30


@pytest.fixture(autouse=True)
def _one_thread() -> None:
    torch.set_num_threads(1)


def _model_data(seed: int = 0, n: int = 5, horizon: int = 40, spread: float = 0.5):
    rng = np.random.default_rng(seed)
    p0 = params.initial_params(DT)
    M, M_f = p0.matrices()
    pol = lqr.solve_goal_lqr(M, M_f, DT, horizon)
    goals = rng.uniform(-spread, spread, (4, 3))
    s0 = np.zeros(10)
    s0[lqr.ONE] = 1
    states, gi = [], []
    for i in range(n):
        g = i % 4
        states.append(lqr.sample_trajectory(pol, s0, goals[g], 20 + (3 * i) % 20, DT, rng))
        gi.append(g)
    data = objective.TrajectorySet(states, [goals] * n, np.array(gi))
    theta = p0.theta * (1 + 0.1 * rng.standard_normal(p0.theta.shape))
    return pol, data, params.CostParams(theta), M


def test_soft_riccati_converges_to_scipy_dare() -> None:
    rng = np.random.default_rng(1)
    n, m = 4, 2
    A = rng.standard_normal((n, n)) * 0.5
    B = rng.standard_normal((n, m))
    F = rng.standard_normal((n + m, n + m))
    M_y = F @ F.T + 0.5 * np.eye(n + m)  # [[R, Sᵀ], [S, Q]] on y = [a; z]
    R, S, Q = M_y[:m, :m], M_y[m:, :m], M_y[m:, m:]
    pol = lqr.soft_riccati(M_y, np.hstack([B, A]), np.zeros((n, n)), 400, m)
    P = scipy.linalg.solve_discrete_are(A, B, Q, R, s=S)
    K = -np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A + S.T)
    np.testing.assert_allclose(pol.P[0], P, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(pol.K[0], K, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(pol.Sigma[0], 0.5 * np.linalg.inv(R + B.T @ P @ B), rtol=1e-8)


def test_one_step_soft_value_is_the_log_partition_function() -> None:
    """V_0(z) = −log ∫ exp(−Q(z, a)) da, integrated numerically on a grid (1-D action)."""
    M_y = np.array([[2.0, 0.3, -0.4], [0.3, 1.0, 0.1], [-0.4, 0.1, 1.5]])
    W = np.array([[0.5, 1.0, 0.2], [0.1, 0.0, 0.9]])
    P_T = np.array([[1.2, 0.2], [0.2, 0.7]])
    pol = lqr.soft_riccati(M_y, W, P_T, 1, 1)
    z = np.array([0.7, -1.1])
    a = np.linspace(-20, 20, 200001)
    y = np.stack([a, np.broadcast_to(z[0], a.shape), np.broadcast_to(z[1], a.shape)], 1)
    nxt = y @ W.T
    Q = np.einsum("ni,ij,nj->n", y, M_y, y) + np.einsum("ni,ij,nj->n", nxt, P_T, nxt)
    V_num = -np.log(np.trapezoid(np.exp(-Q), a))
    np.testing.assert_allclose(z @ pol.P[0] @ z + pol.v[0], V_num, rtol=1e-9)


def test_prefix_loglik_equals_direct_gaussian_policy_densities() -> None:
    pol, data, _, M = _model_data()
    s, goals = data.states[3], data.goals[3]
    ll = lqr.prefix_loglik(pol, M, s, goals)
    off = pol.offset(len(s))
    for g in range(len(goals)):
        z = np.concatenate([s, np.broadcast_to(goals[g], (len(s), 3))], 1)
        terms = [
            multivariate_normal(pol.K[off + t] @ z[t], pol.Sigma[off + t]).logpdf(s[t + 1, lqr.VEL])
            for t in range(len(s) - 1)
        ]
        np.testing.assert_allclose(ll[1:, g], np.cumsum(terms), rtol=1e-9, atol=1e-8)
    assert ll[0].tolist() == [0.0] * len(goals)


def test_states_follow_the_linear_dynamics() -> None:
    rng = np.random.default_rng(2)
    s = lqr.states_from_positions(np.cumsum(rng.normal(0, 0.01, (30, 3)), 0), DT)
    A, B = lqr.dynamics(DT)
    a = lqr.actions_from_states(s)
    np.testing.assert_allclose(s[1:], s[:-1] @ A.T + a @ B.T, atol=1e-12)


@pytest.mark.parametrize("obj", ["trajectory", "goal"])
def test_analytic_gradient_matches_autodiff_and_finite_differences(obj: str) -> None:
    _, data, cp, _ = _model_data(spread=0.15)
    kw = {"dt": DT, "beta": 2.0, "l1": 1e-3, "horizon": 41}
    v = objective.evaluate(cp, data, obj, **kw)
    J_t, g_t = autodiff.value_and_grad(cp, data, obj, **kw)
    assert pytest.approx(J_t, rel=1e-10) == v.J
    assert np.linalg.norm(v.grad - g_t) <= 1e-6 * np.linalg.norm(g_t)
    for j in np.argsort(-np.abs(g_t))[:6]:
        h = 1e-6 * max(1.0, abs(cp.theta[j]))
        e = np.zeros_like(cp.theta)
        e[j] = h
        Jp = objective.evaluate(params.CostParams(cp.theta + e), data, obj, **kw).J
        Jm = objective.evaluate(params.CostParams(cp.theta - e), data, obj, **kw).J
        assert (Jp - Jm) / (2 * h) == pytest.approx(v.grad[j], rel=1e-4, abs=1e-7)


def test_aggregated_pass_equals_sum_of_per_sample_marginals() -> None:
    pol, data, _, _ = _model_data()
    W = lqr.augmented_dynamics(DT)
    s, goals = data.states[2], data.goals[2]
    off, t = pol.offset(len(s)), 7
    inj = np.zeros((pol.horizon + 1, 13, 13))
    z = np.concatenate([s[t], goals[1]])
    inj[off + t] = np.outer(z, z)
    E_M, E_Mf = objective.aggregated_feature_expectations(pol, inj, W)
    mu, cov = objective.trajectory_marginals(pol, z, off + t, W)
    E = np.zeros((13, 13))
    C = lqr.relative_map()  # x̃ = [a; s − s_g] = C y
    for k, tau in enumerate(range(off + t, pol.horizon)):
        Gam = np.vstack([pol.K[tau], np.eye(13)])
        m_y = Gam @ mu[k]
        c_y = Gam @ cov[k] @ Gam.T
        c_y[:3, :3] += pol.Sigma[tau]
        E += C @ (np.outer(m_y, m_y) + c_y) @ C.T  # eq. 3.10: Σ μμᵀ + Σ of x̃
    D = lqr.goal_offset()
    np.testing.assert_allclose(E_M, E, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(E_Mf, D @ (np.outer(mu[-1], mu[-1]) + cov[-1]) @ D.T, rtol=1e-10, atol=1e-12)


def test_posterior_sums_to_one_and_finds_the_true_goal() -> None:
    pol, data, _, M = _model_data(n=12, spread=0.6)
    hits = 0
    for s, goals, g in zip(data.states, data.goals, data.goal_index, strict=True):
        lp = lqr.goal_posterior(
            lqr.prefix_loglik(pol, M, s, goals), lqr.log_distance_prior(s[:, :3], goals, 1.0)
        )
        np.testing.assert_allclose(np.exp(lp).sum(1), 1.0, rtol=1e-12)
        hits += int(np.argmax(lp[-1]) == g)
        assert np.exp(lp[-1, g]) > 0.9
    assert hits == len(data)


def test_non_pd_cost_raises_solver_error_with_the_eigenvalues() -> None:
    M = np.eye(13)
    M[:3, :3] = -np.eye(3)
    with pytest.raises(SolverError, match=r"H_aa is not positive definite \(eigenvalues \[-"):
        lqr.solve_goal_lqr(M, np.zeros((10, 10)), DT, 5)


def test_cholesky_parameterisation_keeps_riccati_well_posed() -> None:
    rng = np.random.default_rng(3)
    for _ in range(5):
        cp = params.CostParams(rng.standard_normal(params.N_THETA) * 3, eps=1e-6)
        pol = lqr.solve_goal_lqr(*cp.matrices(), DT, 50)
        assert np.all(np.linalg.eigvalsh(pol.Sigma) > 0)


def test_posterior_and_objective_move_with_the_layout() -> None:
    """Moving the hand and every goal by the same offset changes nothing: the costs see s − s_g."""
    _, data, cp, _ = _model_data(n=6)
    rng = np.random.default_rng(4)
    cp = params.CostParams(cp.theta + rng.normal(0, 0.5, cp.theta.shape))  # every entry of M, M_f in play
    shift = np.array([0.7, -0.4, 0.25])
    moved_states = []
    for s in data.states:
        m = s.copy()
        m[:, lqr.POS] += shift
        moved_states.append(m)
    moved = objective.TrajectorySet(moved_states, [g + shift for g in data.goals], data.goal_index)
    pol = lqr.solve_goal_lqr(*cp.matrices(), DT, data.max_len - 1)
    M = cp.matrices()[0]
    for s, g, ms, mg in zip(data.states, data.goals, moved.states, moved.goals, strict=True):
        np.testing.assert_allclose(
            lqr.prefix_loglik(pol, M, ms, mg), lqr.prefix_loglik(pol, M, s, g), atol=1e-7
        )
    kw = {"dt": DT, "beta": 2.0, "l1": 1e-4}
    for obj in ("trajectory", "goal"):
        a, b = objective.evaluate(cp, data, obj, **kw), objective.evaluate(cp, moved, obj, **kw)
        assert pytest.approx(b.J, rel=1e-9) == a.J
        np.testing.assert_allclose(a.grad, b.grad, rtol=1e-6, atol=1e-8)


def _detour_pair(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Two reaches from the same start to the same last four positions (so the same state), one
    straight, one that first heads for another goal; and the goals."""
    goals = np.array([[0.3, 0.0, 0.0], [0.0, 0.3, 0.0], [-0.2, -0.2, 0.1]])
    t = np.linspace(0, 1, 40)[:, None]
    s = t**3 * (10 - 15 * t + 6 * t**2)  # minimum-jerk profile
    straight = s * goals[0] + rng.normal(0, 1e-3, (40, 3))
    via = np.concatenate(
        [s[:20] * 2 * 0.6 * goals[1], 0.6 * goals[1] + s[:20] * 2 * (goals[0] - 0.6 * goals[1])]
    )
    detour = via[:40] + rng.normal(0, 1e-3, (40, 3))
    detour[-4:] = straight[-4:]
    detour[0] = straight[0]
    return lqr.states_from_positions(straight, DT), lqr.states_from_positions(detour, DT), goals


def test_goal_free_running_cost_telescopes_so_an_early_detour_leaves_no_evidence() -> None:
    """With the goal only in the final cost the log-likelihood difference between goals is
    ``−V(z_t; g) + V(z_0; g)``: two paths from one start to one state give one posterior; with the
    goal-relative running cost the detour toward another goal still counts against the true one."""
    rng = np.random.default_rng(2)
    straight, detour, goals = _detour_pair(rng)
    base = params.initial_params(DT, running_cost="goal-free")
    theta = base.theta + rng.normal(0, 0.3, base.theta.shape)
    post = {}
    for running in ("goal-free", "goal-relative"):
        cp = params.CostParams(theta, running_cost=running)  # type: ignore[arg-type]
        M, M_f = cp.matrices()
        if running == "goal-free":
            assert not M[3:6].any() and not M[:, 3:6].any()  # no position rows: goal-free
        pol = lqr.solve_goal_lqr(M, M_f, DT, len(straight) - 1)
        post[running] = [
            lqr.goal_posterior(
                lqr.prefix_loglik(pol, M, s, goals), lqr.log_distance_prior(s[:, lqr.POS], goals, 4.0)
            )[-1]
            for s in (straight, detour)
        ]
    np.testing.assert_allclose(post["goal-free"][0], post["goal-free"][1], atol=1e-9)
    assert np.abs(post["goal-relative"][0] - post["goal-relative"][1]).max() > 1e-3


def test_goal_free_gradient_matches_finite_differences_and_leaves_the_position_rows_at_zero() -> None:
    _, data, cp, _ = _model_data(n=5)
    cp = params.CostParams(
        params.initial_params(DT, running_cost="goal-free").theta * 1.1, running_cost="goal-free"
    )
    kw = {"dt": DT, "beta": 2.0, "l1": 1e-4}
    v = objective.evaluate(cp, data, "goal", **kw)
    n = len(params.TRIL_M[0])
    rows = params.TRIL_M[0]
    assert not v.grad[:n][np.isin(rows, params.X_POS)].any()
    rng = np.random.default_rng(1)
    h = 1e-6
    for j in rng.choice(np.flatnonzero(v.grad), 8, replace=False):
        e = np.zeros_like(cp.theta)
        e[j] = h
        fd = (
            objective.evaluate(cp.with_theta(cp.theta + e), data, "goal", **kw).J
            - objective.evaluate(cp.with_theta(cp.theta - e), data, "goal", **kw).J
        ) / (2 * h)
        assert v.grad[j] == pytest.approx(fd, rel=1e-4, abs=1e-7)
