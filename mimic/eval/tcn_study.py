"""The TCN's spatial resolution for many TCNs at once: render the declared perturbations once, embed per TCN.

The candidates of :mod:`mimic.policies.pilqr.perturb` (the imitation and the 26 declared
perturbations) are executed open loop (``K = 0``): their joint states, actions and the robot's
first-person frames do not depend on the TCN, only the embedding ``w_t`` in the state does. So a
take's candidates are run once through PILQR's own simulator (:class:`FrameSim`: ``MopSim`` with
the same start, clock and physics, rendering the first-person camera at several sizes instead of
embedding it) and kept in one safetensors file; any TCN of one of those sizes is then evaluated by
embedding the stored frames (:func:`take_runs`), bit for bit the states ``MopSim`` would give with
that TCN, at a fraction of the time. :func:`evaluate_take` returns what ``mimic eval mop
--resolution`` and ``mop_diagnose.py perturb`` report per take: the per-axis embedding distance
and TCN-term increase, Kendall's τ of the TCN term against the distance to the human's path, each
candidate's cost under a PILQR recipe and whether the imitation is the cheapest.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from safetensors import safe_open
from safetensors.numpy import load_file, save_file

from mimic.data.io import episode_video_frames, load_dataset
from mimic.errors import CheckpointError
from mimic.eval.mop_resolution import Runs, take_resolution
from mimic.policies.pilqr import weights as sel
from mimic.policies.pilqr.config import PilqrConfig
from mimic.policies.pilqr.mop import LAYOUT, MopSim
from mimic.policies.pilqr.perturb import (
    candidate_targets,
    declared_perturbations,
    human_uv_at_steps,
    run_open_loop,
)
from mimic.policies.tcn.data import THIRD
from mimic.policies.tcn.embed import embed_batch, embed_frames
from mimic.policies.tcn.model import TCN
from mimic.robots.ur10e_mop import UR10eMopAdapter
from mimic.robots.ur10e_start import start_q_or_home, start_state


class FrameSim(MopSim):
    """``MopSim`` without a TCN: each state's ``w`` is zero and the ``camera`` frame (the reward's
    first-person camera by default) is kept, at every size in ``sizes`` (``frames[s]``: one (S, S, 3)
    uint8 frame per state since the last reset)."""

    def __init__(
        self, control_hz: float, sizes: tuple[int, ...], start_q: Any = None, camera: str = "first_person"
    ) -> None:
        self.camera = camera
        self.robot = UR10eMopAdapter(control_freq_hz=control_hz)
        self.start_q = start_q_or_home(start_q)
        self._start = start_state(self.start_q)
        self.sizes = tuple(sizes)
        self.image_size = self.sizes[0]
        self.timing = {"physics": 0.0, "render": 0.0}
        self.steps = 0
        self.frames: dict[int, list[np.ndarray]] = {s: [] for s in self.sizes}

    def reset(self, rng: np.random.Generator | None = None) -> np.ndarray:
        self.frames = {s: [] for s in self.sizes}
        return super().reset(rng)

    def _state(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        for s in self.sizes:
            self.frames[s].append(self.robot.render(self.camera, s, s))
        w = np.zeros(LAYOUT.embed_dim)
        return np.concatenate([obs["q_rad"], obs["qd_rad_s"], w, obs["mop_height_m"]])


def human_frame_index(fps: float, horizon: int, control_hz: float) -> np.ndarray:
    """The human video frame of each control step, as :func:`~mimic.policies.pilqr.mop.human_embeddings`."""
    return np.round(np.arange(horizon) * fps / control_hz).astype(int)


def render_take(
    root: Path,
    episode: int,
    horizon: int,
    control_hz: float,
    sizes: tuple[int, ...],
    camera: str = "first_person",
) -> dict[str, np.ndarray]:
    """Every candidate of ``episode`` run once: ``{name}/X``, ``/U``, ``/heads``, ``/frames_{S}`` and the
    human's third-person frames at the control instants (``human``) and path (``uv``)."""
    ds = load_dataset(root)
    idx = human_frame_index(float(ds.meta.fps), horizon, control_hz)
    uv_frames, ok = sel.take_path(root, episode)
    uv = human_uv_at_steps(uv_frames, ok, idx, f"{root} episode {episode}")
    out = {"uv": uv, "human": episode_video_frames(ds, episode, THIRD)[idx]}
    sim = FrameSim(control_hz, sizes, camera=camera)
    try:
        for c in declared_perturbations(uv):
            X, U, heads = run_open_loop(sim, candidate_targets(c), horizon)
            out |= {f"{c.name}/X": X, f"{c.name}/U": U, f"{c.name}/heads": heads}
            out |= {f"{c.name}/frames_{s}": np.stack(sim.frames[s][:horizon]) for s in sizes}
    finally:
        sim.close()
    return out


def save_take(path: Path, arrays: dict[str, np.ndarray], meta: dict[str, Any]) -> None:
    """Write ``arrays`` whole (a temporary file renamed), ``meta`` as JSON in the header."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    save_file(
        {k: np.ascontiguousarray(v) for k, v in arrays.items()}, str(tmp), metadata={"meta": json.dumps(meta)}
    )
    tmp.replace(path)


def load_take(path: Path) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    with safe_open(str(path), "np") as f:
        meta = json.loads((f.metadata() or {}).get("meta", "{}"))
    return load_file(str(path)), meta


def take_runs(tcn: TCN, arrays: dict[str, np.ndarray], where: str) -> Runs:
    """``name → (X, U, heads)`` with ``X``'s embedding filled in by ``tcn`` from the stored frames."""
    size = tcn.cfg.image_size
    names = [k[: -len("/X")] for k in arrays if k.endswith("/X")]
    if f"{names[0]}/frames_{size}" not in arrays:
        have = sorted({k.rsplit("_", 1)[1] for k in arrays if "/frames_" in k})
        raise CheckpointError(f"{where}: no frames at {size} px for this TCN (stored: {', '.join(have)} px)")
    runs = {}
    for n in names:
        X = arrays[f"{n}/X"].copy()
        X[:, LAYOUT.w] = embed_batch(tcn, arrays[f"{n}/frames_{size}"])
        runs[n] = (X, arrays[f"{n}/U"], arrays[f"{n}/heads"])
    return runs


def evaluate_take(tcn: TCN, arrays: dict[str, np.ndarray], cfg: PilqrConfig, where: str) -> dict[str, Any]:
    """Resolution curve, Kendall's τ, costs under ``cfg``, the lowest candidate and the imitation's AUC."""
    runs = take_runs(tcn, arrays, where)
    v = embed_frames(tcn, arrays["human"]).astype(float)
    res = take_resolution(runs, v, arrays["uv"])
    costs = sel.total_costs(cfg, v, {n: (X, U) for n, (X, U, _) in runs.items()})
    low = min(costs, key=lambda n: costs[n])
    return {
        **res, "costs": costs, "lowest": low, "imitation_lowest": low == "imitation",
        "auc": sel.imitation_auc(costs), "v": v, "runs": runs,
    }  # fmt: skip
