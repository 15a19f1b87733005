"""PILQR components checked as math: Riccati optimum, KL bound, dynamics fit, PI² weights, convergence."""

from __future__ import annotations

import numpy as np
import pytest

from mimic.policies.pilqr.cost import StateActionQuadratic, quadratic_approximation
from mimic.policies.pilqr.dynamics import GMMPrior, fit_dynamics
from mimic.policies.pilqr.linear import LinearSystem, riccati_optimal_cost
from mimic.policies.pilqr.lqr import (
    LinearGaussianController,
    LinearGaussianDynamics,
    backward_pass,
    lqr_flm,
    trajectory_kl,
)
from mimic.policies.pilqr.pi2 import cost_to_go, pi2_temperature, pi2_update, pi2_weights


def _system(noise_std: float = 0.0) -> LinearSystem:
    dt = 0.1  # a damped double integrator in 2-D: x = [p (2), v (2)], u = force (2)
    A = np.block([[np.eye(2), dt * np.eye(2)], [np.zeros((2, 2)), 0.95 * np.eye(2)]])
    B = np.vstack([np.zeros((2, 2)), dt * np.eye(2)])
    return LinearSystem(
        A, B, np.array([0.0, 0.0, 0.01, -0.02]), np.array([1.0, -0.5, 0.0, 0.2]), 0.01, noise_std
    )


def _true_dynamics(sys: LinearSystem, T: int) -> LinearGaussianDynamics:
    Fm = np.tile(np.hstack([sys.A, sys.B]), (T, 1, 1))
    cov = np.tile((sys.noise_std**2 + 1e-6) * np.eye(sys.dX), (T, 1, 1))
    return LinearGaussianDynamics(
        Fm, np.tile(sys.c, (T, 1)), cov, sys.x0, sys.x0_std**2 * np.eye(sys.dX) + 1e-6 * np.eye(sys.dX)
    )


def _stacked_optimum(sys: LinearSystem, Q: np.ndarray, R: np.ndarray, T: int) -> float:
    """The same optimum by least squares over the stacked action sequence (independent of Riccati)."""
    dX, dU = sys.dX, sys.dU
    # x_t = Φ_t x0 + Σ_{j<t} Γ_tj (B u_j + c): build x_t = a_t + M_t u (u stacked, T·dU)
    a, M = [sys.x0.astype(float)], [np.zeros((dX, T * dU))]
    for t in range(T - 1):
        a.append(sys.A @ a[-1] + sys.c)
        Mt = sys.A @ M[-1]
        Mt[:, t * dU : (t + 1) * dU] += sys.B
        M.append(Mt)
    H = np.kron(np.eye(T), R).astype(float)
    g = np.zeros(T * dU)
    const = 0.0
    for t in range(T):
        H += M[t].T @ Q @ M[t]
        g += M[t].T @ Q @ a[t]
        const += a[t] @ Q @ a[t]
    u = -np.linalg.solve(H, g)
    return float(u @ H @ u + 2 * g @ u + const)


def test_riccati_reference_matches_stacked_least_squares():
    sys, T = _system(), 12
    Q, R = np.diag([1.0, 1.0, 0.1, 0.1]), 0.05 * np.eye(2)
    assert riccati_optimal_cost(sys, Q, R, T) == pytest.approx(_stacked_optimum(sys, Q, R, T), rel=1e-9)


def _joint_gaussian(
    pol: LinearGaussianController, dyn: LinearGaussianDynamics
) -> tuple[np.ndarray, np.ndarray]:
    """Mean and covariance of τ = (x_0, u_0, ..., x_{T-1}, u_{T-1}) built from independent noise sources."""
    T, dX, dU = pol.T, pol.dX, pol.dU
    n_src = dX + T * (dU + dX)
    rows_mu, rows_G = [], []
    mx, Gx = dyn.x0mu.copy(), np.zeros((dX, n_src))
    Gx[:, :dX] = np.linalg.cholesky(dyn.x0sigma)
    col = dX
    for t in range(T):
        mu_u = pol.K[t] @ mx + pol.k[t]
        Gu = pol.K[t] @ Gx
        Gu[:, col : col + dU] += np.linalg.cholesky(pol.Sigma[t])
        col += dU
        rows_mu += [mx, mu_u]
        rows_G += [Gx, Gu]
        F = dyn.Fm[t]
        mx = F[:, :dX] @ mx + F[:, dX:] @ mu_u + dyn.fv[t]
        Gx = F[:, :dX] @ Gx + F[:, dX:] @ Gu
        Gx[:, col : col + dX] += np.linalg.cholesky(dyn.dyn_covar[t])
        col += dX
    G = np.vstack(rows_G)
    return np.concatenate(rows_mu), G @ G.T


def _gauss_kl(m1, S1, m0, S0) -> float:
    P0 = np.linalg.inv(S0)
    d = m1 - m0
    return 0.5 * float(
        np.trace(P0 @ S1) - len(m1) + d @ P0 @ d + np.linalg.slogdet(S0)[1] - np.linalg.slogdet(S1)[1]
    )


