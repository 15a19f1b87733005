"""Rebuild mimic's metadata of a dataset that stock LeRobot tools rewrote.

``lerobot-edit-dataset`` (delete_episodes, split, merge) writes a new ``meta/`` and drops the files it
does not know: ``meta/mimic.json`` (the spec: kind, robot, simulator metadata) and
``meta/mimic_episodes.jsonl`` (per-episode metadata: seed, ``initial_state`` for replay). The data
and videos it copies are the source's, bit for bit, with episodes renumbered. So each episode of the
edited dataset is matched to its source episode by *content*:

    fingerprint(e) = (length, sha256 of every numeric feature column of e's rows, in frame order)

(the index, episode, frame, timestamp and task columns are left out: an edit renumbers them). The
spec is copied from the source(s) (they must agree: a merge of two kinds is refused), each matched
episode's line is copied with its new ``episode_index``, and the recorder's checkpoint is written,
so the dataset validates, replays and resumes again. An episode with no match, or one whose content
appears in two sources with different metadata, is an error naming it.

Sources: the folders given, else ``<DIR>_old`` (where ``lerobot-edit-dataset`` moves the original
when it edits in place).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mimic.data.checkpoint import atomic_write_text, write_checkpoint
from mimic.data.spec import MIMIC_EPISODES, MIMIC_META, DatasetSpec, read_episode_meta, read_spec
from mimic.errors import DatasetError

UNCOPIED = ("index", "episode_index", "frame_index", "timestamp", "task_index")  # renumbered by an edit
Fingerprint = tuple[int, str]  # (length, sha256 hex)


@dataclass(frozen=True)
class RebuildReport:
    """What :func:`rebuild` did: the sources used and each new episode's origin."""

    sources: tuple[Path, ...]
    origin: dict[int, tuple[Path, int]]  # new episode index -> (source folder, source episode index)


def episode_fingerprints(root: Path) -> dict[int, Fingerprint]:
    """``{episode_index: (length, sha256)}`` over the numeric data columns of ``root/data``."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    files = sorted((Path(root) / "data").glob("*/*.parquet"))
    if not files:
        raise DatasetError(f"{root}/data holds no parquet file")
    table = pa.concat_tables([pq.read_table(f) for f in files])
    episodes = table.column("episode_index").to_numpy()
    frames = table.column("frame_index").to_numpy()
    columns = [c for c in table.column_names if c not in UNCOPIED and _numeric(table.schema.field(c).type)]
    arrays = {c: _column_bytes_rows(table.column(c)) for c in columns}
    out: dict[int, Fingerprint] = {}
    for e in np.unique(episodes):
        rows = np.flatnonzero(episodes == e)
        rows = rows[np.argsort(frames[rows], kind="stable")]
        h = hashlib.sha256()
        for c in columns:
            h.update(c.encode())
            h.update(np.ascontiguousarray(arrays[c][rows]).tobytes())
        out[int(e)] = (len(rows), h.hexdigest())
    return out


def _numeric(tp: Any) -> bool:
    import pyarrow as pa

    while pa.types.is_list(tp) or pa.types.is_fixed_size_list(tp):
        tp = tp.value_type
    return bool(pa.types.is_integer(tp) or pa.types.is_floating(tp) or pa.types.is_boolean(tp))


def _column_bytes_rows(column: Any) -> np.ndarray:
    """One row per frame of a (possibly list-valued) numeric column, as a 2-D numpy array."""
    import pyarrow as pa

    chunk = column.combine_chunks()
    n = len(chunk)
    while pa.types.is_list(chunk.type) or pa.types.is_fixed_size_list(chunk.type):
        chunk = chunk.flatten()
    flat = np.asarray(chunk.to_numpy(zero_copy_only=False))
    return flat.reshape(n, -1) if n else flat.reshape(0, 0)


def default_sources(root: Path) -> list[Path]:
    """``<root>_old`` when it exists (``lerobot-edit-dataset``'s backup of an in-place edit)."""
    backup = Path(root).with_name(Path(root).name + "_old")
    return [backup] if (backup / MIMIC_META).is_file() else []


def _source_spec(sources: Sequence[Path]) -> DatasetSpec:
    specs = []
    for s in sources:
        spec = read_spec(s)
        if spec is None:
            raise DatasetError(f"source {s} has no {MIMIC_META}: it is not a mimic dataset")
        specs.append(spec)
    for s, spec in zip(sources[1:], specs[1:], strict=True):
        diffs = specs[0].differences(spec)
        if diffs:
            raise DatasetError(
                f"sources {sources[0]} and {s} are different mimic datasets:\n  - " + "\n  - ".join(diffs)
            )
    return specs[0]


def _check_features(root: Path, spec: DatasetSpec) -> None:
    info = json.loads((Path(root) / "meta/info.json").read_text())
    ours = {k for k in info["features"] if k not in UNCOPIED}
    if ours != set(spec.features):
        raise DatasetError(
            f"{root} has features {sorted(ours)}; its source mimic dataset has {sorted(spec.features)} "
            "(a feature was added or removed: mimic's metadata would not describe it)"
        )


def rebuild(root: str | Path, sources: Sequence[str | Path] = ()) -> RebuildReport:
    """Write ``meta/mimic.json`` and ``meta/mimic_episodes.jsonl`` of ``root`` from its sources."""
    root = Path(root)
    srcs = [Path(s) for s in sources] or default_sources(root)
    if not srcs:
        raise DatasetError(
            f"{root} has no {MIMIC_META} and no source was given (nor is there a {root.name}_old "
            "backup): pass the mimic dataset(s) it was edited from, e.g. --source ORIGINAL"
        )
    spec = _source_spec(srcs)  # every source agrees with the first
    _check_features(root, spec)
    index: dict[Fingerprint, tuple[Path, int, dict[str, Any]]] = {}
    for s in srcs:
        metas = {m.get("episode_index"): m for m in read_episode_meta(s)}
        for k, fp in episode_fingerprints(s).items():
            meta = metas.get(k, {"episode_index": k})
            if fp in index and {**index[fp][2], "episode_index": 0} != {**meta, "episode_index": 0}:
                raise DatasetError(
                    f"episode {k} of {s} and episode {index[fp][1]} of {index[fp][0]} hold the same frames "
                    "but different mimic metadata; rebuild from one of them"
                )
            index.setdefault(fp, (s, k, meta))
    origin: dict[int, tuple[Path, int]] = {}
    lines: list[str] = []
    missing = []
    for new, fp in sorted(episode_fingerprints(root).items()):
        if fp not in index:
            missing.append(new)
            continue
        src, old, meta = index[fp]
        origin[new] = (src, old)
        # a line recorded before draws were stored drew its rng from its source index (seed unknown)
        lines.append(json.dumps({"draw": [None, old], **meta, "episode_index": new}) + "\n")
    if missing:
        raise DatasetError(
            f"{root}: episode(s) {missing} match no episode of {', '.join(map(str, srcs))} "
            "(their frames differ from every source episode)"
        )
    atomic_write_text(root / MIMIC_EPISODES, "".join(lines))
    atomic_write_text(root / MIMIC_META, (srcs[0] / MIMIC_META).read_text())  # the spec, verbatim
    write_checkpoint(root)
    return RebuildReport(tuple(srcs), origin)
