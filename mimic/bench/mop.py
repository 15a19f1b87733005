"""Mop-learning benchmarks (thesis ch. 4, issue §7), each against a baseline measured in the same call.

| row | value | baseline |
|---|---|---|
| TCN embedding (batch) | frames/s, batch 64 at the TCN input size | the same frames one at a time |
| TCN training | s per 100 triplet steps (batch 32) | (none) |
| PILQR iteration, per-frame path (:mod:`mimic.bench.mop_reference`, its update with :mod:`mimic.bench.pilqr_reference`'s loops) and its parts | s | the whole iteration, s (ratio = share) |
| PILQR iteration, lockstep in 1 and 2 processes (:mod:`mimic.policies.pilqr.lockstep`) | s, target <= 1 s | the per-frame path, same run |
| lockstep vs per-frame total cost, same noise | max relative difference | (none) |
| PILQR update alone (batched over time steps) | s, best of 3 on the lockstep samples | the step-by-step loops, same samples |
| batched vs step-by-step update: the new controller | max relative difference of K, k, Σ | (none) |
| rollout throughput, 2 workers | control steps/s through a torchrl ``MultiSyncCollector`` | the same with 1 worker (``Collector``) |
| collector start-up, 2 workers | s until the workers are ready | (none) |
| PILQR run, 4 Ray workers | s for a short PILQR run (rollouts through a torchrl ``RayCollector`` on a local Ray instance) | the same run with 1 worker in this process |

The TCN is untrained (same architecture and cost as a trained one); the scene is the real
UR10e + mop simulator. The iteration rows use the shipped ``policies/pilqr.toml`` (48 px views, its
cost and algorithm) with the initial controller. ``quick`` shrinks horizons and sample counts.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from mimic.bench import BenchRow
from mimic.bench.mop_reference import per_frame_rollouts, reference_sim
from mimic.bench.pilqr_reference import reference_update
from mimic.policies.pilqr.algorithm import Pilqr, Samples
from mimic.policies.pilqr.config import AlgorithmConfig, PilqrConfig
from mimic.policies.pilqr.envs import collect_samples, make_collector
from mimic.policies.pilqr.lockstep import LockstepSampler, NoiseStreams
from mimic.policies.pilqr.lqr import LinearGaussianController
from mimic.policies.pilqr.mop import LAYOUT, MopEnvFactory, MopSim
from mimic.policies.pilqr.rollout import make_cost
from mimic.policies.pilqr.train import DEFAULT_CONFIG
from mimic.policies.runtime import load_recipe
from mimic.policies.tcn.config import TcnConfig
from mimic.policies.tcn.data import Take
from mimic.policies.tcn.embed import embed_frames, load_tcn, save_tcn
from mimic.policies.tcn.model import TCN
from mimic.policies.tcn.train import train_tcn
from mimic.robots.render_env import setup_rendering
from mimic.robots.ur10e_scene import HOME_Q_RAD

SUITE = "mop"


def _tcn(tmp: Path, size: int) -> Path:
    import torch

    torch.manual_seed(0)
    return save_tcn(tmp / "tcn", TCN(TcnConfig(image_size=size)), {})


def bench_tcn(tcn_dir: Path, quick: bool, n_frames: int | None = None) -> list[BenchRow]:

    model = load_tcn(tcn_dir)
    size = model.cfg.image_size
    n = n_frames or (128 if quick else 512)
    frames = np.random.default_rng(0).integers(0, 255, (max(n, 120), size, size, 3), dtype=np.uint8)
    embed_frames(model, frames[:64])
    t0 = time.perf_counter()
    embed_frames(model, frames, batch=64)
    batch_fps = len(frames) / (time.perf_counter() - t0)
    n1 = min(n, 32 if quick else 128)
    t0 = time.perf_counter()
    for f in frames[:n1]:
        embed_frames(model, f[None])
    single_fps = n1 / (time.perf_counter() - t0)
    takes = [Take(frames[:60], frames[60:120], 15.0, f"p{i}", "scrub", i) for i in range(2)]
    steps = max(2, n // 8) if n_frames else (20 if quick else 100)
    t0 = time.perf_counter()
    train_tcn(takes, model.cfg.__class__(image_size=size, steps=steps, batch_size=32), progress=False)
    per100 = (time.perf_counter() - t0) * 100 / steps
    return [
        BenchRow(SUITE, f"TCN embedding, batch 64 at {size}x{size}", batch_fps, "frames/s", "one frame per call",
                 single_fps, ">= 500 frames/s", batch_fps >= 500),
        BenchRow(SUITE, "TCN training (32 triplets/step)", per100, "s / 100 steps", note=f"measured over {steps} steps"),
    ]  # fmt: skip


def _algorithm(N: int) -> AlgorithmConfig:
    """``policies/pilqr.toml``'s algorithm with ``N`` rollouts (the prior memory at least one batch)."""
    return AlgorithmConfig(
        samples=N, gmm_max_samples=max(AlgorithmConfig.gmm_max_samples, N), init_variance=0.01
    )


