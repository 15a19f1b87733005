"""Discrete MaxEnt IRL with goal-conditioned terminal states: likelihood, gradients, training."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from mimic.policies.goal_ioc import mdp
from mimic.policies.goal_ioc.mdp_autodiff import objective_t

W, H = 6, 5


@pytest.fixture(scope="module")
def world():
    rng = np.random.default_rng(0)
    phi = np.concatenate([rng.normal(size=(W * H, 3)), np.ones((W * H, 1))], 1)
    m = mdp.GridMDP.grid(W, H, phi)
    theta_true = np.array([0.8, -0.5, 0.3, -0.4])
    goals = np.array([W - 1, W * H - 1, W * (H - 1)])
    V = mdp.soft_values(m, theta_true, goals, 14)
    paths, gi = [], []
    for k in range(12):
        g = k % 3
        paths.append(mdp.sample_path(m, theta_true, V, g, 0, 11 + k % 4, rng))
        gi.append(g)
    return m, theta_true, goals, paths, np.array(gi)


def test_paths_end_at_their_goal_and_policy_normalises(world) -> None:
    m, theta, goals, paths, gi = world
    assert all(p[-1] == goals[g] for p, g in zip(paths, gi, strict=True))
    V = mdp.soft_values(m, theta, goals, 14)
    r = m.phi @ theta
    logpi = V[4][:, m.nbr] - (V[3] - r[None])[:, :, None]
    total = np.where(m.valid[None], np.exp(logpi), 0.0).sum(-1)
    np.testing.assert_allclose(total[np.isfinite(V[3])], 1.0, rtol=1e-12)


def test_likelihood_is_the_product_of_policy_steps(world) -> None:
    m, theta, goals, paths, gi = world
    V = mdp.soft_values(m, theta, goals, 14)
    path, r, g = paths[5], m.phi @ theta, int(gi[5])
    ll = mdp.prefix_loglik(m, theta, V, path)
    off = 14 - (len(path) - 1)
    steps = [
        V[off + t + 1, g, path[t + 1]] - V[off + t, g, path[t]] + r[path[t]] for t in range(len(path) - 1)
    ]
    np.testing.assert_allclose(ll[1:, g], np.cumsum(steps), rtol=1e-12)
    assert np.isfinite(ll[:, g]).all() and np.all(np.diff(ll[:, g]) <= 1e-12)


@pytest.mark.parametrize("kind", ["trajectory", "goal"])
def test_analytic_gradient_matches_autodiff_and_finite_differences(world, kind: str) -> None:
    m, theta_true, goals, paths, gi = world
    theta = theta_true + np.array([0.2, 0.1, -0.3, 0.05])
    J, g = mdp.objective(m, theta, paths, goals, gi, kind)
    th = torch.tensor(theta, dtype=torch.float64, requires_grad=True)
    Jt = objective_t(m, th, paths, goals, gi, kind)
    Jt.backward()
    assert pytest.approx(float(Jt.detach()), rel=1e-10) == J
    assert np.linalg.norm(g - th.grad.numpy()) <= 1e-6 * np.linalg.norm(th.grad.numpy())
    for j in range(len(theta)):
        e = np.zeros_like(theta)
        e[j] = 1e-6
        fd = (
            mdp.objective(m, theta + e, paths, goals, gi, kind)[0]
            - mdp.objective(m, theta - e, paths, goals, gi, kind)[0]
        ) / 2e-6
        assert fd == pytest.approx(g[j], rel=1e-5, abs=1e-8)


def test_training_both_objectives_improves_them(world) -> None:
    m, theta_true, goals, paths, gi = world
    theta0 = np.zeros(4)
    th_traj, curve = mdp.fit(m, theta0, paths, goals, gi, "trajectory", iters=60)
    assert curve[-1] > curve[0] + 0.05
    th_goal, _gcurve = mdp.fit(m, th_traj, paths, goals, gi, "goal", iters=30, lr=0.02)
    J_goal_at_traj = mdp.objective(m, th_traj, paths, goals, gi, "goal")[0]
    assert mdp.objective(m, th_goal, paths, goals, gi, "goal")[0] >= J_goal_at_traj - 1e-9
    assert np.sign(th_traj[0]) == np.sign(theta_true[0])
