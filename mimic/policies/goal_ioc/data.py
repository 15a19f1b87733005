"""Goal-trajectory datasets → :class:`~mimic.policies.goal_ioc.objective.TrajectorySet`.

A goal dataset (``mimic record pointing``, ``mimic import cad120``) has per frame
``observation.eef_pos`` (3, m), ``goal_index``, ``goal_positions`` (G × 3 flattened; with an
``n_goals`` feature only the first ``n_goals`` are real) and ``layout`` (0 = training split/layout, 1 = test); pointing adds
``operator_id`` and ``assist_mode``. States follow :func:`~mimic.policies.goal_ioc.lqr.states_from_positions`.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from mimic.data.io import load_dataset
from mimic.data.kinds.pointing import (
    EEF,
    GOAL_INDEX,
    GOAL_POSITIONS,
    LAYOUT,
    LAYOUTS,
    MODES,
    OPTIONAL,
    REQUIRED,
    SKELETON,
    goal_layout,
)
from mimic.data.spec import read_spec
from mimic.errors import DatasetError
from mimic.plugins import RECORD_KINDS
from mimic.policies.goal_ioc.lqr import states_from_positions
from mimic.policies.goal_ioc.objective import TrajectorySet

# Fewest states of a usable trajectory: its 20 % and 40 % prefixes (Table V's first columns) then end
# at different states (round(0.2·4) = 1 < round(0.4·4) = 2), and every prefix has an action.
MIN_STATES = 5
DUPLICATE_M = 1e-6  # two candidate goals closer than this are the same goal


def read_episodes(root: str | Path) -> tuple[list[dict], int]:
    """Per-episode arrays of a goal dataset and its fps."""

    ds = load_dataset(root)
    missing = [k for k in REQUIRED if k not in ds.meta.features]
    if missing:
        raise DatasetError(
            f"{root}: not a goal dataset; missing feature(s) {missing} (expected {list(REQUIRED)})"
        )
    data = ds.hf_dataset.data
    table = data.table if hasattr(data, "table") else data
    ep_idx = np.asarray(table.column("episode_index").to_numpy())
    cols = {
        k: np.stack(table.column(k).to_numpy(zero_copy_only=False))
        for k in (*REQUIRED, *OPTIONAL, SKELETON)
        if k in table.column_names
    }
    episodes = []
    for k in np.unique(ep_idx):
        rows = np.flatnonzero(ep_idx == k)
        n_goals = int(np.ravel(cols["n_goals"][rows[0]])[0]) if "n_goals" in cols else None  # cad120: padded
        ep: dict[str, Any] = {
            "episode": int(k),
            "eef_pos": cols[EEF][rows].astype(float),
            "goals": goal_layout(cols[GOAL_POSITIONS][rows[0]], n_goals),
            "goal": int(np.ravel(cols[GOAL_INDEX][rows[0]])[0]),
            "layout": int(np.ravel(cols[LAYOUT][rows[0]])[0]),
        }
        if SKELETON in cols:
            ep["skeleton"] = cols[SKELETON][rows].astype(float)
        for key in OPTIONAL:
            if key == "goal_classes" and key in cols:
                ep["classes"] = np.ravel(cols[key][rows[0]])[: len(ep["goals"])].astype(int)
            elif key in cols:
                ep[key] = int(np.ravel(cols[key][rows[0]])[0])
        episodes.append(ep)
    return episodes, int(ds.meta.fps)


def to_trajectories(episodes: list[dict], dt: float, layout: int | None = None) -> TrajectorySet:
    """Trajectories of the episodes (those of ``layout`` only, when given)."""
    eps = [e for e in episodes if layout is None or e["layout"] == layout]
    if not eps:
        raise DatasetError(f"no episodes with layout {layout} (0 = train, 1 = test)")
    check_episodes(eps)
    states = [states_from_positions(e["eef_pos"], dt) for e in eps]
    return TrajectorySet(states, [e["goals"] for e in eps], np.array([e["goal"] for e in eps]), eps)


def check_episodes(episodes: list[dict]) -> None:
    """Every bad trajectory in one :class:`DatasetError`: too short, non-finite frames, fewer than two
    goals, duplicate goals, a goal index outside the goals."""
    problems = []
    short = [e for e in episodes if len(e["eef_pos"]) < MIN_STATES]
    if short and len(short) == len(episodes):
        problems.append(
            f"all {len(episodes)} trajectories are shorter than the minimum prefix of {MIN_STATES} states"
        )
    for e in episodes:
        n = len(e["eef_pos"])
        if n < MIN_STATES:
            problems.append(f"episode {e['episode']} has {n} frames (at least {MIN_STATES} needed)")
        for key, arr in (("observation.eef_pos", e["eef_pos"]), ("observation.skeleton", e.get("skeleton"))):
            bad: np.ndarray = (
                np.zeros(0, int)
                if arr is None
                else np.flatnonzero(~np.isfinite(np.asarray(arr, float)).all(axis=1))
            )
            if len(bad):
                problems.append(f"episode {e['episode']} frame {bad[0]}: {key} is not finite (NaN/inf; "
                                f"{len(bad)} such frames)")  # fmt: skip
        g = np.asarray(e["goals"], float)
        if len(g) < 2:
            problems.append(
                f"episode {e['episode']}: its goal layout has {len(g)} goal(s); goal prediction needs at least 2"
            )
        d = np.linalg.norm(g[:, None] - g[None], axis=-1)
        np.fill_diagonal(d, np.inf)
        for a, b in zip(*np.nonzero(np.triu(d < DUPLICATE_M)), strict=True):
            problems.append(
                f"episode {e['episode']}: goals {a} and {b} are the same point {g[a].round(4).tolist()}"
            )
        if not 0 <= e["goal"] < len(g):
            problems.append(f"episode {e['episode']}: goal_index {e['goal']} is outside its {len(g)} goals")
    if problems:
        raise DatasetError("goal dataset: " + "; ".join(problems))


def load_trajectories(root: str | Path, layout: int | None = None) -> tuple[TrajectorySet, float]:
    """``(trajectories, dt)`` of dataset ``root``, with its recording time limit where its spec has one."""
    episodes, fps = read_episodes(root)
    dt = 1.0 / fps
    data = to_trajectories(episodes, dt, layout)
    return dataclasses.replace(data, time_limit_s=time_limit_s(root)), dt


def time_limit_s(root: str | Path) -> float | None:
    """The time limit of one recorded reach (s): the pointing recipe's ``max_s`` in the dataset's spec."""
    spec = read_spec(root)
    limit = (spec.meta.get("config") or {}).get("max_s") if spec is not None else None
    if limit is None:
        return None
    if not isinstance(limit, int | float) or not np.isfinite(limit) or limit <= 0:
        raise DatasetError(
            f"{root}/meta/mimic.json: config.max_s must be a positive number of seconds, got {limit!r}"
        )
    return float(limit)


def simulate_episodes(source: object, indices: list[int] | range, seed: int = 0) -> list[dict]:
    """Episodes of a :class:`~mimic.sources.pointing.PointingSource` simulated in memory.

    The same arrays ``mimic record pointing`` writes (episode ``i`` draws from ``[seed, i]`` as
    the record command does), without the dataset round trip — for benchmarks and quick checks.
    """
    from tqdm import tqdm

    out = []
    for i in tqdm(indices, desc="simulate pointing", unit="episode", dynamic_ncols=True):
        frames = list(source.episode(i, np.random.default_rng([seed, i])))  # type: ignore[attr-defined]
        d = source.describe(i)  # type: ignore[attr-defined]
        out.append({
            "episode": i,
            "eef_pos": np.array([f["observation.eef_pos"] for f in frames], float),
            "goals": frames[0]["goal_positions"].reshape(-1, 3).astype(float),
            "goal": d["goal"],
            "layout": LAYOUTS.index(d["layout"]),
            "operator_id": d["operator"],
            "assist_mode": MODES.index(d["mode"]),
        })  # fmt: skip
    return out


def simulated_trajectories(
    scale: str, seed: int = 0, layout: int | None = None, recipe: Path | None = None
) -> tuple[TrajectorySet, float]:
    """``(trajectories, dt)`` of the pointing stand-in at ``scale``, simulated in memory.

    Identical to ``mimic record pointing --scale SCALE --seed SEED --episodes N`` read back
    (same seeds per episode), without the dataset round trip; ``layout`` 0 simulates only the
    training-layout episodes, 1 only the test ones. ``recipe``: a ``[pointing]`` TOML
    (``datasets/pointing.toml``) whose ``layout_seed`` and other values are used; ``seed`` then
    seeds only the episodes.
    """

    # the pointing source is reached through the record-kind registry, as `mimic record` reaches it:
    # the policies layer imports nothing of mimic.sources
    ns = argparse.Namespace(scale=scale, seed=None if recipe else seed, config=recipe)
    src: Any = RECORD_KINDS.load("pointing").make_source(ns)
    ranges = {0: range(src.n_train), 1: range(src.n_train, src.default_episodes)}
    idx = ranges[layout] if layout is not None else range(src.default_episodes)
    dt = 1.0 / src.config.fps
    data = to_trajectories(simulate_episodes(src, idx, seed), dt, layout)
    return dataclasses.replace(data, time_limit_s=float(src.config.max_s)), dt
