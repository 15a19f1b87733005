"""Fast PILQR rollouts on the mop: a batch's rollouts in lockstep, one renderer, one TCN call per step.

The per-frame path (:class:`~mimic.policies.pilqr.mop.MopSim` behind a torchrl collector) renders
and embeds one first-person frame per call. Here the n rollouts of a batch advance together: at
control step t every robot's view is drawn by one renderer into one (n, S, S, 3) array
(:meth:`~mimic.robots.ur10e_mop.UR10eMopAdapter.render_batch`), the TCN embeds them in one call
(:func:`~mimic.policies.tcn.embed.embed_batch`), then each rollout takes
``u_t = K_t x_t + k_t + L_t ξ_t`` (:meth:`LinearGaussianController.act`, as the per-frame path) and
its simulator is stepped. One TCN call over all steps is not possible: ``x_t`` holds the embedding
``w_t`` and ``K_t`` feeds it back into ``u_t``, so step t's frames exist only after step t − 1's
actions.

``workers`` > 1 splits the rollouts over that many processes — this one and ``workers − 1`` spawned
ones, each with its own simulators, renderer and TCN (read from its safetensors checkpoint). They
receive the controller and the noise as arrays over a pipe and send back states and actions.

Noise: drawn as the torchrl path draws it (:class:`~mimic.policies.pilqr.envs.StepEnv` under a
collector that resets at each batch): worker i's generator is seeded ``seed + i`` and, per batch,
makes one draw for the batch's reset, then ``T + 1`` draws per rollout of which the first ``T`` are
``ξ_0 … ξ_{T−1}``. So while no rollout fails, a run with ``backend = "lockstep"`` gets the samples
``backend = "process"`` gets with the same ``workers`` and seed, up to the float32 rounding of the
batched TCN (tests/policies/pilqr/test_lockstep.py). A rollout that a simulator error ends is dropped
and reported (``Samples.failures``) as in the torchrl path; the next batch's draws are then not
the torchrl path's.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import time
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from mimic.errors import SimulationError
from mimic.policies.pilqr.algorithm import Samples
from mimic.policies.pilqr.config import PilqrConfig
from mimic.policies.pilqr.envs import ROLLOUT_ERRORS, TorchrlSampler, make_collector
from mimic.policies.pilqr.lqr import LinearGaussianController
from mimic.policies.pilqr.mop import LAYOUT, MopEnvFactory
from mimic.policies.tcn.embed import embed_batch, load_tcn
from mimic.robots.render_env import setup_rendering
from mimic.robots.ur10e_mop import UR10eMopAdapter
from mimic.robots.ur10e_start import start_q_or_home, start_state


@dataclass
class ShardResult:
    """One shard's rollouts: X (n,T,dX), U (n,T,dU), ``failed_at`` (n,) the step a simulator error
    ended each rollout at (−1: none) with its message, and the seconds per part."""

    X: np.ndarray
    U: np.ndarray
    failed_at: np.ndarray
    errors: list[str]
    seconds: dict[str, float] = field(default_factory=dict)


class LockstepMop:
    """``n`` UR10e + mop simulators of one start, stepped together; one renderer and one TCN.

    The state ``x_t`` of each rollout is :class:`~mimic.policies.pilqr.mop.MopSim`'s
    ``[q, qd, w (TCN embedding of the first-person view), z]`` (layout :data:`LAYOUT`).
    """

    def __init__(self, factory: MopEnvFactory, n: int) -> None:
        import torch

        torch.set_num_threads(1)
        if n < 1:
            raise SimulationError(f"lockstep rollouts: need at least 1 simulator, got {n}")
        self.robots = [UR10eMopAdapter(control_freq_hz=factory.control_hz) for _ in range(n)]
        self._start = start_state(start_q_or_home(factory.start_q))
        self.tcn = load_tcn(factory.tcn_dir, image_size=factory.image_size)
        S = factory.image_size
        self.frames = np.zeros((n, S, S, 3), np.uint8)
        self.seconds = {"physics": 0.0, "render": 0.0, "tcn": 0.0}

    def _states(self, proprio: np.ndarray, alive: list[int]) -> np.ndarray:
        """(len(alive), dX) states of the alive rollouts from their ``[q, qd, z]`` (len(alive), 13) and views."""
        t0 = time.perf_counter()
        frames = self.frames[: len(alive)]
        self.robots[0].render_batch([self.robots[j] for j in alive], "first_person", frames)
        t1 = time.perf_counter()
        w = embed_batch(self.tcn, frames).astype(float)
        self.seconds["render"] += t1 - t0
        self.seconds["tcn"] += time.perf_counter() - t1
        n = 2 * LAYOUT.n_joints
        return np.concatenate([proprio[:, :n], w, proprio[:, n:]], axis=1)

    def run(self, pol: LinearGaussianController, noise: np.ndarray) -> ShardResult:
        """Roll ``pol`` out once per row of ``noise`` (n, T, dU) from the start; see :class:`ShardResult`."""
        n, T, dU = noise.shape
        if n > len(self.robots) or T != pol.T:
            raise SimulationError(
                f"lockstep rollouts: noise {noise.shape} for {len(self.robots)} simulators, T={pol.T}"
            )
        X, U = np.zeros((n, T, LAYOUT.dim)), np.zeros((n, T, dU))
        failed_at, errors = np.full(n, -1), [""] * n
        for robot in self.robots[:n]:
            robot.reset()
            robot.reset_to(self._start)
        alive = list(range(n))
        proprio = np.stack([self.robots[j].proprio() for j in alive])
        for t in range(T):
            X[alive, t] = self._states(proprio, alive)
            for j in alive:
                U[j, t] = pol.act(t, X[j, t], noise[j, t])
            if t < T - 1:
                proprio, alive = self._step(U[:, t], alive, t, failed_at, errors)
            if not alive:
                break
        return ShardResult(X, U, failed_at, errors, dict(self.seconds))

    def _step(
        self, u: np.ndarray, alive: list[int], t: int, failed_at: np.ndarray, errors: list[str]
    ) -> tuple[np.ndarray, list[int]]:
        """Step each alive rollout by its ``u[j]``; a simulator error ends that rollout (recorded).
        Returns the survivors' ``[q, qd, z]`` (n, 13) and indices."""
        t0 = time.perf_counter()
        proprio, still = [], []
        for j in alive:
            try:
                self.robots[j].step_joint_targets(u[j])
                p = self.robots[j].proprio()
                if not np.all(np.isfinite(p)):
                    raise SimulationError(f"env state became non-finite at step {t}")
            except ROLLOUT_ERRORS as e:
                failed_at[j], errors[j] = t, str(e)
                continue
            proprio.append(p)
            still.append(j)
        self.seconds["physics"] += time.perf_counter() - t0
        return np.array(proprio).reshape(len(still), 2 * LAYOUT.n_joints + 1), still

    def close(self) -> None:
        for robot in self.robots:
            robot.close()


