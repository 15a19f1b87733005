"""`mimic bench --suite goal`: online goal-posterior update and goal-ioc training cost.

* Online ``GoalPredictor.update`` for 10 goals, p50 / p99 over pointing-length trajectories,
  with the horizon marginalised over the lengths of a training-length prior (the default: 16 nodes
  over the training lengths, continued to the pointing protocol's 8-s limit) and
  with one nominal length, against recomputing the posterior from the whole prefix at t = 100
  (vectorised, O(t)); the update is exact against that recomputation (tests).
* One goal-likelihood gradient over 1,080 trajectories (5 prefixes each): the analytic
  Theorem 3.3.2 gradient (one aggregated second-moment pass) against torch autograd.
* Training time of both objectives (the default ``GoalIOCConfig`` iterations) on 1,080 trajectories.

Trajectories are sampled from a soft LQR policy (speed does not depend on where data come from).
"""

from __future__ import annotations

import os
import time

import numpy as np

from mimic.bench import BenchRow
from mimic.policies.goal_ioc import autodiff, batched, lqr, objective, params
from mimic.policies.goal_ioc.config import GoalIOCConfig
from mimic.policies.goal_ioc.horizon import HorizonPrior
from mimic.policies.goal_ioc.model import GoalIOCModel
from mimic.policies.goal_ioc.predictor import GoalPredictor
from mimic.policies.goal_ioc.train_loop import fit

SUITE = "goal"
DT = 1 / 30


def _data(n: int, rng: np.random.Generator):

    limit = round(8.0 / DT)  # datasets/pointing.toml's max_s: the tail of the prior reaches it
    prior = HorizonPrior.from_lengths(rng.integers(90, 131, 40), 16, max_length=limit)
    model = GoalIOCModel(params.initial_params(DT), DT, beta=4.0, objective="trajectory", horizon=prior)
    pol = model.policy(140)
    goals = rng.uniform([0.6, -1.0, 0.0], [0.9, 0.0, 0.5], (10, 3))
    s0 = np.zeros(10)
    s0[:3], s0[lqr.ONE] = [0.64, -0.83, 0.08], 1.0
    states, gi = [], rng.integers(0, 10, n)
    for g in gi:
        states.append(lqr.sample_trajectory(pol, s0, goals[g], int(rng.integers(90, 131)), DT, rng))
    return objective.TrajectorySet(states, [goals] * n, gi), model


def _online_rows(quick: bool) -> list[BenchRow]:

    data, model = _data(4, np.random.default_rng(0))
    pred = GoalPredictor(model, data.goals[0])
    nominal = GoalPredictor(model, data.goals[0], horizon_states=110)

    def updates(p: GoalPredictor) -> np.ndarray:
        times = []
        for rep in range(3 if quick else 20):
            s = data.states[rep % 4]
            p.reset()
            for x in s[:, :3]:
                t0 = time.perf_counter_ns()
                p.update(x)
                times.append(time.perf_counter_ns() - t0)
        return np.array(times) / 1e3

    us, us_nom = updates(pred), updates(nominal)
    prefix = data.states[0][:101, :3]
    rec = []
    for _ in range(20 if quick else 200):
        t0 = time.perf_counter_ns()
        pred.recompute(prefix)
        rec.append(time.perf_counter_ns() - t0)
    rec_us = float(np.median(rec)) / 1e3
    p50, p99 = float(np.percentile(us, 50)), float(np.percentile(us, 99))
    load, H = os.getloadavg()[0], len(model.horizon_prior().lengths)
    return [
        BenchRow(SUITE, f"online update p50 (10 goals, {H} horizons)", p50, "µs", "recompute from prefix at t=100",
                 rec_us, "<= 20 µs", p50 <= 20,
                 f"{len(us)} updates; 1-min load average {load:.1f} on {os.cpu_count()} cores"),
        BenchRow(SUITE, f"online update p99 (10 goals, {H} horizons)", p99, "µs", "recompute from prefix at t=100",
                 rec_us, "<= 50 µs", p99 <= 50),
        BenchRow(SUITE, "online update p50 (10 goals, 1 nominal horizon)", float(np.percentile(us_nom, 50)), "µs",
                 f"{H} horizons", p50, note="the old single-length predictor's work"),
    ]  # fmt: skip


def _training_rows(quick: bool) -> list[BenchRow]:
    import torch

    torch.set_num_threads(1)
    n = 108 if quick else 1080
    data, model = _data(n, np.random.default_rng(1))
    kw: dict[str, object] = {"dt": DT, "beta": 4.0, "l1": 1e-4}
    t0 = time.perf_counter()
    objective.evaluate(model.params, data, "goal", dt=DT, beta=4.0, l1=1e-4)
    t_an = time.perf_counter() - t0
    t0 = time.perf_counter()
    autodiff.value_and_grad(model.params, data, "goal", **kw)
    t_ad = time.perf_counter() - t0
    rng = np.random.default_rng(2)
    ends = objective.draw_prefix_ends(np.array([len(x) for x in data.states]), 5, 0.1, rng)
    t0 = time.perf_counter()
    objective.evaluate(model.params, data, "goal", ends=ends, prior=model.horizon, **kw)  # type: ignore[arg-type]
    t_on = time.perf_counter() - t0
    t0 = time.perf_counter()
    batch = batched.GoalBatch.build(data, ends, model.horizon, 4.0)
    batched.value_and_grad(model.params.theta, batch, DT, 1e-4, model.params.eps, model.params.eps_f)
    t_bat = time.perf_counter() - t0
    cfg = GoalIOCConfig()
    iters = (20, 10) if quick else (100, 50)
    t0 = time.perf_counter()
    r = fit(model.params, data, "trajectory", cfg, DT, iters[0])
    fit(r.params, data, "goal", cfg, DT, iters[1], prior=model.horizon)
    t_train = time.perf_counter() - t0
    return [
        BenchRow(SUITE, f"goal-likelihood gradient, {n} trajectories", t_an, "s", "torch autograd", t_ad,
                 note="analytic Theorem 3.3.2, known-length protocol, 5 prefixes per trajectory"),
        BenchRow(SUITE, f"online goal-likelihood gradient, batched, {n} trajectories", t_bat, "s",
                 "analytic per-trajectory loop", t_on, note="online protocol, 16 length hypotheses, 5 prefixes each"),
        BenchRow(SUITE, f"training {iters[0]}+{iters[1]} iterations, {n} trajectories", t_train, "s",
                 note=f"{cfg.optimizer}, trajectory then goal likelihood (online protocol)"),
    ]  # fmt: skip


def run(quick: bool) -> list[BenchRow]:
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):  # small matrices: BLAS threads only contend
        return _online_rows(quick) + _training_rows(quick)
