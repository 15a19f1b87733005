"""Optimisers of both objectives, each run to a stated stopping rule (thesis §3.4.3, Algorithm 1).

* ``lbfgs`` (default): full-batch L-BFGS (``scipy.optimize.minimize``, L-BFGS-B without bounds)
  on ``−J``. For the goal objective the prefix ends of Algorithm 1 are drawn once, ``prefixes``
  per trajectory (each trajectory its own fractions), which makes ``J`` a fixed sample-average
  objective that L-BFGS can converge on.
  ``precondition = "features"`` (default) runs L-BFGS on ``u = θ / d`` with ``d`` from the
  training features' scales (:func:`feature_scaling`); ``"none"`` on θ itself.
* ``nadam``: the thesis's accelerated stochastic gradient with an adaptive rate (its refs. 69,
  70): NAdam on θ with an exponentially decreasing base rate; every step draws a minibatch of
  trajectories and, for the goal objective, new prefix ends for each trajectory of it.

Stopping rule (:class:`~mimic.policies.goal_ioc.config.GoalIOCConfig`): over the last ``window``
iterations the relative change of ``J`` is at most ``rel_tol`` and ``‖∂J/∂θ‖₂ ≤ grad_tol``
(NAdam: window means). :class:`FitResult` says whether it fired or the iteration cap ended the run.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch
from scipy.optimize import OptimizeResult, minimize

from mimic.errors import ConfigError, SolverError
from mimic.policies.goal_ioc import autodiff, batched, objective
from mimic.policies.goal_ioc.config import GoalIOCConfig
from mimic.policies.goal_ioc.horizon import HorizonPrior
from mimic.policies.goal_ioc.lqr import N_A, ONE, relative_features
from mimic.policies.goal_ioc.objective import Objective, TrajectorySet
from mimic.policies.goal_ioc.params import TRIL_F, TRIL_M, CostParams

Callback = Callable[[int, float], None]


@dataclass
class FitResult:
    """The optimum and how the run ended."""

    params: CostParams
    curve: list[float]  # J after every iteration
    grad_curve: list[float]  # ‖∂J/∂θ‖₂ after every iteration (NAdam: of the minibatch gradient)
    seconds: float
    iters: int  # iterations used
    converged: bool  # True: the stopping rule fired; False: the cap (or nothing to do) ended the run
    final_objective: float  # objective at the returned parameters (NAdam: mean over the last window)
    grad_norm: float  # ‖∂J/∂θ‖₂ there (NAdam: norm of the window's mean gradient)
    cpu_seconds: float = 0.0  # CPU time of this process during the run (all threads)

    def summary(self) -> dict[str, object]:
        return {"curve": self.curve, "grad_curve": self.grad_curve, "seconds": self.seconds, "iters": self.iters, "converged": self.converged,
                "final_objective": self.final_objective, "grad_norm": self.grad_norm, "cpu_seconds": self.cpu_seconds}  # fmt: skip

    def line(self, name: str, cap: int) -> str:
        if self.converged:
            how = "stopping rule fired"
        elif self.iters >= cap:
            how = f"NOT CONVERGED: hit the cap of {cap} iterations"
        else:
            how = f"NOT CONVERGED: the optimiser stopped before the stopping rule fired (cap {cap})"
        return (f"{name}: {self.iters} iterations, J={self.final_objective:.5f}, |grad|={self.grad_norm:.2e}, "
                f"{self.seconds:.1f} s wall / {self.cpu_seconds:.1f} s CPU ({how})")  # fmt: skip


def stopped(curve: list[float], grad_norm: float, cfg: GoalIOCConfig) -> bool:
    """The stopping rule on a curve of J values and the current gradient norm."""
    if len(curve) <= cfg.window:
        return False
    J, J_w = curve[-1], curve[-1 - cfg.window]
    return abs(J - J_w) <= cfg.rel_tol * max(1.0, abs(J)) and grad_norm <= cfg.grad_tol


def feature_scaling(data: TrajectorySet) -> np.ndarray:
    """``d`` (146,): L-BFGS's variables are ``u = θ / d`` with ``d = 1/σ_row`` for every entry of L, L_f.

    ``M = L Lᵀ`` prices the features ``x̃ = [a; s − s_g]`` (and ``M_f`` the final ``s − s_g``), whose
    scales differ by two orders of magnitude (velocities ~0.1 m/s, finite-difference accelerations of
    a noisy Kinect track ~5 m/s², the constant 1). In whitened features ``x̂ = x̃ / σ`` the factor is
    ``L̂ = diag(σ) L``, so ``θ_k = u_k / σ_{row(k)}``: a diagonal change of variables under which
    one step moves every whitened cost entry alike. ``σ``: standard deviations over the training
    trajectories (the constant's is 1; at least 1e-3).
    """
    x = np.concatenate(
        [
            relative_features(s, g[[i]])[:, 0]
            for s, g, i in zip(data.states, data.goals, data.goal_index, strict=True)
        ]
    )
    sd = np.maximum(x.std(0), 1e-3)
    sd[N_A + ONE] = 1.0
    sd_f = sd[N_A:]
    return np.concatenate([1.0 / sd[TRIL_M[0]], 1.0 / sd_f[TRIL_F[0]]])


def value_and_grad(
    params: CostParams,
    data: TrajectorySet,
    obj: Objective,
    cfg: GoalIOCConfig,
    dt: float,
    ends: list[list[int]] | None,
    prior: HorizonPrior | None = None,
) -> tuple[float, np.ndarray]:
    kw = {"dt": dt, "beta": cfg.beta, "l1": cfg.l1, "ends": ends, "l1_delta": cfg.l1_delta}
    if cfg.gradient == "autodiff":  # "batched" falls back to analytic here (value_and_grad_fn)
        if prior is not None and obj == "goal":
            raise ConfigError(
                "gradient = 'autodiff' implements the known-length protocol only; use 'analytic'"
            )
        return autodiff.value_and_grad(params, data, obj, **kw)
    v = objective.evaluate(params, data, obj, prior=prior, **kw)  # type: ignore[arg-type]
    return v.J, v.grad


ValueAndGrad = Callable[[CostParams], tuple[float, np.ndarray]]


def value_and_grad_fn(
    data: TrajectorySet,
    obj: Objective,
    cfg: GoalIOCConfig,
    dt: float,
    ends: list[list[int]] | None,
    prior: HorizonPrior | None = None,
) -> ValueAndGrad:
    """``θ ↦ (J, ∂J/∂θ)`` on fixed data and prefix ends.

    ``gradient = "batched"`` runs the online goal objective as one padded torch pass
    (:mod:`~mimic.policies.goal_ioc.batched`, autograd; equal to the analytic gradient, tested);
    every other case (the trajectory objective, the known-length protocol) uses ``analytic``.
    """
    if cfg.gradient == "batched" and obj == "goal" and prior is not None and ends is not None:
        batch = batched.GoalBatch.build(data, ends, prior, cfg.beta)
        return lambda p: batched.value_and_grad(
            p.theta, batch, dt, cfg.l1, p.eps, p.eps_f, cfg.l1_delta, p.running_cost
        )
    return lambda p: value_and_grad(p, data, obj, cfg, dt, ends, prior)


def fit(
    params: CostParams,
    data: TrajectorySet,
    obj: Objective,
    cfg: GoalIOCConfig,
    dt: float,
    iters: int,
    on_step: Callback | None = None,
    prior: HorizonPrior | None = None,
) -> FitResult:
    """Maximise ``obj`` from ``params`` (``prior``: online protocol of the goal objective)."""
    run = _nadam if cfg.optimizer == "nadam" else _lbfgs
    t0, c0 = time.perf_counter(), time.process_time()
    res = run(params, data, obj, cfg, dt, iters, on_step, prior)
    res.seconds, res.cpu_seconds = time.perf_counter() - t0, time.process_time() - c0
    return res


def _lbfgs(
    params: CostParams, data: TrajectorySet, obj: Objective, cfg: GoalIOCConfig, dt: float, iters: int,
    on_step: Callback | None, prior: HorizonPrior | None,
) -> FitResult:  # fmt: skip
    rng = np.random.default_rng([cfg.seed, 1])
    lengths = np.array([len(s) for s in data.states])
    ends = objective.draw_prefix_ends(lengths, cfg.prefixes, cfg.min_fraction, rng) if obj == "goal" else None
    d = feature_scaling(data) if cfg.precondition == "features" else np.ones_like(params.theta)
    curve: list[float] = []
    gnorm: list[float] = []
    last: dict[bytes, tuple[float, np.ndarray]] = {}
    state = {"converged": False}
    vg = value_and_grad_fn(data, obj, cfg, dt, ends, prior)
    name = "BFGS" if cfg.optimizer == "bfgs" else "L-BFGS"

    def f(u: np.ndarray) -> tuple[float, np.ndarray]:
        theta = d * u  # L-BFGS works on u = θ / d (module docstring)
        try:
            J, g = vg(params.with_theta(theta.copy()))
        except SolverError as e:
            raise SolverError(f"{name} iteration {len(curve)} ({obj} likelihood): {e}") from None
        if not (np.isfinite(J) and np.isfinite(g).all()):
            raise SolverError(
                f"{name} iteration {len(curve)} ({obj} likelihood): objective {J} or its gradient is not "
                f"finite (|θ|max {np.abs(theta).max():.3g}); check the data for NaN/inf or huge values"
            )
        last.clear()
        last[u.tobytes()] = (J, g)
        return -J, -d * g

    def callback(intermediate_result: object) -> None:
        x = intermediate_result.x  # type: ignore[attr-defined]
        if x.tobytes() not in last:
            f(x)
        J, g = last[x.tobytes()]
        curve.append(J)
        gnorm.append(float(np.linalg.norm(g)))
        if on_step is not None:
            on_step(len(curve) - 1, J)
        if stopped(curve, gnorm[-1], cfg):
            state["converged"] = True
            raise StopIteration

    if iters == 0:
        J, g = vg(params)
        return FitResult(params, [], [], 0.0, 0, False, J, float(np.linalg.norm(g)))
    res = _minimize(f, params.theta / d, callback, cfg.optimizer, iters)
    theta = d * np.asarray(res.x, float)
    J, g = vg(params.with_theta(theta))
    converged = state["converged"] or stopped([*curve, J], float(np.linalg.norm(g)), cfg)
    if not converged and len(curve) < iters:  # neither the rule nor the cap ended it: the line search
        # gave up (scipy's status 2, or 0 when no step reduced the objective at machine precision)
        raise SolverError(
            f"{name} ({obj} likelihood) stopped at iteration {len(curve)} without meeting the stopping "
            f"rule: its line search found no step that raises J (scipy: {res.message}; J={J:.6g}, "
            f"|grad|={np.linalg.norm(g):.3g}); try --optimizer nadam or a larger l1"
        )
    return FitResult(params.with_theta(theta), curve, gnorm, 0.0, len(curve), converged, J,
                     float(np.linalg.norm(g)))  # fmt: skip


def _minimize(f: Callable, u0: np.ndarray, callback: Callable, optimizer: str, iters: int) -> OptimizeResult:
    """scipy's BFGS (full-memory: the whole 146 × 146 inverse-Hessian estimate) or L-BFGS-B, unbounded;
    only the stopping rule (the callback) or the cap ends a run."""
    if optimizer == "bfgs":
        return minimize(f, u0, jac=True, method="BFGS", callback=callback,
                        options={"maxiter": iters, "gtol": 0.0, "xrtol": 0.0})  # fmt: skip
    return minimize(f, u0, jac=True, method="L-BFGS-B", callback=callback,
                    options={"maxiter": iters, "maxfun": 20 * iters, "ftol": 1e-15, "gtol": 0.0, "maxls": 50})  # fmt: skip


def _nadam(
    params: CostParams, data: TrajectorySet, obj: Objective, cfg: GoalIOCConfig, dt: float, iters: int,
    on_step: Callback | None, prior: HorizonPrior | None,
) -> FitResult:  # fmt: skip
    rng = np.random.default_rng([cfg.seed, 0 if obj == "trajectory" else 1])
    theta = torch.tensor(params.theta, dtype=torch.float64, requires_grad=True)
    opt = torch.optim.NAdam([theta], lr=cfg.lr)
    sched = torch.optim.lr_scheduler.ExponentialLR(opt, gamma=cfg.lr_decay)
    curve: list[float] = []
    grads: list[np.ndarray] = []
    means: list[float] = []
    converged = False
    for it in range(iters):
        idx = rng.choice(len(data), size=min(cfg.batch_size, len(data)), replace=False)
        batch = data.subset(idx)
        lengths = np.array([len(s) for s in batch.states])
        ends = (
            objective.draw_prefix_ends(lengths, cfg.prefixes, cfg.min_fraction, rng)
            if obj == "goal"
            else None
        )
        p = params.with_theta(theta.detach().numpy().copy())
        J, g = value_and_grad_fn(batch, obj, cfg, dt, ends, prior)(p)
        if not (np.isfinite(J) and np.isfinite(g).all()):
            raise SolverError(
                f"NAdam iteration {it} ({obj} likelihood): objective {J} or its gradient is not finite"
            )
        theta.grad = torch.as_tensor(-g)  # ascent on J
        opt.step()
        sched.step()
        curve.append(J)
        grads.append(g)
        if on_step is not None:
            on_step(it, J)
        if len(curve) >= cfg.window:
            means.append(float(np.mean(curve[-cfg.window :])))
            g_mean = float(np.linalg.norm(np.mean(grads[-cfg.window :], axis=0)))
            if stopped(means, g_mean, cfg):  # window means now vs one window earlier
                converged = True
                break
    final = params.with_theta(theta.detach().numpy().copy())
    w = grads[-cfg.window :] or [np.zeros_like(params.theta)]
    return FitResult(final, curve, [float(np.linalg.norm(g)) for g in grads], 0.0, len(curve), converged, float(np.mean(curve[-cfg.window :] or [np.nan])),
                     float(np.linalg.norm(np.mean(w, axis=0))))  # fmt: skip