def _worker(conn: Any, factory: MopEnvFactory, n: int) -> None:
    """A worker process: build the simulators, then answer ``(K, k, Sigma, noise)`` with a result."""
    setup_rendering()
    sim = LockstepMop(factory, n)
    try:
        while (msg := conn.recv()) is not None:
            K, k, Sigma, noise = msg
            try:
                res = sim.run(LinearGaussianController(K, k, Sigma), noise)
                conn.send(("ok", (res.X, res.U, res.failed_at, res.errors, res.seconds)))
            except Exception as e:  # reported to the parent, which raises a SimulationError with it
                conn.send(("error", f"{type(e).__name__}: {e}"))
    finally:
        sim.close()


class NoiseStreams:
    """The exploration noise of each worker, drawn as the torchrl path draws it (module docstring)."""

    def __init__(self, seed: int, workers: int, dU: int) -> None:
        self.rngs = [np.random.default_rng(seed + i) for i in range(workers)]
        self.dU = dU

    def batch(self, n_per_worker: int, T: int) -> list[np.ndarray]:
        """Per worker, (n_per_worker, T, dU): one batch's ξ."""
        out = []
        for rng in self.rngs:
            rng.standard_normal(self.dU)  # the batch's reset
            draws = rng.standard_normal((n_per_worker, T + 1, self.dU))
            out.append(draws[:, :T])
        return out


