"""The mop task: eq. 4.2/4.3 cost derivatives, the MopSim state, the torchrl mop env, the rollout API."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from mimic.policies.pilqr.config import PilqrConfig
from mimic.policies.pilqr.cost import (
    MopCost,
    MopState,
    StateActionQuadratic,
    evaluate_quadratic,
    quadratic_approximation,
)
from mimic.policies.pilqr.lqr import LinearGaussianController

LAY = MopState(n_joints=6, embed_dim=32)


def _mop_cost(T: int, rng, action_weight: float = 0.1) -> MopCost:
    v = rng.standard_normal((T, 32))
    return MopCost(
        v / np.linalg.norm(v, axis=1, keepdims=True),
        LAY,
        1.0,
        0.5,
        1e-3,
        200.0,
        -0.01,
        2000.0,
        -0.01,
        0.01,
        action_weight,
    )


def test_mop_cost_gradient_and_hessian_match_finite_differences():
    rng = np.random.default_rng(0)
    T, dX, dU = 3, LAY.dim, 6
    cost = _mop_cost(T, rng)
    X, U = rng.standard_normal((1, T, dX)) * 0.3, rng.standard_normal((1, T, dU))
    X[0, :, LAY.z] = [0.05, -0.02, 0.3]  # above, below, far above the floor
    d = cost(X, U)
    h = 1e-6
    for t in range(T):
        for j in [*list(range(0, dX, 5)), LAY.z]:
            e = np.zeros_like(X)
            e[0, t, j] = h
            fd = (cost(X + e, U).l - cost(X - e, U).l)[0, t] / (2 * h)
            assert d.lx[0, t, j] == pytest.approx(fd, rel=1e-5, abs=1e-7)
            fd_h = (cost(X + e, U).lx - cost(X - e, U).lx)[0, t] / (2 * h)
            np.testing.assert_allclose(d.lxx[0, t, j], fd_h, rtol=1e-4, atol=1e-5)
            fd_ux = (cost(X + e, U).lu - cost(X - e, U).lu)[0, t] / (2 * h)
            np.testing.assert_allclose(d.lux[0, t, :, j], fd_ux, rtol=1e-4, atol=1e-6)
        for j in range(dU):
            e = np.zeros_like(U)
            e[0, t, j] = h
            fd = (cost(X, U + e).l - cost(X, U - e).l)[0, t] / (2 * h)
            assert d.lu[0, t, j] == pytest.approx(fd, rel=1e-5, abs=1e-7)


def test_mop_height_term_is_the_piecewise_quadratic_of_eq_4_3():
    rng = np.random.default_rng(1)
    cost = _mop_cost(2, rng)
    X = np.zeros((1, 2, LAY.dim))
    X[0, :, LAY.z] = [0.06, 0.0]  # z_const = 0.01: above → a1 (b1 + z)², below → a2 (b2 + z)²
    np.testing.assert_allclose(cost.terms(X)["height"][0], [200.0 * 0.05**2, 2000.0 * 0.01**2])
    d = X[0, :, LAY.w] - cost.v
    np.testing.assert_allclose(
        cost.terms(X)["tcn"][0], np.sum(d * d, 1) + 0.5 * np.sqrt(1e-3 + np.sum(d * d, 1))
    )


def test_quadratic_approximation_is_exact_for_a_quadratic_cost_and_leaves_a_residual_otherwise():
    rng = np.random.default_rng(2)
    X, U = rng.standard_normal((5, 4, 3)), rng.standard_normal((5, 4, 2))
    quad = StateActionQuadratic(np.diag([1.0, 2.0, 3.0]), 0.1 * np.eye(2), x_target=np.array([0.5, 0, 0]))
    q = quadratic_approximation(X, U, quad(X, U))
    Xn, Un = rng.standard_normal((3, 4, 3)), rng.standard_normal((3, 4, 2))
    np.testing.assert_allclose(evaluate_quadratic(q, Xn, Un), quad(Xn, Un).l, rtol=1e-10)
    cost = _mop_cost(4, rng, action_weight=0.0)
    Xm, Um = rng.standard_normal((5, 4, LAY.dim)) * 0.2, rng.standard_normal((5, 4, 6))
    d = cost(Xm, Um)
    residual = d.l - evaluate_quadratic(quadratic_approximation(Xm, Um, d), Xm, Um)
    assert 1e-4 < np.abs(residual).max() < np.abs(d.l).max()


@pytest.fixture(scope="module")
def tcn_dir(tmp_path_factory):
    from mimic.policies.tcn.config import TcnConfig
    from mimic.policies.tcn.embed import save_tcn
    from mimic.policies.tcn.model import TCN

    torch.manual_seed(0)
    out = tmp_path_factory.mktemp("tcn") / "tcn"
    save_tcn(out, TCN(TcnConfig(image_size=32)), {"val_demonstrators": []})
    return out


def test_mop_sim_state_is_joints_embedding_and_mop_height(tcn_dir):
    from mimic.policies.pilqr.mop import MopSim
    from mimic.policies.tcn.embed import embed_frames

    sim = MopSim(tcn_dir, control_hz=10.0, image_size=32)
    try:
        x = sim.reset()
        x = sim.step(sim.q_home + 0.05)
        obs = sim.robot.observe()
        np.testing.assert_allclose(x[LAY.q], obs["q_rad"])
        np.testing.assert_allclose(x[LAY.qd], obs["qd_rad_s"])
        assert x[LAY.z] == pytest.approx(float(obs["mop_height_m"][0]))
        w = embed_frames(sim.tcn, sim.robot.render("first_person", 32, 32)[None])[0]
        np.testing.assert_allclose(x[LAY.w], w, atol=1e-6)
        assert np.linalg.norm(x[LAY.w]) == pytest.approx(1.0, abs=1e-5)
    finally:
        sim.close()


def test_mop_env_collector_and_rollout_api_round_trip(tcn_dir, tmp_path):
    from mimic.policies.pilqr.envs import collect_samples, make_collector
    from mimic.policies.pilqr.mop import MopEnvFactory
    from mimic.policies.pilqr.rollout import MopPolicy, load_controller, rollout, save_policy
    from mimic.robots.ur10e_scene import HOME_Q_RAD

    torch.set_num_threads(1)
    T = 4
    pol = LinearGaussianController.constant(T, LAY.dim, HOME_Q_RAD, 0.01)
    collector, module = make_collector(MopEnvFactory(str(tcn_dir), T, 10.0, 32), pol, 2, workers=1, seed=0)
    try:
        s = collect_samples(collector, module, pol)
    finally:
        collector.shutdown()
    assert s.X.shape == (2, T, LAY.dim) and s.U.shape == (2, T, 6)
    np.testing.assert_allclose(s.X[:, 0, LAY.q], np.tile(HOME_Q_RAD, (2, 1)), atol=1e-9)  # both start at home
    np.testing.assert_allclose(
        s.U[0, 1], HOME_Q_RAD + 0.1 * s.noise[0, 1], rtol=1e-12
    )  # u = k + L ξ, L = 0.1 I
    cfg = PilqrConfig(horizon=T, image_size=32)
    v = np.tile(np.eye(32)[0], (T, 1))
    policy = MopPolicy(pol, cfg, v, str(tcn_dir), 3, np.arange(T) * 3, {"motion": "scrub"})
    save_policy(tmp_path / "pilqr", policy)
    again = load_controller(tmp_path / "pilqr")
    np.testing.assert_array_equal(again.controller.k, pol.k)
    assert again.human_episode == 3 and again.meta["motion"] == "scrub"
    a = rollout(again, cameras=("third_person",), image_size=32)
    b = rollout(again, cameras=("third_person",), image_size=32)
    assert a["frames"]["third_person"].shape == (T + 1, 32, 32, 3)
    assert a["mop_head_pos_m"].shape == (T + 1, 3) and a["cost"].shape == (T,)
    np.testing.assert_array_equal(
        a["mop_head_pos_m"], b["mop_head_pos_m"]
    )  # the mean controller is deterministic
    np.testing.assert_allclose(a["mop_box_uvz_m"][:, 1], a["mop_head_pos_m"][:, 1])
