"""torchrl plumbing: the controller as a TensorDict module, ``EnvBase`` envs, and sample collection.

Every env emits, besides ``observation`` (the PILQR state x_t, float64) and ``t`` (the step index),
the standard-normal exploration noise ``noise`` ξ_t (dU) for the *next* action, drawn from the env's
own seeded generator (worker i's env is seeded ``seed + i``, so that each worker explores
differently and reproducibly), and ``env_seed``, ``episode`` and ``failed``. The controller module
computes ``action = K_t x_t + k_t + L_t ξ_t`` from those keys; the collected tensordict therefore
holds every sample's stored noise, which PI² needs.

A simulator error inside a rollout (:class:`~mimic.errors.SimulationError`, a numerical or MuJoCo
error) ends that rollout with ``failed = True``; the worker goes on with its next rollout, and
:func:`batch_to_samples` drops the rollout and reports it by env seed, rollout and step. A worker
process that dies stops the run with an error that names the worker and its env seed.

:func:`make_collector` builds a torchrl ``Collector`` (1 worker, in-process), a
``MultiSyncCollector`` (``backend="process"``: worker processes) or a ``RayCollector``
(``backend="ray"``: one Ray actor per worker, on a local Ray instance it starts or on a cluster at
``ray_address``); :func:`collect_samples` turns one batch into
:class:`~mimic.policies.pilqr.algorithm.Samples` (N, T, ·). More workers change only the wall time.
"""

from __future__ import annotations

import dataclasses
import socket
import sys
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol, Self

import numpy as np

from mimic.robots.render_env import setup_rendering

setup_rendering()  # torchrl.envs imports mujoco, which fixes its GL backend on import

import torch  # noqa: E402
from tensordict import TensorDict, TensorDictBase  # noqa: E402
from tensordict.nn import TensorDictModule  # noqa: E402
from torch import nn  # noqa: E402
from torchrl.data import Composite, Unbounded  # noqa: E402
from torchrl.envs import EnvBase  # noqa: E402

from mimic.errors import ConfigError, MimicError, SimulationError  # noqa: E402
from mimic.policies.pilqr.algorithm import Samples  # noqa: E402
from mimic.policies.pilqr.config import TORCHRL_BACKENDS  # noqa: E402
from mimic.policies.pilqr.linear import LinearSystem  # noqa: E402
from mimic.policies.pilqr.lqr import LinearGaussianController  # noqa: E402

DTYPE = torch.float64
# errors of a simulator step that end one rollout (not the run); anything else propagates
ROLLOUT_ERRORS: tuple[type[BaseException], ...] = (MimicError, ArithmeticError, ValueError, RuntimeError)


