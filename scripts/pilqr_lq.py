"""PILQR, LQR-FLM and PI² on random LQ problems with process noise: J(mean controller) / J* per iteration.

.venv/bin/python scripts/pilqr_lq.py [--seeds 3] [--iterations 40] [--horizon 15] [KEY=VALUE ...]

KEY=VALUE pairs override ``AlgorithmConfig`` fields (e.g. ``use_pi2=false``, ``exploration_snr=0``).
Problems come from ``mimic.policies.pilqr.linear.random_lq_problem(seed)`` (dX 4, dU 2, process noise
σ 0.02); J* is the Riccati controller's exact expected cost, J the learned mean controller's. "KL" is the
LQR-FLM step's per-step KL under the *true* dynamics over its bound ε_t (max over the steps of an
iteration; exact Gaussian moments), as its median and worst over the iterations.
"""

from __future__ import annotations

import argparse
import dataclasses
import json

import numpy as np

from mimic.policies.pilqr.algorithm import Pilqr
from mimic.policies.pilqr.config import AlgorithmConfig
from mimic.policies.pilqr.cost import StateActionQuadratic
from mimic.policies.pilqr.linear import (
    expected_mean_cost,
    random_lq_problem,
    riccati_controller,
    true_dynamics,
)
from mimic.policies.pilqr.lqr import LinearGaussianController, forward_pass, kl_per_step


def ratios(seed: int, cfg: AlgorithmConfig, T: int) -> tuple[np.ndarray, np.ndarray]:
    sys, Q, R = random_lq_problem(seed)
    J_star = expected_mean_cost(sys, riccati_controller(sys, Q, R, T), Q, R)
    pol0 = LinearGaussianController.constant(T, sys.dX, np.zeros(sys.dU), cfg.init_variance)
    pilqr = Pilqr(cfg, StateActionQuadratic(Q, R), pol0)
    rng = np.random.default_rng(1000 + seed)
    exact = true_dynamics(sys, T)
    out, kl = [expected_mean_cost(sys, pilqr.controller, Q, R) / J_star], []
    for _ in range(cfg.iterations):
        pilqr.iteration(sys.rollouts(pilqr.controller, cfg.samples, rng))
        out.append(expected_mean_cost(sys, pilqr.controller, Q, R) / J_star)
        step = pilqr.last_step
        if step is not None and cfg.use_lqr:
            kl.append(
                float(np.max(kl_per_step(step.lqr, step.old, *forward_pass(step.lqr, exact)) / step.epsilon))
            )
    return np.array(out), np.array(kl)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--iterations", type=int, default=40)
    ap.add_argument("--horizon", type=int, default=15)
    ap.add_argument("overrides", nargs="*", help="AlgorithmConfig KEY=VALUE (JSON values)")
    args = ap.parse_args()
    over = {k: json.loads(v) for k, v in (o.split("=", 1) for o in args.overrides)}
    cfg = dataclasses.replace(AlgorithmConfig(iterations=args.iterations), **over)
    show = [i for i in (0, 5, 10, 20, 30, 40) if i <= args.iterations]
    print("seed " + " ".join(f"it{i:>3}" for i in show) + "  max(it20-)  KL med  KL max")
    tails = []
    for seed in range(args.seeds):
        r, kl = ratios(seed, cfg, args.horizon)
        tail = r[20:].max() if len(r) > 20 else float("nan")
        tails.append(tail)
        k = f"  {np.median(kl):6.2f}  {kl.max():6.2f}" if len(kl) else ""
        print(f"{seed:>4} " + " ".join(f"{r[i]:5.3f}" for i in show) + f"  {tail:9.3f}" + k, flush=True)
    ok = int(np.sum(np.asarray(tails) <= 1.05))
    print(
        f"{ok} of {args.seeds} seeds with J/J* <= 1.05 over iterations 20-{args.iterations}; median {np.median(tails):.3f}"
    )


if __name__ == "__main__":
    main()
