"""The reference rows of the ``mimic_mop`` benchmark: an oracle that reads the reference, and doing nothing.

``python -m mimic.policies.mop_tracking.benchmark --seed 200000 --episodes 20`` runs, on the
benchmark's fixed seeds (episode ``i``: ``reset(seed=seed + i)``, as ``lerobot-eval --seed`` draws
them), in ``mimic/UR10eMop-v0`` to the end of each reference:

* ``oracle``: the reference path itself through the thesis's IK (:func:`~mimic.policies.mop_tracking.ik.solve_waypoints`:
  the mop joint over each reference point at the fixed height and tilt, from the home posture); step
  ``t`` is given the IK of reference frame ``t + 1`` (the env scores the pose after each step against
  the next reference frame). It reads ``env.reference_uv_m``, which the observation does not hold:
  what any policy of the observation lacks.
* ``hold``: the home posture held (what a policy that learned nothing does).

Success is the env's: ``distance_m`` (Table VII's mean distance of the pad to the reference, box
frame, floor plane) at most 0.10 m at the end.
"""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

from mimic.envs.mop import MopEnv
from mimic.policies.mop_tracking.ik import solve_waypoints
from mimic.policies.mop_tracking.pipeline import waypoints_world
from mimic.robots.ur10e_scene import HOME_Q_RAD

ROWS = ("oracle", "hold")


def episode(env: MopEnv, seed: int, row: str) -> dict[str, float]:
    """One benchmark episode of ``row``: its final ``distance_m``, success and length (steps)."""
    env.reset(seed=seed)
    targets = (
        solve_waypoints(waypoints_world(env.reference_uv_m), HOME_Q_RAD).q_rad if row == "oracle" else None
    )
    done, t = False, 0
    info: dict[str, Any] = {}
    while not done:
        a = HOME_Q_RAD if targets is None else targets[min(t + 1, len(targets) - 1)]
        _, _, done, _, info = env.step(a)
        t += 1
    return {"distance_m": float(info["distance_m"]), "success": bool(info["is_success"]), "steps": t}


def main(argv: list[str] | None = None) -> int:
    from tqdm import tqdm

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seed", type=int, default=200_000, help="first reference seed (lerobot-eval --seed)")
    p.add_argument("--episodes", type=int, default=20, help="episodes: seeds seed .. seed+episodes-1")
    p.add_argument("--row", choices=ROWS, action="append", default=None, help="rows to run (default both)")
    a = p.parse_args(argv)
    env = MopEnv(cameras=())
    try:
        for row in a.row or ROWS:
            seeds = range(a.seed, a.seed + a.episodes)
            out = [episode(env, s, row) for s in tqdm(seeds, unit="episode", desc=row)]
            d = np.array([o["distance_m"] for o in out])
            print(
                f"{row} mop: {sum(o['success'] for o in out)}/{a.episodes} successes on seeds "
                f"{a.seed}..{a.seed + a.episodes - 1}; distance_m median {np.median(d):.3f} "
                f"(min {d.min():.3f}, max {d.max():.3f}); steps {min(o['steps'] for o in out)}–"
                f"{max(o['steps'] for o in out)}"
            )
    finally:
        env.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