def _lq_problem(T: int = 8):
    sys = _system(noise_std=0.01)
    Q, R = np.diag([1.0, 1.0, 0.1, 0.1]), 0.05 * np.eye(2)
    rng = np.random.default_rng(0)
    X, U = rng.standard_normal((4, T, 4)), rng.standard_normal((4, T, 2))
    qcost = quadratic_approximation(X, U, StateActionQuadratic(Q, R)(X, U))
    old = LinearGaussianController.constant(T, 4, np.zeros(2), 0.5)
    return sys, _true_dynamics(sys, T), qcost, old


def test_trajectory_kl_equals_kl_of_full_joint_gaussians():
    _sys, dyn, qcost, old = _lq_problem()
    new = backward_pass(qcost, dyn, old, eta=0.7)
    m1, S1 = _joint_gaussian(new, dyn)
    m0, S0 = _joint_gaussian(old, dyn)
    assert trajectory_kl(new, old, dyn) == pytest.approx(_gauss_kl(m1, S1, m0, S0), rel=1e-6)


@pytest.mark.parametrize("epsilon", [0.05, 0.5, 3.0])
def test_lqr_flm_meets_its_kl_bound(epsilon):
    _, dyn, qcost, old = _lq_problem()
    res = lqr_flm(qcost, dyn, old, epsilon, eta0=1.0)
    m1, S1 = _joint_gaussian(res.controller, dyn)
    m0, S0 = _joint_gaussian(old, dyn)
    assert _gauss_kl(m1, S1, m0, S0) == pytest.approx(epsilon, rel=0.011)
    # a larger η (smaller step) stays further inside the bound: the dual is monotone
    assert trajectory_kl(backward_pass(qcost, dyn, old, 4 * res.eta), old, dyn) < epsilon


def test_lqr_flm_with_huge_eta_returns_the_old_controller():
    _, dyn, qcost, old = _lq_problem()
    new = backward_pass(qcost, dyn, old, eta=1e12)
    assert np.allclose(new.K, old.K, atol=1e-8) and np.allclose(new.k, old.k, atol=1e-8)
    assert np.allclose(new.Sigma, old.Sigma, rtol=1e-6)


def _random_controller(rng, T, dX, dU, scale=0.3):
    K = scale * rng.standard_normal((T, dU, dX))
    return LinearGaussianController(K, rng.standard_normal((T, dU)), np.tile(0.3 * np.eye(dU), (T, 1, 1)))


def _linear_samples(rng, A, B, c, N, noise_std):
    """N rollouts of a random linear-Gaussian controller through x' = A_t x + B_t u + c_t + w."""
    T, dX, dU = A.shape[0], A.shape[1], B.shape[2]
    pol = _random_controller(rng, T, dX, dU)
    X, U = np.zeros((N, T, dX)), np.zeros((N, T, dU))
    X[:, 0] = rng.standard_normal((N, dX))
    for t in range(T):
        U[:, t] = np.array([pol.act(t, x, rng.standard_normal(dU)) for x in X[:, t]])
        if t < T - 1:
            X[:, t + 1] = (
                X[:, t] @ A[t].T + U[:, t] @ B[t].T + c[t] + noise_std * rng.standard_normal((N, dX))
            )
    return X, U


@pytest.mark.parametrize("noise_std", [0.0, 0.02])
def test_dynamics_fit_recovers_time_varying_linear_dynamics(noise_std):
    rng = np.random.default_rng(1)
    T, dX, dU, N = 6, 3, 2, 40
    A = np.eye(dX) + 0.1 * rng.standard_normal((T, dX, dX))
    B, c = rng.standard_normal((T, dX, dU)), 0.1 * rng.standard_normal((T, dX))
    X, U = _linear_samples(rng, A, B, c, N, noise_std)
    dyn = fit_dynamics(X, U, prior=None)
    tol = 1e-4 if noise_std == 0 else 6 * noise_std
    for t in range(T - 1):
        assert np.abs(dyn.Fm[t] - np.hstack([A[t], B[t]])).max() < tol
        assert np.abs(dyn.fv[t] - c[t]).max() < tol
    if noise_std > 0:  # ML covariance of the residual: E = σ² (N − dX − dU − 1) / N
        var = np.mean([np.diag(dyn.dyn_covar[t]).mean() for t in range(T - 1)])
        assert var == pytest.approx(noise_std**2 * (N - dX - dU - 1) / N, rel=0.35)


