"""mimic's metadata for a rollout dataset that ``lerobot-eval --eval.recording=true`` saves in a mimic env.

LeRobot writes the frames (``OUT/recordings``: the env features under mimic's dataset keys, the
action, ``next.reward`` / ``next.success`` / ``next.done``); it knows nothing of mimic's
``meta/mimic.json`` (kind, robot, named features) or ``meta/mimic_episodes.jsonl`` (per episode:
seed, initial simulator state, layout). The env notes each rollout's reset (LeRobot passes
``options={"lerobot_new_rollout": True}``) with its first observation and, when it is closed after
the evaluation, writes both files into each recorded dataset under ``OUT/recordings`` whose first
frame is one of its rollouts' (LeRobot 0.6.1 writes one dataset per rollout and env:
``OUT/recordings/<task>_<id>[/env_<i>]``, and it refuses a second rollout into the same folder, so
record with ``--eval.batch_size`` = ``--eval.n_episodes``). ``mimic dataset validate`` and
``mimic replay`` then take it like a dataset mimic recorded. The env config finds ``OUT`` from
``lerobot-eval``'s own arguments (``--eval.recording=true --output_dir=OUT``; without
``--output_dir`` no metadata is written).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq

from mimic.data.checkpoint import atomic_write_text
from mimic.data.recorder import jsonable
from mimic.data.spec import MIMIC_EPISODES, MIMIC_META, DatasetSpec

NEW_ROLLOUT_OPTION = "lerobot_new_rollout"  # lerobot.envs.utils.NEW_ROLLOUT_OPTION (0.6.1)
INFO = "meta/info.json"
STATE = "observation.state"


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


def _first_state(root: Path) -> np.ndarray | None:
    """``observation.state`` of a recorded dataset's first frame (None if it has none)."""
    files = sorted((root / "data").glob("**/*.parquet"))
    if not files:
        return None
    table = pq.read_table(files[0], columns=[STATE])
    return np.asarray(table.column(STATE)[0].as_py(), np.float32) if table.num_rows else None


class RolloutMeta:
    """Collects each rollout's metadata and first state; writes mimic's metadata into its recordings."""

    def __init__(self, root: str | Path | None) -> None:
        self.root = Path(root) if root else None
        self.episodes: list[tuple[np.ndarray, dict[str, Any]]] = []

    def note_reset(self, options: dict[str, Any] | None, state: np.ndarray, meta: dict[str, Any]) -> None:
        """Remember a reset that starts a LeRobot rollout (not an autoreset): first state and metadata."""
        if self.root is not None and options and options.get(NEW_ROLLOUT_OPTION):
            self.episodes.append((np.asarray(state, np.float32).copy(), meta))

    def write(self, spec: DatasetSpec) -> list[Path]:
        """Write mimic's metadata into every recording (under ``root``) that one of this env's rollouts made."""
        if self.root is None or not self.root.is_dir():
            return []
        done = []
        for info_path in sorted(self.root.glob(f"**/{INFO}")):
            ds = info_path.parent.parent
            first = _first_state(ds)
            mine = [m for (s, m) in self.episodes if first is not None and np.array_equal(s, first)]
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