class LinearGaussianModule(nn.Module):
    """``u = K_t x + k_t + L_t ξ`` with buffers K (T,dU,dX), k (T,dU), L (T,dU,dU) (``Sigma_t = L_t L_tᵀ``)."""

    K: torch.Tensor  # buffers (register_buffer)
    k: torch.Tensor
    L: torch.Tensor

    def __init__(self, pol: LinearGaussianController) -> None:
        super().__init__()
        self.register_buffer("K", torch.zeros(pol.T, pol.dU, pol.dX, dtype=DTYPE))
        self.register_buffer("k", torch.zeros(pol.T, pol.dU, dtype=DTYPE))
        self.register_buffer("L", torch.zeros(pol.T, pol.dU, pol.dU, dtype=DTYPE))
        self.set(pol)

    def set(self, pol: LinearGaussianController) -> None:
        """Copy a controller's parameters into the buffers (in place, so shared copies follow)."""
        self.K.copy_(torch.from_numpy(pol.K))
        self.k.copy_(torch.from_numpy(pol.k))
        self.L.copy_(torch.from_numpy(pol.chol()))

    def forward(self, x: torch.Tensor, t: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        i = t.reshape(t.shape[:-1]).long().clamp(0, self.K.shape[0] - 1)
        u = (
            (self.K[i] @ x.unsqueeze(-1)).squeeze(-1)
            + self.k[i]
            + (self.L[i] @ noise.unsqueeze(-1)).squeeze(-1)
        )
        return u


def controller_module(pol: LinearGaussianController) -> TensorDictModule:
    """The controller as a TensorDict module: (observation, t, noise) → action."""
    return TensorDictModule(
        LinearGaussianModule(pol), in_keys=["observation", "t", "noise"], out_keys=["action"]
    )


class StepEnv(EnvBase):
    """A finite-horizon env over a ``simulate`` object with ``reset(rng) -> x`` and ``step(u, rng) -> x``.

    Episodes last exactly ``horizon`` steps (``done`` at the last one) unless the simulator raises one
    of :data:`ROLLOUT_ERRORS`, which ends the episode with ``failed``. ``reward`` is ``−cost(x_t, u_t)``
    when a per-step ``cost(x, u, t)`` is given, else 0 (PILQR recomputes costs from the states).
    """

    def __init__(
        self, sim: Any, dX: int, dU: int, horizon: int, cost: Callable | None = None, seed: int = 0
    ) -> None:
        super().__init__(device="cpu", batch_size=torch.Size([]))
        self.sim, self.dX, self.dU, self.horizon, self.cost = sim, dX, dU, horizon, cost
        self.observation_spec = Composite(
            observation=Unbounded(shape=(dX,), dtype=DTYPE),
            t=Unbounded(shape=(1,), dtype=torch.int64),
            noise=Unbounded(shape=(dU,), dtype=DTYPE),
            env_seed=Unbounded(shape=(1,), dtype=torch.int64),
            episode=Unbounded(shape=(1,), dtype=torch.int64),
            failed=Unbounded(shape=(1,), dtype=torch.bool),
        )
        self.action_spec = Unbounded(shape=(dU,), dtype=DTYPE)
        self.reward_spec = Unbounded(shape=(1,), dtype=DTYPE)
        self._seed, self._rng = seed, np.random.default_rng(seed)
        self._x: np.ndarray
        self._t, self._x, self._episode = 0, np.zeros(dX), -1

    def _obs(self, failed: bool = False) -> dict[str, torch.Tensor]:
        return {
            "observation": torch.from_numpy(np.asarray(self._x, float).copy()),
            "t": torch.tensor([self._t]),
            "noise": torch.from_numpy(self._rng.standard_normal(self.dU)),
            "env_seed": torch.tensor([self._seed]),
            "episode": torch.tensor([self._episode]),
            "failed": torch.tensor([failed]),
        }

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs: Any) -> TensorDictBase:
        self._t, self._episode = 0, self._episode + 1
        self._x = np.asarray(self.sim.reset(self._rng), float)
        done = torch.zeros(1, dtype=torch.bool)
        return TensorDict({**self._obs(), "done": done, "terminated": done.clone()}, batch_size=[])

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        u = tensordict["action"].detach().cpu().numpy().astype(float)
        r = -float(self.cost(self._x, u, self._t)) if self.cost is not None else 0.0
        failed = False
        try:
            x = np.asarray(self.sim.step(u, self._rng), float)
            if not np.all(np.isfinite(x)):
                raise SimulationError(f"env state became non-finite at step {self._t}")
            self._x = x
        except ROLLOUT_ERRORS as e:
            failed = True
            print(
                f"rollout failed: env seed {self._seed}, rollout {self._episode}, step {self._t}: {e}",
                file=sys.stderr,
            )
        self._t += 1
        done = torch.tensor([failed or self._t >= self.horizon])
        out = {
            **self._obs(failed),
            "reward": torch.tensor([r], dtype=DTYPE),
            "done": done,
            "terminated": done.clone(),
        }
        return TensorDict(out, batch_size=[])

    def _set_seed(self, seed: int | None) -> None:
        self._seed = int(seed or 0)
        self._rng = np.random.default_rng(seed)

    def close(self, *args: Any, **kwargs: Any) -> None:
        if hasattr(self.sim, "close"):
            self.sim.close()
        super().close(*args, **kwargs)


class EnvFactory(Protocol):
    """A picklable env constructor with a ``seed`` (one per collector worker)."""

    @property
    def seed(self) -> int: ...  # read-only: a factory may be a frozen dataclass

    def __call__(self) -> EnvBase: ...

    def with_seed(self, seed: int) -> Self: ...


