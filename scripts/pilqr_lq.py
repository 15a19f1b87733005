"""PILQR, LQR-FLM and PI² on random LQ problems with process noise: J(mean controller) / J* per iteration.

.venv/bin/python scripts/pilqr_lq.py [--seeds 3] [--iterations 40] [--horizon 15] [KEY=VALUE ...]

KEY=VALUE pairs override ``AlgorithmConfig`` fields (e.g. ``use_pi2=false``, ``exploration_snr=0``).
Problems come from ``mimic.policies.pilqr.linear.random_lq_problem(seed)`` (dX 4, dU 2, process noise
σ 0.02); J* is the Riccati controller's exact expected cost, J the learned mean controller's.
"""

from __future__ import annotations

import argparse
import dataclasses
import json

import numpy as np

from mimic.policies.pilqr.algorithm import Pilqr
from mimic.policies.pilqr.config import AlgorithmConfig
from mimic.policies.pilqr.cost import StateActionQuadratic
from mimic.policies.pilqr.linear import expected_mean_cost, random_lq_problem, riccati_controller
from mimic.policies.pilqr.lqr import LinearGaussianController


def ratios(seed: int, cfg: AlgorithmConfig, T: int) -> np.ndarray:
    sys, Q, R = random_lq_problem(seed)
    J_star = expected_mean_cost(sys, riccati_controller(sys, Q, R, T), Q, R)
    pol0 = LinearGaussianController.constant(T, sys.dX, np.zeros(sys.dU), cfg.init_variance)
    pilqr = Pilqr(cfg, StateActionQuadratic(Q, R), pol0)
    rng = np.random.default_rng(1000 + seed)
    out = [expected_mean_cost(sys, pilqr.controller, Q, R) / J_star]
    for _ in range(cfg.iterations):
        pilqr.iteration(sys.rollouts(pilqr.controller, cfg.samples, rng))
        out.append(expected_mean_cost(sys, pilqr.controller, Q, R) / J_star)
    return np.array(out)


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
    print("seed " + " ".join(f"it{i:>3}" for i in show) + "  max(it20-)")
    for seed in range(args.seeds):
        r = ratios(seed, cfg, args.horizon)
        tail = r[20:].max() if len(r) > 20 else float("nan")
        print(f"{seed:>4} " + " ".join(f"{r[i]:5.3f}" for i in show) + f"  {tail:5.3f}", flush=True)


if __name__ == "__main__":
    main()
