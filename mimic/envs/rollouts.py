"""mimic's metadata for a rollout dataset that ``lerobot-eval --eval.recording=true`` saves in a mimic env.

LeRobot writes the frames (``OUT/recordings``: the env features under mimic's dataset keys, the
action, ``next.reward`` / ``next.success`` / ``next.done``); it knows nothing of mimic's
``meta/mimic.json`` (kind, robot, named features) or ``meta/mimic_episodes.jsonl`` (per episode:
seed, initial simulator state, layout). The env notes each rollout's reset (LeRobot passes
``options={"lerobot_new_rollout": True}``) with its first observation and, when it is closed after
the evaluation, writes both files into each recorded dataset under ``OUT/recordings`` whose first
frame is one of its rollouts': the same first ``observation.state`` and, where the env noted it
(:meth:`RolloutMeta.note_step`), the same first ``next.reward`` — the mop env starts every episode
from the same home posture, so only the reward (the distance to that episode's reference path) tells
its rollouts apart (LeRobot 0.6.1 writes one dataset per rollout and env:
``OUT/recordings/<task>_<id>[/env_<i>]``, and it refuses a second rollout into the same folder, so
record with ``--eval.batch_size`` = ``--eval.n_episodes``). ``mimic dataset validate`` and
``mimic replay`` then take it like a dataset mimic recorded. The env config finds ``OUT`` from
``lerobot-eval``'s own arguments (``--eval.recording=true --output_dir=OUT``; without
``--output_dir`` no metadata is written).
"""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from mimic.data.checkpoint import atomic_write_text
from mimic.data.recorder import jsonable
from mimic.data.spec import MIMIC_EPISODES, MIMIC_META, DatasetSpec

NEW_ROLLOUT_OPTION = "lerobot_new_rollout"  # lerobot.envs.utils.NEW_ROLLOUT_OPTION (0.6.1)
INFO = "meta/info.json"
STATE = "observation.state"
REWARD = "next.reward"  # lerobot-eval's reward column: the reward of the step after the frame


def _options(argv: list[str]) -> dict[str, str]:
    return dict(a[2:].split("=", 1) for a in argv if a.startswith("--") and "=" in a)


def policy_path(argv: list[str]) -> str | None:
    """``--policy.path`` of a ``lerobot-eval`` command line."""
    return _options(argv).get("policy.path")


def recording_root(argv: list[str]) -> str | None:
    """``OUT/recordings`` of a ``lerobot-eval --eval.recording=true --output_dir=OUT`` command line."""
    opts = _options(argv)
    if opts.get("eval.recording", "").lower() not in ("true", "1") or not opts.get("output_dir"):
        return None
    return str(Path(opts["output_dir"]) / "recordings")


def _first_frame(root: Path) -> tuple[np.ndarray, float | None] | None:
    """``observation.state`` and ``next.reward`` (None without the column) of a recorded dataset's
    first frame (None if it has none)."""
    files = sorted((root / "data").glob("**/*.parquet"))
    if not files:
        return None
    try:
        names = pq.read_schema(files[0]).names
        table = pq.read_table(files[0], columns=[STATE] + ([REWARD] if REWARD in names else []))
    except (pa.ArrowInvalid, OSError):  # an evaluation that died mid-rollout: not one to describe
        return None
    if not table.num_rows:
        return None
    state = np.asarray(table.column(STATE)[0].as_py(), np.float32)
    reward = table.column(REWARD)[0].as_py() if REWARD in names else None
    return state, None if reward is None else float(np.asarray(reward).reshape(-1)[0])


@dataclass
class _Rollout:
    """What the env noted of one rollout: its first state, its first step's reward, its metadata."""

    state: np.ndarray
    meta: dict[str, Any]
    reward: float | None = None

    def made(self, first: tuple[np.ndarray, float | None] | None) -> bool:
        """Whether a recording whose first frame is ``first`` is this rollout."""
        if first is None or not np.array_equal(self.state, first[0]):
            return False
        recorded = first[1]
        return (
            self.reward is None or recorded is None or bool(np.float32(self.reward) == np.float32(recorded))
        )


class RolloutMeta:
    """Collects each rollout's metadata, first state and reward; writes mimic's metadata into its recordings."""

    def __init__(self, root: str | Path | None) -> None:
        self.root = Path(root) if root else None
        self.episodes: list[_Rollout] = []
        self._first_step = False  # the next step is the first of the last noted rollout

    def note_reset(self, options: dict[str, Any] | None, state: np.ndarray, meta: dict[str, Any]) -> None:
        """Remember a reset that starts a LeRobot rollout (not an autoreset): first state and metadata."""
        self._first_step = bool(self.root is not None and options and options.get(NEW_ROLLOUT_OPTION))
        if self._first_step:
            self.episodes.append(_Rollout(np.asarray(state, np.float32).copy(), meta))

    def note_step(self, reward: float) -> None:
        """Remember the reward of a noted rollout's first step (``next.reward`` of its first frame)."""
        if self._first_step:
            self.episodes[-1].reward = float(reward)
            self._first_step = False

    def write(self, spec: DatasetSpec) -> list[Path]:
        """Write mimic's metadata into every recording (under ``root``) that one of this env's rollouts made."""
        if self.root is None or not self.root.is_dir():
            return []
        done = []
        for info_path in sorted(self.root.glob(f"**/{INFO}")):
            ds = info_path.parent.parent
            first = _first_frame(ds)
            mine = [r.meta for r in self.episodes if r.made(first)]
            if mine and not (ds / MIMIC_META).exists():
                self._write_one(ds, spec, mine[-1:])
                done.append(ds)
        return done

    def _write_one(self, ds: Path, spec: DatasetSpec, episodes: list[dict[str, Any]]) -> None:
        staging = ds / "images"  # LeRobot's PNG staging: left behind empty once the videos are encoded
        if staging.is_dir() and not any(p.is_file() for p in staging.rglob("*")):
            shutil.rmtree(staging)
        info = json.loads((ds / INFO).read_text())
        feats: dict[str, dict[str, Any]] = {}
        for key, ft in info["features"].items():
            ours = spec.features.get(key)
            names = ours["names"] if ours and list(ours["shape"]) == list(ft["shape"]) else ft.get("names")
            feats[key] = {**ft, "shape": tuple(ft["shape"]), "names": names}
        meta = {**spec.meta, "source": "lerobot-eval --eval.recording"}
        recorded = DatasetSpec(spec.kind, int(info["fps"]), feats, spec.robot, meta)
        lines = [json.dumps(jsonable({**m, "episode_index": i})) + "\n" for i, m in enumerate(episodes)]
        atomic_write_text(ds / MIMIC_EPISODES, "".join(lines))
        atomic_write_text(ds / MIMIC_META, json.dumps(jsonable(recorded.to_json()), indent=2))
