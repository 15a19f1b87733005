"""The PILQR update batched over time steps gives the step-by-step loops' results (mimic.bench.pilqr_reference).

Tolerance: the batched products sum in another order than the per-step ones, so results agree to
float64 rounding amplified by the solves — held here to 1e-9 relative (measured: ≤ 3e-14 on the
mop's samples). The forward pass does the same products as before and is held bit for bit.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from mimic.bench import pilqr_reference as ref
from mimic.policies.pilqr import dynamics, lqr, safeguard
from mimic.policies.pilqr.algorithm import Pilqr
from mimic.policies.pilqr.config import AlgorithmConfig
from mimic.policies.pilqr.cost import StateActionQuadratic
from mimic.policies.pilqr.linear import LinearSystem, random_lq_problem
from mimic.policies.pilqr.lqr import LinearGaussianController, LinearGaussianDynamics

RTOL = 1e-9
DX, DU, T = 45, 6, 40  # the mop's state and action sizes, its horizon


def _close(a: np.ndarray, b: np.ndarray, rtol: float = RTOL) -> None:
    np.testing.assert_allclose(a, b, rtol=0, atol=rtol * max(float(np.max(np.abs(b))), 1e-300))


def _controller(rng: np.random.Generator, T: int, dX: int, dU: int) -> LinearGaussianController:
    A = rng.standard_normal((T, dU, dU))
    return LinearGaussianController(
        0.1 * rng.standard_normal((T, dU, dX)),
        rng.standard_normal((T, dU)),
        A @ A.transpose(0, 2, 1) + np.eye(dU),
    )


def _dynamics(rng: np.random.Generator, T: int, dX: int, dU: int) -> LinearGaussianDynamics:
    C = rng.standard_normal((T, dX, dX))
    S0 = rng.standard_normal((dX, dX))
    return LinearGaussianDynamics(
        0.1 * rng.standard_normal((T, dX, dX + dU)), rng.standard_normal((T, dX)),
        0.01 * C @ C.transpose(0, 2, 1), rng.standard_normal(dX), 0.01 * S0 @ S0.T,
    )  # fmt: skip


def test_forward_pass_is_bit_identical_to_the_block_assembly():
    rng = np.random.default_rng(0)
    pol, dyn = _controller(rng, T, DX, DU), _dynamics(rng, T, DX, DU)
    (mu, sigma), (mu_ref, sigma_ref) = lqr.forward_pass(pol, dyn), ref.forward_pass(pol, dyn)
    assert np.array_equal(mu, mu_ref) and np.array_equal(sigma, sigma_ref)


def test_kl_per_step_equals_the_step_by_step_sum():
    rng = np.random.default_rng(1)
    new, old, dyn = _controller(rng, T, DX, DU), _controller(rng, T, DX, DU), _dynamics(rng, T, DX, DU)
    mu, sigma = lqr.forward_pass(new, dyn)
    kl = lqr.kl_per_step(new, old, mu, sigma)
    assert np.all(kl > 0)
    _close(kl, ref.kl_per_step(new, old, mu, sigma))


def _mop_sized_samples(seed: int, N: int = 10) -> tuple[np.ndarray, np.ndarray]:
    """N rollouts of a random stable linear system of the mop's sizes (few samples: the prior matters)."""
    rng = np.random.default_rng(seed)
    A = np.eye(DX) + 0.05 * rng.standard_normal((DX, DX))
    A *= 0.98 / max(abs(np.linalg.eigvals(A)))
    sys = LinearSystem(
        A, 0.5 * rng.standard_normal((DX, DU)), np.zeros(DX), rng.standard_normal(DX), 0.01, 0.02
    )
    pol = LinearGaussianController.constant(T, DX, np.zeros(DU), 0.01)
    s = sys.rollouts(pol, N, rng)
    return s.X, s.U


@pytest.mark.parametrize("with_prior", [True, False])
def test_dynamics_fit_over_all_steps_equals_the_per_step_fit(with_prior):
    X, U = _mop_sized_samples(2, N=10 if with_prior else 60)  # without a prior: N > dX + dU
    fits = []
    for fit in (dynamics.fit_dynamics, ref.fit_dynamics):
        prior = dynamics.GMMPrior(8, 100, 10.0, 0) if with_prior else None
        X2, U2 = _mop_sized_samples(3, N=10 if with_prior else 60)
        if prior is not None:  # a second iteration: the mixture warm-starts from the first
            fit(X2, U2, prior)
        fits.append(fit(X, U, prior))
    new, old = fits
    for name in ("Fm", "fv", "dyn_covar", "x0mu", "x0sigma"):
        _close(getattr(new, name), getattr(old, name))


