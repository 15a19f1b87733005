"""The lockstep mop rollouts against the per-frame path: same physics, pixels, noise, costs and TCN terms."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from mimic.bench.mop_reference import reference_substeps
from mimic.errors import SimulationError
from mimic.policies.pilqr.envs import LinearEnvFactory, collect_samples, make_collector
from mimic.policies.pilqr.linear import LinearSystem
from mimic.policies.pilqr.lockstep import LockstepMop, LockstepSampler, NoiseStreams
from mimic.policies.pilqr.lqr import LinearGaussianController
from mimic.policies.pilqr.mop import LAYOUT, MopEnvFactory, MopSim
from mimic.policies.tcn.config import TcnConfig
from mimic.policies.tcn.embed import embed_batch, embed_frames, save_tcn
from mimic.policies.tcn.model import TCN
from mimic.robots.ur10e_mop import CAMERAS, UR10eMopAdapter
from mimic.robots.ur10e_scene import HOME_Q_RAD
from mimic.robots.ur10e_start import start_state

S = 32  # small frames keep the test quick; the paths are the same at any size
# Tolerances. The batched TCN sums its convolutions in another order than one frame per call (oneDNN
# picks the algorithm by batch size): embeddings differ by ~5e-7 (float32 rounding). Without feedback
# on w (the initial controller) the physics is then bit-identical; with feedback the difference enters
# u_t and grows (a pixel that flips moves the spatial-softmax keypoints), so that case is held to a
# few steps.
EMBED_ATOL = 5e-6
COST_RTOL = 1e-5


@pytest.fixture(scope="module")
def tcn_dir(tmp_path_factory):
    torch.manual_seed(0)
    return save_tcn(tmp_path_factory.mktemp("lockstep") / "tcn", TCN(TcnConfig(image_size=S)), {})


def _per_frame(tcn_dir, pol, noise):
    """The per-frame path: one MopSim, one rollout after another, one frame per TCN call."""
    sim = MopSim(tcn_dir, 10.0, S)
    n, T, _ = noise.shape
    X = np.zeros((n, T, LAYOUT.dim))
    for i in range(n):
        x = sim.reset()
        for t in range(T):
            X[i, t] = x
            if t < T - 1:
                x = sim.step(pol.act(t, x, noise[i, t]))
    sim.close()
    return X


def _controller(T, rng, gain):
    pol = LinearGaussianController.constant(T, LAYOUT.dim, HOME_Q_RAD, 1e-3)
    K = np.zeros_like(pol.K)
    K[:, :, LAYOUT.w] = gain * rng.standard_normal((T, LAYOUT.n_joints, LAYOUT.embed_dim))
    return LinearGaussianController(K, pol.k, pol.Sigma)


def _cost_terms(X, U):
    from mimic.policies.pilqr.config import PilqrConfig
    from mimic.policies.pilqr.rollout import make_cost

    v = np.tile(np.eye(LAYOUT.embed_dim)[0], (X.shape[1], 1))
    cost = make_cost(PilqrConfig(horizon=X.shape[1], image_size=S), v)
    return cost(X, U).l, cost.terms(X)


@pytest.mark.parametrize(("T", "gain"), [(12, 0.0), (4, 0.05)])
def test_lockstep_states_costs_and_tcn_terms_equal_the_per_frame_path(tcn_dir, T, gain):
    rng = np.random.default_rng(3)
    pol, noise = _controller(T, rng, gain), rng.standard_normal((3, T, LAYOUT.n_joints))
    X_ref = _per_frame(tcn_dir, pol, noise)
    sim = LockstepMop(MopEnvFactory(str(tcn_dir), T, 10.0, S), 3)
    res = sim.run(pol, noise)
    sim.close()
    assert (res.failed_at == -1).all()
    w, rest = LAYOUT.w, np.r_[0 : 2 * LAYOUT.n_joints, LAYOUT.z]
    np.testing.assert_allclose(res.X[..., w], X_ref[..., w], rtol=0, atol=EMBED_ATOL)
    if gain == 0.0:  # no feedback on w: the same joint targets, so bit-identical physics
        np.testing.assert_array_equal(res.X[..., rest], X_ref[..., rest])
    else:
        np.testing.assert_allclose(res.X[..., rest], X_ref[..., rest], rtol=0, atol=1e-5)  # rad, rad/s, m
    U_ref = np.stack([[pol.act(t, X_ref[i, t], noise[i, t]) for t in range(T)] for i in range(3)])
    (c, terms), (c_ref, terms_ref) = _cost_terms(res.X, res.U), _cost_terms(X_ref, U_ref)
    np.testing.assert_allclose(c, c_ref, rtol=COST_RTOL)
    np.testing.assert_allclose(terms["tcn"], terms_ref["tcn"], rtol=COST_RTOL)
    assert np.abs(terms["tcn"]).sum() > 0  # the TCN term is not trivially zero


@pytest.mark.parametrize("camera", ["first_person", "third_person"])
def test_batch_rendering_gives_each_robots_own_pixels(camera):
    """Over poses across the box (random targets, 0.3 rad spread), culled or not, every pixel is render()'s."""
    from mimic.robots.render_env import outside_view

    rng = np.random.default_rng(0)
    robots = [UR10eMopAdapter(10.0) for _ in range(4)]
    for r in robots:
        r.reset()
        r.reset_to(start_state(None))
    culled = 0
    for _ in range(5):
        for r in robots:
            r.apply_joint_targets(HOME_Q_RAD + 0.3 * rng.standard_normal(6))
        frames = robots[0].render_batch(robots, camera, np.zeros((4, S, S, 3), np.uint8))
        for r, f in zip(robots, frames, strict=True):
            np.testing.assert_array_equal(f, r.render(camera, S, S))
            culled += int(outside_view(r.model, r.data, r.model.camera(CAMERAS[camera]).id, 1.0).sum())
        assert not np.array_equal(frames[0], frames[1])  # different poses, different views
    if camera == "first_person":
        assert culled > 0  # the arm behind the mop's camera is left out: the case that saves time
    with pytest.raises(SimulationError, match=r"out must be \(4, H, W, 3\) uint8"):
        robots[0].render_batch(robots, camera, np.zeros((2, S, S, 3), np.uint8))


