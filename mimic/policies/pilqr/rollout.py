"""The trained PILQR policy: checkpoint save/load and the rollout API that evaluation uses.

```python
from mimic.policies.pilqr.rollout import load_controller, rollout
policy = load_controller("policies/pilqr-scrub")          # MopPolicy: controller + config + human reference
out = rollout(policy, seed=0)                             # mean controller (noise-free) on a fresh MopSim
out["frames"]["third_person"]       # (T+1, H, W, 3) uint8, the robot seen by the static camera
out["mop_head_pos_m"]               # (T+1, 3) world m, the pad's bottom centre; out["mop_box_uvz_m"] in the box frame
out["q_rad"], out["u_rad"]          # (T+1, 6) joints, (T, 6) joint targets
out["cost"]                         # (T,) eq. 4.2 + 4.3 (+ action term) per step; out["cost_terms"]
```

One clock (docs/mop.md): state ``x_t`` — the state *before* action ``u_t``, ``t / control_hz`` s after
the end of the lead-in — pairs with human frame ``policy.human_frame_index[t]`` (the video frame of
the same instant of the reference episode ``policy.human_episode``); the cost, PILQR's samples and
``mimic eval mop`` all use this pairing. ``x_0`` is the state after the lead-in from home to
``policy.start_q``; ``u_t`` is the target wanted at the end of step t, i.e. for frame t + 1.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mimic.config import from_dict, to_dict
from mimic.errors import CheckpointError
from mimic.policies.checkpoint import check_tensors, load_checkpoint, save_checkpoint
from mimic.policies.pilqr.config import PilqrConfig
from mimic.policies.pilqr.cost import MopCost
from mimic.policies.pilqr.lqr import LinearGaussianController
from mimic.policies.pilqr.mop import LAYOUT, MopSim
from mimic.robots.ur10e_scene import BOX_NEAR_X_M

KIND = "pilqr"


@dataclass(frozen=True)
class MopPolicy:
    """A trained time-varying linear-Gaussian mop controller with what it was trained against."""

    controller: LinearGaussianController
    config: PilqrConfig
    v: np.ndarray  # human third-person embeddings per step (T, 32)
    tcn_dir: str  # the TCN checkpoint the state embedding comes from
    human_episode: int  # reference episode in the dataset
    human_frame_index: np.ndarray  # (T,) its video frame per control step
    meta: dict[str, Any]  # dataset, motion, demonstrator, training summary
    start_q: np.ndarray | None = None  # (6,) the take's first pose, end of the lead-in (None: home)


def make_cost(cfg: PilqrConfig, v: np.ndarray, z_const: float = 0.0) -> MopCost:
    """Eqs. 4.2 + 4.3 from the config; ``b1 = b2 = −(z_const + z_offset)``."""
    c = cfg.cost
    b = -(z_const + c.z_offset)
    return MopCost(
        v, LAYOUT, c.alpha, c.beta, c.gamma, c.a1, b, c.a2, b, z_const, c.action_weight, c.burn_in_steps
    )


def policy_shapes(T: int) -> dict[str, tuple[int, ...]]:
    """Tensor names and shapes of a checkpoint of horizon ``T``."""
    dX, dU = LAYOUT.dim, LAYOUT.n_joints
    return {"K": (T, dU, dX), "k": (T, dU), "Sigma": (T, dU, dU), "human_embedding": (T, LAYOUT.embed_dim),
            "human_frame_index": (T,)}  # fmt: skip


def policy_tensors(policy: MopPolicy) -> dict[str, np.ndarray]:
    pol = policy.controller
    return {"K": pol.K, "k": pol.k, "Sigma": pol.Sigma, "human_embedding": policy.v,
            "human_frame_index": policy.human_frame_index.astype(np.int64)}  # fmt: skip


def policy_document(policy: MopPolicy) -> dict[str, Any]:
    """``config`` and ``extra`` of the checkpoint's ``config.json``."""
    extra = {"tcn_dir": policy.tcn_dir, "human_episode": policy.human_episode, **policy.meta}
    if policy.start_q is not None:
        extra["start_q_rad"] = [float(v) for v in policy.start_q]
    return {"type": KIND, "config": to_dict(policy.config), "extra": extra}