def recipe(N: int, T: int) -> PilqrConfig:
    """The shipped ``policies/pilqr.toml`` (its image size, cost, algorithm) with ``N`` rollouts of ``T`` steps."""
    alg = {"samples": N, "gmm_max_samples": max(AlgorithmConfig.gmm_max_samples, N)}
    return load_recipe(PilqrConfig, None, {"horizon": T, "algorithm": alg}, default=DEFAULT_CONFIG)


def _update(
    cfg: PilqrConfig, pol: LinearGaussianController, samples: Samples, reference: bool = False
) -> tuple[float, dict[str, float], LinearGaussianController]:
    """(s, its split, the new controller) of one PILQR update on ``samples``; ``reference``: with the
    step-by-step loops of :mod:`mimic.bench.pilqr_reference`."""
    v = np.tile(np.eye(LAYOUT.embed_dim)[0], (cfg.horizon, 1))
    pilqr = Pilqr(cfg.algorithm, make_cost(cfg, v), pol)
    with reference_update() if reference else contextlib.nullcontext():
        t0 = time.perf_counter()
        sec = pilqr.iteration(samples).seconds
        return time.perf_counter() - t0, sec, pilqr.controller


def bench_update(cfg: PilqrConfig, pol: LinearGaussianController, samples: Samples) -> list[BenchRow]:
    """The update alone on the same samples: batched (this code) vs the step-by-step loops, best of 3,
    and how far their controllers differ."""
    new = [_update(cfg, pol, samples) for _ in range(3)]
    ref = [_update(cfg, pol, samples, reference=True) for _ in range(3)]
    a, b = new[0][2], ref[0][2]
    diff = max(float(np.max(np.abs(x - y)) / max(float(np.max(np.abs(y))), 1e-300))
               for x, y in ((a.K, b.K), (a.k, b.k), (a.Sigma, b.Sigma)))  # fmt: skip
    return [
        BenchRow(SUITE, "PILQR update (dynamics fit, LQR-FLM, PI², projection)", min(r[0] for r in new), "s",
                 "step-by-step loops (mimic.bench.pilqr_reference)", min(r[0] for r in ref), note="best of 3"),
        BenchRow(SUITE, "PILQR update, batched vs step-by-step: controller K, k, Σ", diff, "max rel. diff",
                 target="<= 1e-9", met=diff <= 1e-9),
    ]  # fmt: skip


def _per_frame_iteration(tcn_dir: Path, cfg: PilqrConfig, pol: LinearGaussianController, noise: np.ndarray):
    """The baseline: the per-frame rollouts (:mod:`mimic.bench.mop_reference`) + one update."""
    sim = reference_sim(MopSim(tcn_dir, cfg.control_hz, cfg.image_size))
    t0 = time.perf_counter()
    X, U = per_frame_rollouts(sim, pol, noise)
    rollout_s = time.perf_counter() - t0
    sim.close()
    update_s, sec, _ = _update(cfg, pol, Samples(X, U, noise), reference=True)
    parts = {"physics": sim.timing["physics"], "rendering + TCN": sim.timing["render"], "dynamics fit": sec["dynamics"],
             "LQR-FLM": sec["lqr_flm"], "PI²": sec["pi2"]}  # fmt: skip
    return rollout_s + update_s, parts, X