def test_prior_moments_of_all_steps_are_each_steps_moments():
    X, U = _mop_sized_samples(4)
    prior = dynamics.GMMPrior(8, 100, 10.0, 0)
    prior.update(X, U)
    tuples = dynamics.transition_tuples(X, U)
    mu, Phi = prior.moments(tuples)
    for t in (0, 17, T - 2):
        mu_t, Phi_t = ref.step_moments(prior, tuples[:, t])
        _close(mu[t], mu_t)
        _close(Phi[t], Phi_t)
        one_mu, one_Phi = prior.moments(tuples[:, t])  # the single-step form
        _close(one_mu, mu_t)
        _close(one_Phi, Phi_t)


def test_projection_from_the_ends_marginals_equals_the_bisection_with_forward_passes():
    """A PI² step that overshoots the bound: the λ found, the controller and its KL are the loop's."""
    rng = np.random.default_rng(5)
    old, dyn = _controller(rng, T, DX, DU), _dynamics(rng, T, DX, DU)
    lqr_pol = LinearGaussianController(old.K, old.k + 0.05 * rng.standard_normal((T, DU)), old.Sigma)
    pi2 = LinearGaussianController(old.K, old.k + 2.0 * rng.standard_normal((T, DU)), 1.5 * old.Sigma)
    eps = np.full(T, 0.05)
    for per_step in (True, False):
        new, before = (
            safeguard.project(lqr_pol, pi2, old, dyn, eps, per_step),
            ref.project(lqr_pol, pi2, old, dyn, eps, per_step),
        )
        assert 0.0 < before.lam < 1.0  # the case where the bisection runs
        assert new.lam == before.lam
        _close(new.kl, before.kl)
        _close(new.controller.Sigma, before.controller.Sigma)


def _run(samples, cfg, cost, pol, reference):
    pilqr, out = Pilqr(cfg, cost, pol), []
    for s in samples:
        if reference:
            with ref.reference_update():
                st = pilqr.iteration(s)
        else:
            st = pilqr.iteration(s)
        out.append((pilqr.controller, st))
    return out


@pytest.mark.parametrize("kl_constraint", ["per_step", "trajectory"])
def test_pilqr_iterations_give_the_step_by_step_controllers(kl_constraint):
    """Four PILQR iterations on fixed samples of an LQ problem: the same controllers and statistics."""
    sys, Q, R = random_lq_problem(0)
    cfg = AlgorithmConfig(kl_constraint=kl_constraint)
    pol = LinearGaussianController.constant(15, sys.dX, np.zeros(sys.dU), cfg.init_variance)
    rng = np.random.default_rng(0)
    samples = [sys.rollouts(pol, 10, rng) for _ in range(4)]  # fixed inputs, whatever the controller
    new = _run(samples, cfg, StateActionQuadratic(Q, R), pol, False)
    old = _run(samples, cfg, StateActionQuadratic(Q, R), pol, True)
    assert lqr.forward_pass is not ref.forward_pass  # the block restored the batched functions
    shares = []
    for (c_new, s_new), (c_old, s_old) in zip(new, old, strict=True):
        for a, b in ((c_new.K, c_old.K), (c_new.k, c_old.k), (c_new.Sigma, c_old.Sigma)):
            _close(a, b)
        for f in ("cost_mean", "kl", "eta", "kl_returned", "pi2_share", "residual_fraction"):
            assert getattr(s_new, f) == pytest.approx(getattr(s_old, f), rel=RTOL, abs=1e-12, nan_ok=True)
        shares.append(s_new.pi2_share)
    assert any(0 < x < 1 for x in shares)  # the projection bisected at least once


def test_the_mop_update_is_the_step_by_step_update(tmp_path):
    """On real mop rollouts (10 x 40 steps, 48 px, an untrained TCN): one update either way."""
    from mimic.bench.mop import _tcn, _update, recipe
    from mimic.policies.pilqr.lockstep import LockstepSampler
    from mimic.policies.pilqr.mop import LAYOUT, MopEnvFactory
    from mimic.robots.ur10e_scene import HOME_Q_RAD

    torch.set_num_threads(1)
    cfg = recipe(10, T)
    pol = LinearGaussianController.constant(T, LAYOUT.dim, HOME_Q_RAD, cfg.algorithm.init_variance)
    sampler = LockstepSampler(MopEnvFactory(str(_tcn(tmp_path, cfg.image_size)), T, 10.0, cfg.image_size), 10)
    try:
        samples = sampler.sample(pol)
    finally:
        sampler.shutdown()
    (_, _, new), (_, _, old) = _update(cfg, pol, samples), _update(cfg, pol, samples, reference=True)
    assert not np.array_equal(new.k, pol.k)  # the update moved the controller
    for a, b in ((new.K, old.K), (new.k, old.k), (new.Sigma, old.Sigma)):
        _close(a, b)