def test_culled_geoms_have_no_pixel_in_a_segmentation_render():
    from mimic.robots.render_env import outside_view

    rng = np.random.default_rng(2)
    r = UR10eMopAdapter(10.0)
    r.reset()
    r.reset_to(start_state(None))
    ren = r._renderer("first_person", 64, 64)
    cam = r.model.camera(CAMERAS["first_person"]).id
    for _ in range(6):
        r.apply_joint_targets(HOME_Q_RAD + 0.3 * rng.standard_normal(6))
        ren.enable_segmentation_rendering()
        ren.update_scene(r.data, camera=cam, scene_option=r._vopt)
        seen = set(np.unique(ren.render()[..., 0]).tolist())
        ren.disable_segmentation_rendering()
        assert not seen & set(np.flatnonzero(outside_view(r.model, r.data, cam, 1.0)).tolist())


def test_physics_step_is_bit_identical_to_the_plain_pd_loop():
    rng = np.random.default_rng(1)
    a, b = UR10eMopAdapter(10.0), UR10eMopAdapter(10.0)
    for r in (a, b):
        r.reset()
        r.reset_to(start_state(None))
    for _ in range(8):
        q = HOME_Q_RAD + 0.3 * rng.standard_normal(6)
        a.apply_joint_targets(q)
        reference_substeps(b, q)
        np.testing.assert_array_equal(a.get_state(), b.get_state())


