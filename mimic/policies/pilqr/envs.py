"""torchrl plumbing: the controller as a TensorDict module, ``EnvBase`` envs, and sample collection.

Every env emits, besides ``observation`` (the PILQR state x_t, float64) and ``t`` (the step index),
the standard-normal exploration noise ``noise`` ξ_t (dU) for the *next* action, drawn from the env's
own seeded generator (so that each collector worker explores differently and reproducibly). The
controller module computes ``action = K_t x_t + k_t + L_t ξ_t`` from those keys; the collected
tensordict therefore holds every sample's stored noise, which PI² needs.

:func:`make_collector` builds a torchrl ``Collector`` (1 worker, in-process) or a
``MultiSyncCollector`` (several worker processes); :func:`collect_samples` turns one batch into
:class:`~mimic.policies.pilqr.algorithm.Samples` (N, T, ·). More workers change only the wall time.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from mimic.robots.render_env import setup_rendering

setup_rendering()  # torchrl.envs imports mujoco, which fixes its GL backend on import

import torch  # noqa: E402
from tensordict import TensorDict, TensorDictBase  # noqa: E402
from tensordict.nn import TensorDictModule  # noqa: E402
from torch import nn  # noqa: E402
from torchrl.data import Composite, Unbounded  # noqa: E402
from torchrl.envs import EnvBase  # noqa: E402

from mimic.errors import SimulationError  # noqa: E402
from mimic.policies.pilqr.algorithm import Samples  # noqa: E402
from mimic.policies.pilqr.linear import LinearSystem  # noqa: E402
from mimic.policies.pilqr.lqr import LinearGaussianController  # noqa: E402

DTYPE = torch.float64


class LinearGaussianModule(nn.Module):
    """``u = K_t x + k_t + L_t ξ`` with buffers K (T,dU,dX), k (T,dU), L (T,dU,dU) (``Sigma_t = L_t L_tᵀ``)."""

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

    Episodes last exactly ``horizon`` steps (``done`` at the last one). ``reward`` is ``−cost(x_t, u_t)``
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
        )
        self.action_spec = Unbounded(shape=(dU,), dtype=DTYPE)
        self.reward_spec = Unbounded(shape=(1,), dtype=DTYPE)
        self._rng = np.random.default_rng(seed)
        self._t, self._x = 0, np.zeros(dX)

    def _obs(self) -> dict[str, torch.Tensor]:
        return {
            "observation": torch.from_numpy(np.asarray(self._x, float).copy()),
            "t": torch.tensor([self._t]),
            "noise": torch.from_numpy(self._rng.standard_normal(self.dU)),
        }

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs: Any) -> TensorDictBase:
        self._t, self._x = 0, np.asarray(self.sim.reset(self._rng), float)
        done = torch.zeros(1, dtype=torch.bool)
        return TensorDict({**self._obs(), "done": done, "terminated": done.clone()}, batch_size=[])

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        u = tensordict["action"].detach().cpu().numpy().astype(float)
        r = -float(self.cost(self._x, u, self._t)) if self.cost is not None else 0.0
        self._x = np.asarray(self.sim.step(u, self._rng), float)
        if not np.all(np.isfinite(self._x)):
            raise SimulationError(f"env state became non-finite at step {self._t}")
        self._t += 1
        done = torch.tensor([self._t >= self.horizon])
        out = {
            **self._obs(),
            "reward": torch.tensor([r], dtype=DTYPE),
            "done": done,
            "terminated": done.clone(),
        }
        return TensorDict(out, batch_size=[])

    def _set_seed(self, seed: int | None) -> None:
        self._rng = np.random.default_rng(seed)

    def close(self, *args: Any, **kwargs: Any) -> None:
        if hasattr(self.sim, "close"):
            self.sim.close()
        super().close(*args, **kwargs)


class _LinearSim:
    def __init__(self, system: LinearSystem) -> None:
        self.system, self._x = system, system.x0

    def reset(self, rng: np.random.Generator) -> np.ndarray:
        self._x = self.system.reset(rng)
        return self._x

    def step(self, u: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        self._x = self.system.step(self._x, u, rng)
        return self._x


@dataclass(frozen=True)
class LinearEnvFactory:
    """A picklable constructor of the linear test env (for multi-process collectors)."""

    system: LinearSystem
    horizon: int

    def __call__(self) -> StepEnv:
        return StepEnv(_LinearSim(self.system), self.system.dX, self.system.dU, self.horizon)


def _require_spawn() -> None:
    """Worker processes must be spawned: forked after MuJoCo/OSMesa and torch's thread pools exist,
    they hang (seen under ``mimic bench``, where an earlier import had fixed the method to fork).
    torchrl takes the global start method, so this sets it (only when it is not spawn already)."""
    import torch.multiprocessing as mp

    if mp.get_start_method(allow_none=True) != "spawn":
        mp.set_start_method("spawn", force=True)


def make_collector(env_factory: Callable[[], EnvBase], pol: LinearGaussianController, n_samples: int,
                   workers: int = 1, seed: int = 0) -> tuple[Any, TensorDictModule]:  # fmt: skip
    """A collector yielding ``n_samples`` whole rollouts per batch; returns (collector, policy module)."""
    from torchrl.collectors import Collector, MultiSyncCollector

    if n_samples % workers:
        raise SimulationError(f"samples ({n_samples}) must be a multiple of workers ({workers})")
    policy = controller_module(pol)
    T = pol.T
    kw: dict[str, Any] = {"frames_per_batch": n_samples * T, "total_frames": -1, "reset_at_each_iter": True}
    if workers == 1:
        collector = Collector(env_factory, policy, auto_register_policy_transforms=False, **kw)
    else:
        _require_spawn()
        collector = MultiSyncCollector([env_factory] * workers, policy, cat_results="stack", **kw)
    collector.set_seed(seed)
    return collector, policy


def batch_to_samples(batch: TensorDictBase, T: int) -> Samples:
    """Regroup a collected batch (any worker layout) into whole rollouts sorted by step."""
    flat = batch.reshape(-1)
    traj = flat["collector", "traj_ids"].reshape(-1)
    worker = (
        flat["collector", "worker_id"].reshape(-1)
        if ("collector", "worker_id") in flat.keys(True)
        else 0 * traj
    )
    key = (worker.long() << 32) + traj.long()
    X, U, N = [], [], []
    for k in torch.unique(key):
        rows = flat[key == k]
        order = torch.argsort(rows["t"].reshape(-1))
        rows = rows[order]
        if len(rows) != T or not torch.equal(rows["t"].reshape(-1), torch.arange(T)):
            raise SimulationError(f"collector returned a partial rollout of {len(rows)} steps (horizon {T})")
        X.append(rows["observation"].numpy())
        U.append(rows["action"].numpy())
        N.append(rows["noise"].numpy())
    return Samples(np.stack(X), np.stack(U), np.stack(N))


def collect_samples(collector: Any, policy: TensorDictModule, pol: LinearGaussianController) -> Samples:
    """Push ``pol`` to every worker, collect one batch, return it as :class:`Samples`."""
    policy.module.set(pol)
    collector.update_policy_weights_(TensorDict.from_module(policy))
    batch = collector.next()
    return batch_to_samples(batch, pol.T)
