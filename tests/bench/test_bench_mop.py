"""The mop bench suite: rows are measured numbers, the iteration split adds up, workers compare 1 vs 2."""

from __future__ import annotations

import math

import pytest
import torch


@pytest.fixture(scope="module")
def tcn_dir(tmp_path_factory):
    from mimic.bench.mop import _tcn

    return _tcn(tmp_path_factory.mktemp("bench"), 64)


@pytest.fixture(scope="module")
def recipe_tcn_dir(tmp_path_factory):
    from mimic.bench.mop import _tcn, recipe

    return _tcn(tmp_path_factory.mktemp("bench-recipe"), recipe(2, 2).image_size)


def test_tcn_rows(tcn_dir):
    from mimic.bench.mop import bench_tcn

    torch.set_num_threads(1)
    rows = bench_tcn(tcn_dir, quick=True, n_frames=16)
    assert all(r.suite == "mop" and math.isfinite(r.value) and r.value > 0 for r in rows)
    embed = next(r for r in rows if r.name.startswith("TCN embedding"))
    assert embed.baseline and embed.ratio > 1.0  # batching beats one frame per call


@pytest.mark.parametrize("workers", [1, pytest.param(2, marks=pytest.mark.slow)])  # 2: spawns a process
def test_iteration_rows_split_the_per_frame_and_lockstep_iterations(recipe_tcn_dir, workers):
    from mimic.bench.mop import bench_iteration

    torch.set_num_threads(1)
    rows = bench_iteration(recipe_tcn_dir, quick=True, sizes=(2, 4), workers=workers)
    by_name = {r.name: r for r in rows}
    base = next(r for r in rows if r.name.endswith("per-frame path")).value
    parts = [r.value for r in rows if r.name.startswith("per-frame iteration: ")]
    assert len(parts) == 5 and sum(parts) <= base * 1.001
    lock = [r for r in rows if ", lockstep, " in r.name]
    assert len(lock) == 2 and all(r.baseline == base and r.value > 0 and r.met is not None for r in lock)
    one = next(r for r in lock if r.name.endswith("1 process")).value
    lock_parts = [r.value for r in rows if r.name.startswith("lockstep iteration: ")]
    assert len(lock_parts) == 4 and sum(lock_parts) <= one * 1.001
    same = by_name["lockstep vs per-frame, same noise: total cost"]
    assert same.met and same.value <= 1e-5  # the fast path's costs are the per-frame path's
    update = by_name["PILQR update (dynamics fit, LQR-FLM, PI², projection)"]
    assert update.value > 0 and update.baseline > 0  # batched vs the step-by-step loops, same samples
    assert by_name["PILQR update, batched vs step-by-step: controller K, k, Σ"].met


@pytest.mark.slow  # spawns 2 worker processes (~1 min start-up on shared cores)
def test_worker_rows_compare_one_and_two_processes(tcn_dir):
    from mimic.bench.mop import bench_workers

    throughput, startup = bench_workers(tcn_dir, quick=True)
    assert throughput.baseline > 0 and throughput.value > 0 and throughput.ratio is not None
    assert startup.value > 0


@pytest.mark.slow  # starts a local Ray instance with 4 actors (~1-2 min on shared cores)
def test_ray_rows_compare_four_ray_workers_with_one_in_process(tcn_dir):
    from mimic.bench.mop import bench_ray

    run, startup = bench_ray(tcn_dir, quick=True)
    assert run.value > 0 and run.baseline > 0 and run.ratio is not None and "4 Ray workers" in run.name
    assert startup.value > 0 and startup.baseline > 0