def save_policy(out: str | Path, policy: MopPolicy) -> Path:
    doc = policy_document(policy)
    return save_checkpoint(out, KIND, doc["config"], policy_tensors(policy), doc["extra"])


def policy_from_arrays(doc: dict[str, Any], t: dict[str, np.ndarray], where: object) -> MopPolicy:
    """The policy of a ``config.json`` document and its (shape-checked) tensors."""
    cfg = from_dict(PilqrConfig, doc["config"], source=f"{where}/config.json")
    check_tensors(where, t, policy_shapes(cfg.horizon))
    extra = dict(doc.get("extra", {}))
    if "tcn_dir" not in extra or "human_episode" not in extra:
        raise CheckpointError(f"{where}: config.json extra lacks 'tcn_dir' or 'human_episode'")
    pol = LinearGaussianController(t["K"].astype(float), t["k"].astype(float), t["Sigma"].astype(float))
    start = extra.pop("start_q_rad", None)
    return MopPolicy(
        pol, cfg, t["human_embedding"].astype(float), str(extra.pop("tcn_dir")), int(extra.pop("human_episode")),
        t["human_frame_index"].astype(int), extra, None if start is None else np.asarray(start, float),
    )  # fmt: skip


def load_controller(ckpt_dir: str | Path) -> MopPolicy:
    """Load a ``mimic train pilqr`` checkpoint (shapes checked against its config)."""
    doc, t = load_checkpoint(ckpt_dir, KIND)
    return policy_from_arrays(doc, t, ckpt_dir)


def rollout(
    policy: MopPolicy,
    sim: MopSim | None = None,
    seed: int = 0,
    *,
    noise: bool = False,
    cameras: tuple[str, ...] = ("third_person",),
    image_size: int = 128,
) -> dict[str, Any]:
    """Run the controller once (mean actions unless ``noise``); see the module docstring for the keys."""

    cfg, pol = policy.config, policy.controller
    own = sim is None
    sim = sim or MopSim(policy.tcn_dir, cfg.control_hz, cfg.image_size, policy.start_q)
    rng = np.random.default_rng(seed)
    try:
        x = sim.reset(rng)
        frames: dict[str, list[np.ndarray]]
        X, U, heads, frames = [x], [], [], {c: [] for c in cameras}

        def record() -> None:
            heads.append(sim.robot.observe()["mop_head_pos"].copy())
            for c in cameras:
                frames[c].append(sim.robot.render(c, image_size, image_size))

        record()
        for t in range(pol.T):
            xi = rng.standard_normal(pol.dU) if noise else np.zeros(pol.dU)
            U.append(pol.act(t, x, xi))
            x = sim.step(U[-1], rng)
            X.append(x)
            record()
    finally:
        if own:
            sim.close()
    X_arr, U_arr = np.array(X), np.array(U)
    cost = make_cost(cfg, policy.v)
    heads_arr = np.array(heads)
    # box frame (as the importer's environment_state): u forward from the near tape edge, v left, z up
    uvz = np.stack([heads_arr[:, 0] - BOX_NEAR_X_M, heads_arr[:, 1], heads_arr[:, 2]], axis=1)
    terms = cost.terms(X_arr[None, :-1])
    return {
        "frames": {c: np.stack(f) for c, f in frames.items()},
        "mop_head_pos_m": heads_arr,
        "mop_box_uvz_m": uvz,
        "q_rad": X_arr[:, LAYOUT.q],
        "u_rad": U_arr,
        "x": X_arr,
        "cost": cost(X_arr[None, :-1], U_arr[None]).l[0],
        "cost_terms": {k: v[0] for k, v in terms.items()},
        "human_frame_index": policy.human_frame_index,
        "control_hz": cfg.control_hz,
    }
