"""The torchrl path: the controller module, the linear env, 1- and 2-process collectors give PILQR samples."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from mimic.policies.pilqr.envs import LinearEnvFactory, collect_samples, controller_module, make_collector
from mimic.policies.pilqr.linear import LinearSystem
from mimic.policies.pilqr.lqr import LinearGaussianController

T = 6


def _system() -> LinearSystem:
    A = np.array([[1.0, 0.1], [0.0, 0.9]])
    B = np.array([[0.0], [0.1]])
    return LinearSystem(A, B, np.array([0.0, 0.05]), np.array([1.0, 0.0]), x0_std=0.1)


def _controller(rng) -> LinearGaussianController:
    return LinearGaussianController(
        0.3 * rng.standard_normal((T, 1, 2)), rng.standard_normal((T, 1)), np.tile([[0.25]], (T, 1, 1))
    )


def test_controller_module_matches_the_numpy_controller():
    rng = np.random.default_rng(0)
    pol = _controller(rng)
    module = controller_module(pol).module
    x, xi = rng.standard_normal((T, 2)), rng.standard_normal((T, 1))
    u = module(torch.from_numpy(x), torch.arange(T).reshape(T, 1), torch.from_numpy(xi)).numpy()
    np.testing.assert_allclose(u, [pol.act(t, x[t], xi[t]) for t in range(T)], rtol=1e-12)


def _check_samples(s, pol, system, n):
    assert s.X.shape == (n, T, 2) and s.U.shape == (n, T, 1) and s.noise.shape == (n, T, 1)
    for i in range(n):
        for t in range(T):
            np.testing.assert_allclose(s.U[i, t], pol.act(t, s.X[i, t], s.noise[i, t]), rtol=1e-10)
            if t < T - 1:
                np.testing.assert_allclose(
                    s.X[i, t + 1], system.A @ s.X[i, t] + system.B @ s.U[i, t] + system.c, rtol=1e-10
                )
    assert len(np.unique(s.X[:, 0, 0])) == n  # every rollout starts from its own x0 draw
    assert len(np.unique(s.noise[:, 0, 0])) == n  # and explores with its own noise


@pytest.mark.parametrize(
    "workers", [1, pytest.param(2, marks=pytest.mark.slow)]
)  # 2: spawns 2 processes (~20-80 s)
def test_collector_rollouts_follow_the_system_and_the_updated_controller(workers):
    torch.set_num_threads(1)
    rng = np.random.default_rng(1)
    system, pol = _system(), _controller(rng)
    collector, policy = make_collector(LinearEnvFactory(system, T), pol, 4, workers=workers, seed=7)
    try:
        s = collect_samples(collector, policy, pol)
        _check_samples(s, pol, system, 4)
        pol2 = LinearGaussianController(pol.K, pol.k + 2.0, pol.Sigma)  # weights reach every worker
        _check_samples(collect_samples(collector, policy, pol2), pol2, system, 4)
    finally:
        collector.shutdown()