class LockstepSampler:
    """``sample(pol) -> Samples``: ``n_samples`` rollouts per call in lockstep over ``workers`` processes.

    Worker 0 is this process; workers 1.. are spawned once (they build their simulators and TCN while
    this one builds its own) and kept until :meth:`shutdown`. Rollouts are ordered by worker, then
    rollout, as :func:`~mimic.policies.pilqr.envs.batch_to_samples` orders the torchrl path's.
    """

    def __init__(self, factory: MopEnvFactory, n_samples: int, workers: int = 1, seed: int = 0) -> None:
        if workers < 1 or n_samples % workers:
            raise SimulationError(f"samples ({n_samples}) must be a positive multiple of workers ({workers})")
        self.n, self.seeds = n_samples // workers, [seed + i for i in range(workers)]
        self.noise = NoiseStreams(seed, workers, LAYOUT.n_joints)
        self.rollouts = [0] * workers  # rollouts so far, per worker (names a failed one)
        ctx = mp.get_context("spawn")  # forked after MuJoCo/OSMesa and torch exist, workers hang
        self.procs, self.conns = [], []
        for _ in range(workers - 1):
            parent, child = ctx.Pipe()
            proc = ctx.Process(target=_worker, args=(child, factory, self.n), daemon=True)
            proc.start()
            self.procs.append(proc)
            self.conns.append(parent)
        self.local = LockstepMop(factory, self.n)

    def sample(self, pol: LinearGaussianController) -> Samples:
        """One batch of rollouts of ``pol``; rollouts a simulator error ended are left out and named."""
        noise = self.noise.batch(self.n, pol.T)
        for conn, xi in zip(self.conns, noise[1:], strict=True):
            conn.send((pol.K, pol.k, pol.Sigma, xi))
        results = [self.local.run(pol, noise[0])]
        for i, conn in enumerate(self.conns, start=1):
            results.append(self._receive(i, conn))
        return self._samples(results, noise)

    def _receive(self, i: int, conn: Any) -> ShardResult:
        try:
            status, payload = conn.recv()
        except (EOFError, OSError) as e:
            raise SimulationError(
                f"a rollout worker died (worker {i}: env seed {self.seeds[i]}): {e!r}"
            ) from e
        if status != "ok":
            raise SimulationError(f"rollout worker {i} (env seed {self.seeds[i]}) failed: {payload}")
        return ShardResult(*payload)

    def _samples(self, results: list[ShardResult], noise: list[np.ndarray]) -> Samples:
        X, U, N, failures = [], [], [], []
        for i, (res, xi) in enumerate(zip(results, noise, strict=True)):
            for j in range(len(xi)):
                if res.failed_at[j] >= 0:
                    failures.append(f"env seed {self.seeds[i]}, rollout {self.rollouts[i] + j}, "
                                    f"step {res.failed_at[j]}: {res.errors[j]}")  # fmt: skip
                    continue
                X.append(res.X[j])
                U.append(res.U[j])
                N.append(xi[j])
            self.rollouts[i] += len(xi)
        if len(X) < 2:
            raise SimulationError(
                f"only {len(X)} whole rollouts in the batch (need 2); failed: {'; '.join(failures)}"
            )
        return Samples(np.stack(X), np.stack(U), np.stack(N), tuple(failures))

    def shutdown(self) -> None:
        for conn in self.conns:
            with contextlib.suppress(OSError):  # a worker that is gone already
                conn.send(None)
        for proc in self.procs:
            proc.join(timeout=10)
            if proc.is_alive():
                proc.terminate()
        self.local.close()


class Sampler(Protocol):
    """Where PILQR's rollouts come from: ``sample(pol)`` gives one batch, ``shutdown()`` frees the workers."""

    def sample(self, pol: LinearGaussianController) -> Samples: ...

    def shutdown(self) -> None: ...


def make_sampler(factory: MopEnvFactory, pol: LinearGaussianController, cfg: PilqrConfig) -> Sampler:
    """The rollout source ``cfg.backend`` names: :class:`LockstepSampler` or a torchrl collector."""
    alg = cfg.algorithm
    if cfg.backend == "lockstep":
        return LockstepSampler(factory, alg.samples, cfg.workers, alg.seed)
    collector, module = make_collector(
        factory, pol, alg.samples, cfg.workers, alg.seed, cfg.backend, cfg.ray_address
    )
    return TorchrlSampler(collector, module)