def test_embed_batch_matches_embed_frames_and_refuses_other_sizes(tcn_dir):
    from mimic.policies.tcn.embed import load_tcn

    model = load_tcn(tcn_dir)
    frames = np.random.default_rng(0).integers(0, 255, (5, S, S, 3), dtype=np.uint8)
    ref = np.stack([embed_frames(model, f[None])[0] for f in frames])
    np.testing.assert_allclose(embed_batch(model, frames), ref, rtol=0, atol=EMBED_ATOL)
    with pytest.raises(
        SimulationError, match=rf"takes \(B, {S}, {S}, 3\) uint8 frames, got \(5, 16, 16, 3\)"
    ):
        embed_batch(model, frames[:, :16, :16])


@pytest.mark.parametrize("workers", [1, pytest.param(2, marks=pytest.mark.slow)])  # 2: spawns a process
def test_noise_streams_are_the_torchrl_collectors(workers):
    """Per worker seed: one draw per batch reset, T + 1 per rollout (the first T are ξ)."""
    torch.set_num_threads(1)
    T, n = 5, 4
    system = LinearSystem(np.eye(2), np.ones((2, 1)), np.zeros(2), np.zeros(2))  # draws no noise itself
    pol = LinearGaussianController.constant(T, 2, np.zeros(1), 1.0)
    collector, module = make_collector(LinearEnvFactory(system, T), pol, n, workers=workers, seed=7)
    streams = NoiseStreams(7, workers, 1)
    try:
        for _ in range(3):
            got = collect_samples(collector, module, pol).noise
            np.testing.assert_array_equal(got, np.concatenate(streams.batch(n // workers, T)))
    finally:
        collector.shutdown()


@pytest.mark.slow  # spawns a worker process (~10-30 s on shared cores)
def test_two_lockstep_workers_give_the_one_worker_rollouts_of_their_seeds(tcn_dir):
    T = 3
    pol = _controller(T, np.random.default_rng(0), 0.0)
    factory = MopEnvFactory(str(tcn_dir), T, 10.0, S)
    two = LockstepSampler(factory, 4, workers=2, seed=5)
    try:
        s2 = two.sample(pol)
    finally:
        two.shutdown()
    for i, seed in enumerate((5, 6)):  # worker i explores with seed + i, as its own 1-worker sampler would
        one = LockstepSampler(factory, 2, workers=1, seed=seed)
        s1 = one.sample(pol)
        one.shutdown()
        np.testing.assert_array_equal(s2.noise[2 * i : 2 * i + 2], s1.noise)
        np.testing.assert_array_equal(s2.X[2 * i : 2 * i + 2], s1.X)


def test_a_failed_rollout_is_dropped_and_named(tcn_dir):
    T = 4
    pol = _controller(T, np.random.default_rng(0), 0.0)
    sampler = LockstepSampler(MopEnvFactory(str(tcn_dir), T, 10.0, S), 3, seed=0)
    sampler.noise.batch = lambda n, T: [
        np.where(np.arange(n)[:, None, None] == 1, np.nan, 0.0) * np.ones((n, T, 6))
    ]
    try:
        s = sampler.sample(pol)
    finally:
        sampler.shutdown()
    assert s.X.shape == (2, T, LAYOUT.dim) and len(s.failures) == 1
    assert s.failures[0].startswith(
        "env seed 0, rollout 1, step 0: ur10e-mop joint vector must be 6 finite values"
    )


def test_a_batch_with_fewer_than_two_whole_rollouts_is_an_error_naming_them(tcn_dir):
    T = 3
    pol = _controller(T, np.random.default_rng(0), 0.0)
    sampler = LockstepSampler(MopEnvFactory(str(tcn_dir), T, 10.0, S), 2, seed=4)
    sampler.noise.batch = lambda n, T: [np.full((n, T, 6), np.nan)]  # every rollout fails at its first step
    try:
        with pytest.raises(
            SimulationError,
            match=r"only 0 whole rollouts in the batch \(need 2\); failed: env seed 4, rollout 0, step 0",
        ):
            sampler.sample(pol)
    finally:
        sampler.shutdown()
