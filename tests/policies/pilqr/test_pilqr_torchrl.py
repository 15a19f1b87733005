"""The torchrl path: the controller module, the linear env, 1- and 2-process collectors give PILQR samples."""

from __future__ import annotations

import socket

import numpy as np
import pytest
import torch

from mimic.errors import ConfigError, SimulationError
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


def _check_samples(s, pol, system, n, distinct=True):
    assert s.X.shape == (n, T, 2) and s.U.shape == (n, T, 1) and s.noise.shape == (n, T, 1)
    for i in range(n):
        for t in range(T):
            np.testing.assert_allclose(s.U[i, t], pol.act(t, s.X[i, t], s.noise[i, t]), rtol=1e-10)
            if t < T - 1:
                np.testing.assert_allclose(
                    s.X[i, t + 1], system.A @ s.X[i, t] + system.B @ s.U[i, t] + system.c, rtol=1e-10
                )
    if distinct:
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


def test_a_failed_rollout_is_dropped_and_reported_with_its_env_seed():
    torch.set_num_threads(1)
    rng = np.random.default_rng(2)
    system, pol = _system(), _controller(rng)
    factory = LinearEnvFactory(system, T, fail_at=(7, 0, 3))  # env seed 7 fails at step 3 once
    collector, policy = make_collector(factory, pol, 4, workers=1, seed=7)
    try:
        s = collect_samples(collector, policy, pol)
        assert (
            len(s.failures) >= 1
            and s.failures[0].startswith("env seed 7, rollout ")
            and "step 3" in s.failures[0]
        )
        assert 2 <= len(s.X) < 4  # the run goes on with the whole rollouts
        _check_samples(s, pol, system, len(s.X), distinct=False)
        assert collect_samples(collector, policy, pol).failures == ()  # the next batch is whole again
    finally:
        collector.shutdown()


def test_bad_backend_and_unreachable_ray_cluster_are_named():
    pol = _controller(np.random.default_rng(3))
    factory = LinearEnvFactory(_system(), T)
    with pytest.raises(ConfigError, match="backend must be one of \\('process', 'ray'\\), got 'mpi'"):
        make_collector(factory, pol, 2, backend="mpi")
    with pytest.raises(ConfigError, match="ray_address must be 'local' or 'host:port', got 'nowhere'"):
        make_collector(factory, pol, 2, workers=2, backend="ray", ray_address="nowhere")
    with socket.socket() as s:  # a port with nothing listening: bind, then close
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with pytest.raises(SimulationError, match=f"no Ray cluster answers at ray_address '127.0.0.1:{port}'"):
        make_collector(factory, pol, 2, workers=2, backend="ray", ray_address=f"127.0.0.1:{port}")


@pytest.mark.slow  # starts a local Ray instance (~20-80 s on 2 shared cores)
def test_ray_backend_collects_rollouts_and_reports_a_failed_one():
    torch.set_num_threads(1)
    rng = np.random.default_rng(4)
    system, pol = _system(), _controller(rng)
    factory = LinearEnvFactory(system, T, fail_at=(8, 0, 2))  # worker 1 (env seed 8) fails once
    collector, policy = make_collector(factory, pol, 4, workers=2, seed=7, backend="ray")
    try:
        s = collect_samples(collector, policy, pol)
        assert any(f.startswith("env seed 8, rollout") and "step 2" in f for f in s.failures), s.failures
        _check_samples(s, pol, system, len(s.X), distinct=False)
        pol2 = LinearGaussianController(pol.K, pol.k + 2.0, pol.Sigma)  # weights reach every actor
        s2 = collect_samples(collector, policy, pol2)
        _check_samples(s2, pol2, system, 4)
    finally:
        collector.shutdown()


@pytest.mark.slow  # spawns 2 worker processes (~20-80 s)
def test_a_dead_worker_process_stops_the_run_naming_its_seed():
    torch.set_num_threads(1)
    rng = np.random.default_rng(5)
    system, pol = _system(), _controller(rng)
    factory = LinearEnvFactory(system, T, fail_at=(8, 0, 2), crash=True)  # worker 1's process exits
    collector, policy = make_collector(factory, pol, 4, workers=2, seed=7)
    try:
        with pytest.raises(
            SimulationError, match="a rollout worker died \\(worker 0: env seed 7, worker 1: env seed 8\\)"
        ):
            collect_samples(collector, policy, pol)
    finally:
        collector.shutdown()
