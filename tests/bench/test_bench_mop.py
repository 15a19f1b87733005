"""The mop bench suite: rows are measured numbers, the iteration split adds up, workers compare 1 vs 2."""

from __future__ import annotations

import math

import pytest
import torch


@pytest.fixture(scope="module")
def tcn_dir(tmp_path_factory):
    from mimic.bench.mop import _tcn

    return _tcn(tmp_path_factory.mktemp("bench"), 64)


def test_tcn_and_iteration_rows(tcn_dir):
    from mimic.bench.mop import bench_iteration, bench_tcn

    torch.set_num_threads(1)
    rows = bench_tcn(tcn_dir, quick=True, n_frames=16) + bench_iteration(tcn_dir, quick=True, sizes=(3, 4))
    assert all(r.suite == "mop" and math.isfinite(r.value) and r.value > 0 for r in rows)
    by_name = {r.name.split(": ")[-1]: r for r in rows}
    embed = next(r for r in rows if r.name.startswith("TCN embedding"))
    assert embed.baseline and embed.ratio > 1.0  # batching beats one frame per call
    total = next(r for r in rows if r.name.startswith("PILQR iteration (")).value
    parts = [by_name[k].value for k in ("physics", "rendering + TCN", "dynamics fit", "LQR-FLM", "PI²")]
    assert sum(parts) <= total * 1.001 and all(by_name[k].baseline == total for k in ("physics", "LQR-FLM"))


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
