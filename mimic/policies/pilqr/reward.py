"""The chapter's reward from observations: ``r_t = −(eq. 4.2 + eq. 4.3)`` of a robot's frames and state.

:func:`mop_reward` is the public entry point for anything that scores mopping observations with the
TCN reward (a LeRobot reward model, an offline evaluation): the robot's first-person frames are
embedded by the TCN (``w_t``), compared with the human's third-person embeddings ``v_t`` of the same
instants (one clock: frame t of the robot with the human frame of the same time), and the pad's
height enters eq. 4.3. The weights are a :class:`~mimic.policies.pilqr.config.MopCostConfig` (the
recipe's ``[cost]``, e.g. the one ``mimic train pilqr --select-weights`` chose); the action term
``λ‖u − q‖²`` is left out unless joints and targets are given.
"""

from __future__ import annotations

import numpy as np

from mimic.errors import ConfigError
from mimic.policies.pilqr.config import MopCostConfig, PilqrConfig
from mimic.policies.pilqr.mop import LAYOUT
from mimic.policies.pilqr.rollout import make_cost
from mimic.policies.tcn.embed import embed_frames
from mimic.policies.tcn.model import TCN


def mop_reward(
    tcn: TCN,
    first_person: np.ndarray,
    mop_height_m: np.ndarray,
    human_embeddings: np.ndarray,
    cost: MopCostConfig | None = None,
    q_rad: np.ndarray | None = None,
    u_rad: np.ndarray | None = None,
) -> np.ndarray:
    """Per-step reward (T,) of T robot observations.

    ``first_person`` (T, H, W, 3) uint8 robot tool-camera frames at the TCN's image size,
    ``mop_height_m`` (T,) the pad's height, ``human_embeddings`` (T, embed_dim) the human's
    third-person TCN embeddings at the same instants; ``q_rad``/``u_rad`` (T, 6) optional joints
    and targets for the action term.
    """
    frames = np.asarray(first_person)
    T = len(frames)
    z = np.asarray(mop_height_m, float).reshape(-1)
    v = np.asarray(human_embeddings, float)
    if frames.ndim != 4 or len(z) != T or v.shape != (T, LAYOUT.embed_dim):
        raise ConfigError(
            f"mop_reward: need frames (T, H, W, 3), heights (T,) and human embeddings (T, {LAYOUT.embed_dim}); "
            f"got {frames.shape}, {z.shape}, {v.shape}"
        )
    X = np.zeros((1, T, LAYOUT.dim))
    X[0, :, LAYOUT.w] = embed_frames(tcn, frames).astype(float)
    X[0, :, LAYOUT.z] = z
    U = np.zeros((1, T, LAYOUT.n_joints))
    if q_rad is not None and u_rad is not None:  # else u = q = 0: no action term
        X[0, :, LAYOUT.q], U[0] = np.asarray(q_rad, float), np.asarray(u_rad, float)
    cfg = PilqrConfig(cost=cost or MopCostConfig(), horizon=max(T, 2))
    return -make_cost(cfg, v)(X, U).l[0]
