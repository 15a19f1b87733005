"""PILQR as published (Chebotar et al. 2017), checked on random LQ problems made from seeds at test time.

The optimum is exact (backward Riccati, certainty-equivalent under additive noise) and the expected
cost of a linear controller under the true linear-Gaussian system is exact (Gaussian marginals), so
"how far from optimal" is a number, not an estimate.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mimic.config import from_dict
from mimic.errors import ConfigError
from mimic.policies.pilqr.algorithm import Pilqr, residual_step_factor, simulated_cost
from mimic.policies.pilqr.config import AlgorithmConfig, PilqrConfig
from mimic.policies.pilqr.cost import CostDerivatives, StateActionQuadratic, quadratic_approximation
from mimic.policies.pilqr.linear import (
    LinearSystem,
    expected_mean_cost,
    random_lq_problem,
    riccati_controller,
    true_dynamics,
)
from mimic.policies.pilqr.lqr import (
    LinearGaussianController,
    backward_pass,
    lqr_flm_per_step,
)

T = 15


def _run(sys: LinearSystem, cost, cfg: AlgorithmConfig, iterations: int, seed: int) -> tuple[Pilqr, list]:
    pilqr = Pilqr(
        cfg, cost, LinearGaussianController.constant(T, sys.dX, np.zeros(sys.dU), cfg.init_variance)
    )
    rng = np.random.default_rng(1000 + seed)
    controllers = [pilqr.controller]
    for _ in range(iterations):
        pilqr.iteration(sys.rollouts(pilqr.controller, cfg.samples, rng))
        controllers.append(pilqr.controller)
    return pilqr, controllers


def test_residual_is_zero_with_the_exact_model_and_no_noise_and_carries_model_error_otherwise():
    sys, Q, R = random_lq_problem(3, noise_std=0.0, x0_std=0.0)
    rng = np.random.default_rng(0)
    pol = LinearGaussianController.constant(T, sys.dX, np.zeros(sys.dU), 1.0)
    s = sys.rollouts(pol, 6, rng)
    cost = StateActionQuadratic(Q, R)
    d = cost(s.X, s.U)
    qcost = quadratic_approximation(s.X, s.U, d)
    exact = simulated_cost(s, pol, true_dynamics(sys, T), qcost)
    np.testing.assert_allclose(exact, d.l, rtol=1e-9, atol=1e-9)
    wrong = dataclasses.replace(true_dynamics(sys, T), Fm=true_dynamics(sys, T).Fm * 1.05)
    assert np.abs(d.l - simulated_cost(s, pol, wrong, qcost)).max() > 1e-3


def test_residual_step_rule_halves_doubles_and_keeps():
    costs = np.ones((4, 5))
    res = np.array([2.0, 0.01, 0.3, 0.01, 0.01]) * np.ones((4, 1))  # cost-to-go fractions per step
    f = residual_step_factor(res, costs, 0.2, 0.05, per_step=True)
    frac = np.cumsum(res[0, ::-1])[::-1] / np.arange(5, 0, -1)
    np.testing.assert_array_equal(f, np.where(frac > 0.2, 0.5, np.where(frac < 0.05, 2.0, 1.0)))
    assert set(f) == {0.5, 1.0, 2.0}
    assert len(set(residual_step_factor(res, costs, 0.2, 0.05, per_step=False))) == 1


def test_per_step_backward_pass_with_equal_duals_is_the_trajectory_wide_one():
    sys, Q, R = random_lq_problem(1)
    rng = np.random.default_rng(2)
    old = LinearGaussianController.constant(T, sys.dX, np.zeros(sys.dU), 0.5)
    s = sys.rollouts(old, 5, rng)
    qcost = quadratic_approximation(s.X, s.U, StateActionQuadratic(Q, R)(s.X, s.U))
    dyn = true_dynamics(sys, T)
    a, b = backward_pass(qcost, dyn, old, 0.7), backward_pass(qcost, dyn, old, np.full(T, 0.7))
    np.testing.assert_allclose(a.K, b.K, rtol=1e-10)
    np.testing.assert_allclose(a.k, b.k, rtol=1e-10)
    res = lqr_flm_per_step(qcost, dyn, old, np.full(T, 0.2))
    assert res.converged and np.all(res.kl <= 0.2 * 1.02) and np.all(res.kl >= 0.2 * 0.8)


def _sampled_kl(sys: LinearSystem, new, old, n: int, rng) -> np.ndarray:
    """``E_{x_t}[KL(new(u|x) || old(u|x))]`` per step, x_t sampled by running ``new`` on the true system."""
    x = sys.x0 + sys.x0_std * rng.standard_normal((n, sys.dX))
    out = np.zeros(new.T)
    for t in range(new.T):
        P = np.linalg.inv(old.Sigma[t])
        d = x @ (new.K[t] - old.K[t]).T + (new.k[t] - old.k[t])
        logdets = np.linalg.slogdet(old.Sigma[t])[1] - np.linalg.slogdet(new.Sigma[t])[1]
        out[t] = 0.5 * np.mean(
            np.trace(P @ new.Sigma[t]) - new.dU + logdets + np.einsum("ni,ij,nj->n", d, P, d)
        )
        u = x @ new.K[t].T + new.k[t] + rng.standard_normal((n, sys.dU)) @ np.linalg.cholesky(new.Sigma[t]).T
        x = x @ sys.A.T + u @ sys.B.T + sys.c + sys.noise_std * rng.standard_normal((n, sys.dX))
    return out


def _ratios(seed: int, iterations: int) -> tuple[np.ndarray, list[float]]:
    """Exact J(mean controller)/J* per iteration and max_t (sampled true KL_t of the LQR-FLM step)/ε_t."""
    sys, Q, R = random_lq_problem(seed)
    cfg = AlgorithmConfig()  # the default config: PILQR, per-step KL, residual step rule
    J_star = expected_mean_cost(sys, riccati_controller(sys, Q, R, T), Q, R)
    pilqr = Pilqr(
        cfg,
        StateActionQuadratic(Q, R),
        LinearGaussianController.constant(T, sys.dX, np.zeros(sys.dU), cfg.init_variance),
    )
    rng = np.random.default_rng(1000 + seed)
    ratio, kl = [expected_mean_cost(sys, pilqr.controller, Q, R) / J_star], []
    for _ in range(iterations):
        pilqr.iteration(sys.rollouts(pilqr.controller, cfg.samples, rng))
        ratio.append(expected_mean_cost(sys, pilqr.controller, Q, R) / J_star)
        step = pilqr.last_step
        kl.append(float(np.max(_sampled_kl(sys, step.lqr, step.old, 2000, rng) / step.epsilon)))
    return np.array(ratio), kl


@pytest.mark.parametrize("seed", range(6))  # ~2 s each
def test_default_pilqr_near_the_riccati_optimum_with_process_noise(seed):
    """The issue's target, default config: J(mean controller) ≤ 1.05 J* by iteration 20 and staying
    there to iteration 40 (measured on 24 seeds in docs/mop_rl.md: 23 of 24, seed 18 at 1.054).
    The KL against the true dynamics is an envelope, not that target: within 1.2x ε_t in the first
    4 iterations and in the median iteration, up to ~2x in late ones, where the step moves the states
    less than the fitted model errs about them (docs/mop_rl.md)."""
    ratio, kl = _ratios(seed, 40)
    assert ratio[0] > 1.3  # the initial controller is far from optimal
    assert ratio[20:].max() <= 1.05, f"J/J* by iteration: {np.round(ratio, 3)}"
    assert max(kl[:4]) <= 1.2 and np.median(kl) <= 1.2 and max(kl) <= 2.5, f"true KL / ε: {np.round(kl, 2)}"


def test_reference_pi2_update_drifts_where_the_centred_one_does_not():
    """With the *exact* dynamics (so the model cannot be blamed) the reference code's PI² mean update
    moves k by ``L ξ̄`` each iteration; on seed 0 that alone keeps J above 1.1 J* (docs/mop_rl.md) —
    without our safeguards. With them (the PI² step kept within the KL bound, a worse step undone)
    the reference update stays within 1.05 J* too."""
    sys, Q, R = random_lq_problem(0)
    J_star = expected_mean_cost(sys, riccati_controller(sys, Q, R, T), Q, R)
    exact = true_dynamics(sys, T)
    worst = {}
    for centred, guarded in ((True, False), (False, False), (False, True)):
        cfg = AlgorithmConfig(pi2_centered=centred, keep_best=guarded, bound_pi2=guarded)
        pilqr = Pilqr(
            cfg,
            StateActionQuadratic(Q, R),
            LinearGaussianController.constant(T, sys.dX, np.zeros(sys.dU), cfg.init_variance),
        )
        rng = np.random.default_rng(1000)
        ratios = []
        for _ in range(40):
            with pytest.MonkeyPatch.context() as mp:
                mp.setattr("mimic.policies.pilqr.algorithm.fit_dynamics", lambda X, U, prior=None: exact)
                pilqr.iteration(sys.rollouts(pilqr.controller, cfg.samples, rng))
            ratios.append(expected_mean_cost(sys, pilqr.controller, Q, R) / J_star)
        worst[centred, guarded] = max(ratios[20:])
    assert worst[True, False] <= 1.05 < 1.1 <= worst[False, False], worst
    assert worst[False, True] <= 1.05, worst


def test_lqr_flm_step_meets_its_per_step_bound_against_the_true_dynamics_early_on():
    ratio, kl = _ratios(1, 3)
    assert ratio[-1] < ratio[0]
    assert max(kl) <= 1.2, f"max_t true KL_t / ε_t per iteration: {np.round(kl, 3)}"


@dataclasses.dataclass(frozen=True)
class _RegionCost:
    """``0.1‖x‖² + 0.05‖u‖²`` plus ``w`` per step outside a disc of radius r around x* in the last steps.

    The disc term is flat almost everywhere (zero gradient and Hessian: what the GPS code's binary
    region cost is), so LQR-FLM's quadratic model cannot see it; only the sampled costs carry it.
    """

    x_target: np.ndarray
    radius: float = 0.5
    weight: float = 1.0
    last_steps: int = 5

    def __call__(self, X: np.ndarray, U: np.ndarray) -> CostDerivatives:
        base = StateActionQuadratic(0.1 * np.eye(X.shape[2]), 0.05 * np.eye(U.shape[2]))(X, U)
        outside = np.linalg.norm(X - self.x_target, axis=2) > self.radius
        outside[:, : X.shape[1] - self.last_steps] = False
        return dataclasses.replace(base, l=base.l + self.weight * outside)


def _mc_cost(sys: LinearSystem, pol, cost, n: int, seed: int) -> float:
    mean = LinearGaussianController(pol.K, pol.k, np.full_like(pol.Sigma, 0.0) + 1e-12 * np.eye(pol.dU))
    s = sys.rollouts(mean, n, np.random.default_rng(seed))
    return float(cost(s.X, s.U).l.sum(axis=1).mean())


@pytest.mark.parametrize("seed", [0, pytest.param(1, marks=pytest.mark.slow)])  # ~10-60 s each
def test_pilqr_beats_lqr_flm_on_a_cost_the_quadratic_model_cannot_see(seed):
    rng = np.random.default_rng(seed)
    x_target = np.array([1.0, 0.0]) @ np.linalg.qr(rng.standard_normal((2, 2)))[0]
    sys = LinearSystem(np.eye(2), 0.5 * np.eye(2), np.zeros(2), np.zeros(2), 0.01, 0.02)
    cost = _RegionCost(x_target)
    results = {}
    for use_pi2 in (True, False):
        # the published algorithm: with bound_pi2 (the default) the returned controller stays in
        # LQR-FLM's trust region and PILQR ties LQR-FLM here (5.002 vs 5.002 on seed 0, docs/mop_rl.md)
        cfg = AlgorithmConfig(use_pi2=use_pi2, bound_pi2=False, keep_best=False)
        pilqr, _ = _run(sys, cost, cfg, 20, seed)
        results[use_pi2] = _mc_cost(sys, pilqr.controller, cost, 2000, 99)
    assert results[True] < 0.8 * results[False], f"PILQR {results[True]:.3f} vs LQR-FLM {results[False]:.3f}"


def test_pi2_alone_improves_the_cost_without_a_model():
    sys, Q, R = random_lq_problem(4)
    cfg = AlgorithmConfig(use_lqr=False)
    J = lambda c: expected_mean_cost(sys, c, Q, R)  # noqa: E731
    pilqr, controllers = _run(sys, StateActionQuadratic(Q, R), cfg, 10, 4)
    assert J(controllers[-1]) < 0.9 * J(controllers[0])
    assert pilqr.last_step.dynamics is None and np.array_equal(controllers[-1].K, controllers[0].K)


@pytest.mark.parametrize(
    ("key", "value", "expected"),
    [
        ("base_kl_step", -0.1, "base_kl_step must be > 0 (a KL bound in nats per step), got -0.1"),
        ("kl_constraint", "steps", "kl_constraint must be one of ('per_step', 'trajectory'), got 'steps'"),
        ("step_rule", "adaptive", "step_rule must be one of ('residual', 'improvement', 'constant')"),
    ],
)
def test_bad_algorithm_values_are_named(tmp_path, key, value, expected):
    with pytest.raises(ConfigError, match=expected.replace("(", r"\(").replace(")", r"\)")):
        from_dict(PilqrConfig, {"algorithm": {key: value}}, source="pilqr.toml")


def test_negative_kl_step_in_a_toml_fails_the_cli_naming_file_and_value(tmp_path, capsys):
    from mimic.cli import main

    toml = tmp_path / "bad.toml"
    toml.write_text("[algorithm]\nbase_kl_step = -0.2\n")
    argv = ["train", "pilqr", "--dataset", str(tmp_path), "--tcn", str(tmp_path), "--motion", "scrub",
            "--out", str(tmp_path / "o"), "--config", str(toml)]  # fmt: skip
    assert main(argv) != 0
    err = capsys.readouterr().err
    assert str(toml) in err and "base_kl_step must be > 0" in err and "-0.2" in err
    assert "Traceback" not in err and not (tmp_path / "o").exists()


def test_both_updates_off_is_rejected():
    with pytest.raises(ConfigError, match="use_lqr and use_pi2 are both false"):
        AlgorithmConfig(use_lqr=False, use_pi2=False)