@pytest.mark.parametrize("noise_std", [0.0, 0.02])
def test_gmm_prior_recovers_dynamics_from_fewer_samples_than_dimensions(noise_std):
    """N = 4 < dX + dU + 1 samples per step: only the prior (pooled over all steps) makes it identifiable."""
    rng = np.random.default_rng(6)
    T, dX, dU, N = 30, 3, 2, 4
    A1 = np.eye(dX) + 0.1 * rng.standard_normal((dX, dX))
    B1, c1 = rng.standard_normal((dX, dU)), 0.1 * rng.standard_normal(dX)
    A, B, c = np.tile(A1, (T, 1, 1)), np.tile(B1, (T, 1, 1)), np.tile(c1, (T, 1))
    X, U = _linear_samples(rng, A, B, c, N, noise_std)
    dyn = fit_dynamics(X, U, GMMPrior(n_clusters=2, max_samples=N, strength=1.0))
    errors = [np.abs(dyn.Fm[t] - np.hstack([A1, B1])).max() for t in range(T - 1)]
    assert max(errors) < (2e-3 if noise_std == 0 else 0.15)
    ml = fit_dynamics(X, U, prior=None)  # without the prior the same data do not determine Fm
    assert max(np.abs(ml.Fm[t] - np.hstack([A1, B1])).max() for t in range(T - 1)) > 10 * max(errors)


def test_pi2_weights_match_a_direct_computation():
    rng = np.random.default_rng(2)
    S, eta = rng.uniform(0, 3, size=12), 0.8
    direct = np.array([np.exp(-s / eta) for s in S])
    np.testing.assert_allclose(pi2_weights(S, eta), direct / direct.sum(), rtol=1e-12)
    # shift invariance and the limits: η → ∞ uniform, η → 0 arg-min
    np.testing.assert_allclose(pi2_weights(S + 1e4, eta), direct / direct.sum(), rtol=1e-9)
    np.testing.assert_allclose(pi2_weights(S, 1e9), np.full(12, 1 / 12), rtol=1e-6)
    assert pi2_weights(S, 1e-6)[np.argmin(S)] == pytest.approx(1.0)


def test_pi2_temperature_puts_the_weights_at_the_kl_bound():
    S = np.random.default_rng(3).uniform(0, 10, size=20)
    for epsilon in (0.1, 0.5, 1.0):
        P = pi2_weights(S, pi2_temperature(S, epsilon, eta_min=1e-6))
        kl_to_uniform = float(np.sum(P * np.log(P * len(S))))
        assert kl_to_uniform == pytest.approx(epsilon, rel=0.02)


def test_pi2_update_mean_is_the_weighted_feedforward_control():
    rng = np.random.default_rng(4)
    T, dX, dU, N = 5, 3, 2, 9
    lqr = _random_controller(rng, T, dX, dU)
    xi, costs = rng.standard_normal((N, T, dU)), rng.uniform(0, 1, (N, T))
    new, etas = pi2_update(lqr, xi, costs, costs, epsilon=0.5, covariance_damping=0.0, centered=False)
    S = cost_to_go(costs)
    for t in range(T):
        ffw = np.array([lqr.k[t] + np.linalg.cholesky(lqr.Sigma[t]) @ xi[i, t] for i in range(N)])
        w = np.exp(-S[:, t] / etas[t])
        w /= w.sum()
        np.testing.assert_allclose(new.k[t], w @ ffw, rtol=1e-9)
        weighted = (ffw - w @ ffw).T @ np.diag(w) @ (ffw - w @ ffw) / (1 - w @ w)  # reliability weights
        np.testing.assert_allclose(new.Sigma[t], weighted + 1e-10 * np.eye(dU), rtol=1e-8)
    np.testing.assert_array_equal(new.K, lqr.K)


def test_centred_pi2_update_removes_only_the_noise_mean():
    """Centred: ``k = k_LQR + L Σ P (ξ − ξ̄)``, the reference's k minus ``L ξ̄``; Σ the same; uniform
    weights (equal costs) leave k at the LQR controller's, where the reference moves it by ``L ξ̄``."""
    rng = np.random.default_rng(5)
    T, dX, dU, N = 4, 3, 2, 10
    lqr = _random_controller(rng, T, dX, dU)
    xi, costs = rng.standard_normal((N, T, dU)), rng.uniform(0, 1, (N, T))
    ref, _ = pi2_update(lqr, xi, costs, costs, epsilon=0.5, covariance_damping=0.0, centered=False)
    cen, _ = pi2_update(lqr, xi, costs, costs, epsilon=0.5, covariance_damping=0.0)
    L = lqr.chol()
    shift = np.einsum("tuv,tv->tu", L, xi.mean(axis=0))
    np.testing.assert_allclose(cen.k, ref.k - shift, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(cen.Sigma, ref.Sigma, rtol=1e-9)
    flat = np.ones((N, T))
    ref_u, _ = pi2_update(lqr, xi, flat, flat, epsilon=0.5, centered=False)
    cen_u, _ = pi2_update(lqr, xi, flat, flat, epsilon=0.5)
    np.testing.assert_allclose(cen_u.k, lqr.k, atol=1e-12)
    np.testing.assert_allclose(ref_u.k, lqr.k + shift, rtol=1e-9)