def _lockstep_iteration(tcn_dir: Path, cfg: PilqrConfig, pol: LinearGaussianController, workers: int):
    """(iteration s, its split, start-up s, samples) with :class:`LockstepSampler` (second batch timed)."""
    factory = MopEnvFactory(str(tcn_dir), cfg.horizon, cfg.control_hz, cfg.image_size)
    t0 = time.perf_counter()
    sampler = LockstepSampler(factory, cfg.algorithm.samples, workers, seed=0)
    try:
        first = sampler.sample(pol)  # workers ready, renderers made
        startup = time.perf_counter() - t0
        sampler.local.seconds = dict.fromkeys(sampler.local.seconds, 0.0)
        t0 = time.perf_counter()
        samples = sampler.sample(pol)
        rollout_s = time.perf_counter() - t0
    finally:
        sampler.shutdown()
    update_s, _, _ = _update(cfg, pol, samples)
    parts = {**sampler.local.seconds, "update": update_s}
    return rollout_s + update_s, parts, startup, first


def bench_iteration(
    tcn_dir: Path, quick: bool, sizes: tuple[int, int] | None = None, workers: int = 2
) -> list[BenchRow]:
    """One PILQR iteration on the mop (``sizes`` = (rollouts, steps)): the per-frame path, then lockstep
    in 1 and ``workers`` processes, each timed in this run; the TCN must be at the recipe's image size."""
    N, T = sizes or ((4, 10) if quick else (10, 40))
    cfg = recipe(N, T)
    pol = LinearGaussianController.constant(T, LAYOUT.dim, HOME_Q_RAD, cfg.algorithm.init_variance)
    noise = NoiseStreams(0, 1, LAYOUT.n_joints).batch(N, T)[0]  # what the 1-process sampler draws first
    base, base_parts, X_ref = _per_frame_iteration(tcn_dir, cfg, pol, noise)
    one, one_parts, _, first = _lockstep_iteration(tcn_dir, cfg, pol, 1)
    many, _, startup, _ = _lockstep_iteration(tcn_dir, cfg, pol, workers)
    v = np.tile(np.eye(LAYOUT.embed_dim)[0], (T, 1))
    cost = make_cost(cfg, v)
    c_ref, c_fast = cost(X_ref, first.U).l.sum(1), cost(first.X, first.U).l.sum(1)
    rel = float(np.max(np.abs(c_fast - c_ref) / np.abs(c_ref)))
    load = "load average {:.1f} / {:.1f} / {:.1f}".format(*os.getloadavg())
    name = f"PILQR iteration ({N} rollouts x {T} steps, {cfg.image_size} px)"
    rows = [
        BenchRow(SUITE, f"{name}, per-frame path", base, "s", note=f"rollouts + update, the baseline; {load}")
    ]
    rows += [
        BenchRow(SUITE, f"per-frame iteration: {k}", s, "s", "whole iteration", base)
        for k, s in base_parts.items()
    ]
    rows += [
        BenchRow(SUITE, f"{name}, lockstep, 1 process", one, "s", "per-frame path", base, "<= 1 s", one <= 1.0, load),
        BenchRow(SUITE, f"{name}, lockstep, {workers} processes", many, "s", "per-frame path", base, "<= 1 s on 2 cores",
                 many <= 1.0, f"{load}; other processes on the 2 cores slow the parallel one most"),
        BenchRow(SUITE, f"lockstep start-up + first batch, {workers} processes", startup, "s"),
        BenchRow(SUITE, "lockstep vs per-frame, same noise: total cost", rel, "max rel. diff", target="<= 1e-5",
                 met=rel <= 1e-5, note="the batched TCN rounds in float32 differently; the initial controller has no feedback"),
    ]  # fmt: skip
    names = {"physics": "physics", "render": "rendering", "tcn": "TCN", "update": "PILQR update"}
    rows += [
        BenchRow(SUITE, f"lockstep iteration: {names[k]}", s, "s", "whole iteration", one)
        for k, s in one_parts.items()
    ]
    return rows + bench_update(cfg, pol, first)