class _LinearSim:
    def __init__(
        self, system: LinearSystem, fail_at: tuple[int, int] | None = None, crash: bool = False
    ) -> None:
        self.system, self._x, self.fail_at, self.crash = system, system.x0, fail_at, crash
        self._episode, self._t = -1, 0

    def reset(self, rng: np.random.Generator) -> np.ndarray:
        self._x, self._episode, self._t = self.system.reset(rng), self._episode + 1, 0
        return self._x

    def step(self, u: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        if self.fail_at is not None and self._episode >= self.fail_at[0] and self._t == self.fail_at[1]:
            self.fail_at = None  # once
            if self.crash:
                import os

                os._exit(3)  # a worker process dying (as a segfault in a simulator would)
            raise SimulationError(f"injected failure at rollout {self._episode}, step {self._t}")
        self._x, self._t = self.system.step(self._x, u, rng), self._t + 1
        return self._x


@dataclass(frozen=True)
class LinearEnvFactory:
    """A picklable constructor of the linear test env (for multi-process collectors).

    ``fail_at = (seed, rollout, step)`` injects one simulator error into the env of that seed, at
    that step of its first rollout numbered ``rollout`` or later (``crash``: the worker process
    exits instead), to test how the collectors handle failures.
    """

    system: LinearSystem
    horizon: int
    seed: int = 0
    fail_at: tuple[int, int, int] | None = None
    crash: bool = False

    def with_seed(self, seed: int) -> LinearEnvFactory:
        return dataclasses.replace(self, seed=seed)

    def __call__(self) -> StepEnv:
        fail = self.fail_at[1:] if self.fail_at is not None and self.fail_at[0] == self.seed else None
        sim = _LinearSim(self.system, fail, self.crash)
        return StepEnv(sim, self.system.dX, self.system.dU, self.horizon, seed=self.seed)


def _require_spawn() -> None:
    """Worker processes must be spawned: forked after MuJoCo/OSMesa and torch's thread pools exist,
    they hang (seen under ``mimic bench``, where an earlier import had fixed the method to fork).
    torchrl takes the global start method, so this sets it (only when it is not spawn already)."""
    import torch.multiprocessing as mp

    if mp.get_start_method(allow_none=True) != "spawn":
        mp.set_start_method("spawn", force=True)


def _check_ray_address(address: str) -> None:
    """A cluster address must be ``host:port`` with something listening there (ray.init would retry forever)."""
    if address == "local":
        return
    host, sep, port = address.rpartition(":")
    if not sep or not host or not port.isdigit():
        raise ConfigError(f"ray_address must be 'local' or 'host:port', got {address!r}")
    try:
        socket.create_connection((host, int(port)), timeout=5.0).close()
    except OSError as e:
        raise SimulationError(
            f"backend 'ray': no Ray cluster answers at ray_address {address!r} ({e}); 'local' starts one here"
        ) from e


def _ray_init_config(workers: int, address: str) -> dict[str, Any]:
    local = address == "local"
    return {"address": None if local else address, "num_cpus": workers if local else None,
            "include_dashboard": False, "ignore_reinit_error": True, "log_to_driver": True}  # fmt: skip


def make_collector(
    env_factory: EnvFactory,
    pol: LinearGaussianController,
    n_samples: int,
    workers: int = 1,
    seed: int = 0,
    backend: str = "process",
    ray_address: str = "local",
) -> tuple[Rollouts, TensorDictModule]:
    """A collector yielding ``n_samples`` whole rollouts per batch; returns (collector, policy module).

    Worker i's env is ``env_factory.with_seed(seed + i)``. ``backend``: ``"process"`` (1 worker: in
    this process; more: spawned processes) or ``"ray"`` (Ray actors; ``ray_address = "local"`` starts
    a local Ray instance with ``workers`` CPUs, else the address of a running cluster). Raises
    :class:`ConfigError` for a bad backend or worker count, :class:`SimulationError` when Ray cannot start.
    """
    from torchrl.collectors import Collector, MultiSyncCollector

    if backend not in TORCHRL_BACKENDS:
        raise ConfigError(f"backend must be one of {TORCHRL_BACKENDS}, got {backend!r}")
    if workers < 1 or n_samples % workers:
        raise ConfigError(f"samples ({n_samples}) must be a positive multiple of workers ({workers})")
    policy = controller_module(pol)
    envs = [env_factory.with_seed(seed + i) for i in range(workers)]
    kw: dict[str, Any] = {
        "frames_per_batch": n_samples * pol.T,
        "total_frames": -1,
        "reset_at_each_iter": True,
    }
    if backend == "ray":  # RayCollector reads total_frames = -1 as "none": ask for an unbounded count
        kw = {**kw, "total_frames": 2**62, "collector_kwargs": {"auto_register_policy_transforms": False}}
        return _ray_collector(envs, policy, kw, ray_address), policy
    if workers == 1:
        collector = Collector(envs[0], policy, auto_register_policy_transforms=False, **kw)
    else:
        _require_spawn()
        collector = MultiSyncCollector(envs, policy, cat_results="stack", **kw)
    # a dead worker: torchrl raises RuntimeError("At least one process failed: worker i ..."), or a
    # ValueError from closing the other workers while they still run (torchrl 0.14)
    return Rollouts(collector, [e.seed for e in envs], (RuntimeError, ValueError)), policy


@dataclass
class Rollouts:
    """A torchrl collector with what is needed to report its workers: their env seeds and death errors."""

    collector: Any
    worker_seeds: list[int]
    worker_errors: tuple[type[BaseException], ...]

    def next(self) -> TensorDictBase:
        try:
            return self.collector.next()
        except (
            self.worker_errors
        ) as e:  # torchrl: "At least one process failed: worker i (...)"; Ray: RayActorError
            names = ", ".join(f"worker {i}: env seed {s}" for i, s in enumerate(self.worker_seeds))
            raise SimulationError(f"a rollout worker died ({names}): {e}") from e

    def update_policy_weights_(self, weights: TensorDictBase) -> None:
        self.collector.update_policy_weights_(weights)

    def shutdown(self) -> None:
        self.collector.shutdown()


def _ray_collector(
    envs: list[EnvFactory], policy: TensorDictModule, kw: dict[str, Any], address: str
) -> Rollouts:
    """A synchronous ``RayCollector`` with one single-env collector actor per worker."""
    _check_ray_address(address)
    try:
        import ray  # only this backend needs it
        from torchrl.collectors import Collector
        from torchrl.collectors.distributed import RayCollector
    except ImportError as e:
        raise SimulationError(f"backend 'ray' needs the ray package, which is not importable: {e}") from e
    try:
        collector = RayCollector(
            envs, policy, collector_class=Collector, sync=True, ray_init_config=_ray_init_config(len(envs), address),
            remote_configs={"num_cpus": 1, "memory": 1024**3}, **kw,
        )  # fmt: skip
    except (ConnectionError, RuntimeError, ValueError, TimeoutError) as e:
        raise SimulationError(
            f"backend 'ray': Ray could not start or be reached at ray_address {address!r}: {e}"
        ) from e
    return Rollouts(collector, [e.seed for e in envs], (RuntimeError, ray.exceptions.RayError))


def batch_to_samples(batch: TensorDictBase, T: int) -> Samples:
    """Regroup a collected batch (any worker layout) into whole rollouts sorted by step.

    Rollouts marked ``failed`` are dropped and listed in ``Samples.failures``; so is a rollout cut
    short by the end of the batch after a failure in its worker.
    """
    flat = batch.reshape(-1)
    key = (flat["env_seed"].reshape(-1).long() << 32) + flat["episode"].reshape(-1).long()
    X, U, N, failures = [], [], [], []
    for k in torch.unique(key):
        rows = flat[key == k]
        rows = rows[torch.argsort(rows["t"].reshape(-1))]
        seed, episode = int(rows["env_seed"][0]), int(rows["episode"][0])
        failed = rows["next", "failed"].reshape(-1)
        if bool(failed.any()):
            step = int(rows["t"].reshape(-1)[failed][0])
            failures.append(f"env seed {seed}, rollout {episode}, step {step}")
            continue
        if len(rows) != T or not torch.equal(rows["t"].reshape(-1), torch.arange(T)):
            failures.append(f"env seed {seed}, rollout {episode}: cut at {len(rows)} of {T} steps")
            continue
        X.append(rows["observation"].numpy())
        U.append(rows["action"].numpy())
        N.append(rows["noise"].numpy())
    if len(X) < 2:
        raise SimulationError(
            f"only {len(X)} whole rollouts in the batch (need 2); failed: {'; '.join(failures)}"
        )
    return Samples(np.stack(X), np.stack(U), np.stack(N), tuple(failures))


def collect_samples(collector: Rollouts, policy: TensorDictModule, pol: LinearGaussianController) -> Samples:
    """Push ``pol`` to every worker, collect one batch, return it as :class:`Samples`.

    A worker that dies raises :class:`SimulationError` naming it and its env seed (the run stops).
    """
    policy.module.set(pol)
    collector.update_policy_weights_(TensorDict.from_module(policy))
    return batch_to_samples(collector.next(), pol.T)


@dataclass
class TorchrlSampler:
    """``sample(pol) -> Samples`` over a torchrl collector (:func:`make_collector`, :func:`collect_samples`)."""

    collector: Rollouts
    module: TensorDictModule

    def sample(self, pol: LinearGaussianController) -> Samples:
        return collect_samples(self.collector, self.module, pol)

    def shutdown(self) -> None:
        self.collector.shutdown()