def bench_workers(tcn_dir: Path, quick: bool) -> list[BenchRow]:
    """Control steps/s with a 1-worker ``Collector`` and a 2-process ``MultiSyncCollector``."""

    N, T = (2, 10) if quick else (4, 40)
    factory = MopEnvFactory(str(tcn_dir), T, 10.0, 64)
    pol = LinearGaussianController.constant(T, LAYOUT.dim, HOME_Q_RAD, 0.01)
    rates, startup = {}, {}
    for workers in (1, 2):
        t0 = time.perf_counter()
        collector, module = make_collector(factory, pol, N, workers=workers, seed=0)
        collect_samples(collector, module, pol)  # warm-up batch (starts the workers)
        startup[workers] = time.perf_counter() - t0
        t0 = time.perf_counter()
        collect_samples(collector, module, pol)
        rates[workers] = N * T / (time.perf_counter() - t0)
        collector.shutdown()
    ratio = rates[2] / rates[1]
    return [
        BenchRow(SUITE, "rollout throughput, 2 torchrl workers", rates[2], "steps/s", "1 worker", rates[1],
                 ">= 1.5x on 2 free cores", ratio >= 1.5, f"ratio {ratio:.2f}; shared cores lower it"),
        BenchRow(SUITE, "collector start-up + first batch, 2 workers", startup[2], "s", "1 worker", startup[1]),
    ]  # fmt: skip


def _pilqr_run(
    tcn_dir: Path, N: int, T: int, iterations: int, workers: int, backend: str
) -> tuple[float, float]:
    """(start-up s, run s) of ``iterations`` PILQR updates with ``N`` rollouts each on the mop."""

    alg = _algorithm(N)
    cfg = PilqrConfig(horizon=T, algorithm=alg, workers=workers, backend=backend)
    pol = LinearGaussianController.constant(T, LAYOUT.dim, HOME_Q_RAD, alg.init_variance)
    pilqr = Pilqr(alg, make_cost(cfg, np.tile(np.eye(LAYOUT.embed_dim)[0], (T, 1))), pol)
    t0 = time.perf_counter()
    collector, module = make_collector(MopEnvFactory(str(tcn_dir), T, 10.0, 64), pol, N, workers, 0, backend)
    try:
        samples = collect_samples(collector, module, pilqr.controller)
        startup = time.perf_counter() - t0
        t0 = time.perf_counter()
        for _ in range(iterations):
            pilqr.iteration(samples)
            samples = collect_samples(collector, module, pilqr.controller)
        return startup, time.perf_counter() - t0
    finally:
        collector.shutdown()


def bench_ray(tcn_dir: Path, quick: bool) -> list[BenchRow]:
    """A short PILQR run with 4 Ray workers against the same run with 1 in-process worker."""
    N, T, its = (4, 10, 1) if quick else (8, 40, 2)
    start1, run1 = _pilqr_run(tcn_dir, N, T, its, 1, "process")
    start4, run4 = _pilqr_run(tcn_dir, N, T, its, 4, "ray")
    ratio = run1 / run4
    return [
        BenchRow(SUITE, f"PILQR run, 4 Ray workers ({its} it. x {N} rollouts x {T} steps)", run4, "s",
                 "1 worker, in-process", run1, note=f"speed-up {ratio:.2f}x; needs 4 free cores for ~4x"),
        BenchRow(SUITE, "Ray start-up + first batch, 4 workers", start4, "s", "1 worker, in-process", start1),
    ]  # fmt: skip


def run(quick: bool) -> list[BenchRow]:
    setup_rendering()
    import torch

    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory(prefix="mimic-bench-mop-") as tmp:
        tcn_dir = _tcn(Path(tmp), 64)
        iteration_tcn = _tcn(Path(tmp) / "recipe", recipe(2, 2).image_size)
        rows = (
            bench_tcn(tcn_dir, quick) + bench_iteration(iteration_tcn, quick) + bench_workers(tcn_dir, quick)
        )
        return rows + bench_ray(tcn_dir, quick)
