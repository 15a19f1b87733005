"""``mimic dataset repair``: bring a dataset left behind by a crash back to its saved episodes.

The recorder saves every episode into its own files (see :mod:`mimic.data.recorder`), so a crash
can only leave a *tail* of broken or orphaned files. Repair keeps the longest prefix of episodes
``0..K-1`` whose data rows and videos are all there (:func:`episode_file_problems` finds nothing)
and then:

* moves aside, into ``DIR/.mimic-quarantine/<YYYYmmdd-HHMMSS>/`` (same relative paths), every file
  it cannot prove good: footer-less parquet, files no kept episode refers to, leftover staging and
  encoder folders, half-written ``*.tmp`` files, a torn ``info.json``/``stats.json``/``tasks.parquet``,
  and the stale or torn lines of ``meta/mimic_episodes.jsonl`` (written to ``mimic_episodes.removed.jsonl``);
* rewrites (atomically) ``info.json`` totals, ``stats.json`` (aggregated from the kept episodes'
  own stats with lerobot's ``aggregate_stats``), ``tasks.parquet`` and ``meta/mimic_checkpoint.json``.

Nothing is deleted. A broken episode *followed by* good ones is not a crash tail; repair refuses it
(a :class:`DatasetError` naming the episodes) rather than renumber data. Running repair again finds
nothing to do (idempotent).
"""

from __future__ import annotations

import json
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mimic.data.checkpoint import CHECKPOINT, atomic_write_text, write_checkpoint
from mimic.data.checksums import read_checksums
from mimic.data.inventory import QUARANTINE, EpisodeEntry, Inventory, take_inventory, unreferenced_files
from mimic.data.io import read_info
from mimic.data.lock import DatasetLock
from mimic.data.spec import MIMIC_EPISODES
from mimic.data.validate import episode_file_problems, stats_count
from mimic.errors import DatasetError


@dataclass
class Action:
    """One thing repair does: move a path aside, or rewrite a metadata file."""

    kind: str  # "move" (into the quarantine) or "rewrite"
    path: str  # relative to the dataset root
    reason: str

    def reason_line(self) -> str:
        return f"{self.path}: {self.reason}"


@dataclass
class RepairPlan:
    root: Path
    info: dict[str, Any]  # info.json as it will be
    kept: list[EpisodeEntry]  # episodes 0..K-1 that stay
    actions: list[Action] = field(default_factory=list)
    jsonl_keep: list[str] = field(default_factory=list)  # lines of mimic_episodes.jsonl that stay
    jsonl_drop: list[str] = field(default_factory=list)
    stats: dict[str, Any] | None = None  # new stats.json content, when rewritten
    tasks: list[str] | None = None  # new task list, when tasks.parquet is rewritten
    quarantine: Path | None = None  # where moved paths went (set by :func:`repair`)


def _checkpoint(root: Path) -> dict[str, Any] | None:
    try:
        return json.loads((root / CHECKPOINT).read_text())
    except (OSError, json.JSONDecodeError):
        return None


def _load_info(root: Path, actions: list[Action]) -> dict[str, Any]:
    """info.json, or the checkpoint's copy when it is missing or torn."""
    try:
        return read_info(root)
    except DatasetError as e:
        checkpoint = _checkpoint(root)
        if not root.is_dir() or checkpoint is None:
            raise DatasetError(
                f"cannot repair {root}: {e} (and there is no {CHECKPOINT} to restore it from)"
            ) from e
        if (root / "meta/info.json").exists():
            actions.append(Action("move", "meta/info.json", f"unreadable ({e})"))
        actions.append(Action("rewrite", "meta/info.json", f"restored from {CHECKPOINT}"))
        return dict(checkpoint["info"])


def _kept_prefix(info: dict[str, Any], inv: Inventory) -> list[EpisodeEntry]:
    kept: list[EpisodeEntry] = []
    broken: list[tuple[int, list[str]]] = []
    for e in inv.episodes:
        problems = episode_file_problems(inv, info, e)
        if e.index != len(kept) + len(broken):
            problems.append(f"index out of sequence (expected {len(kept) + len(broken)})")
        if problems:
            broken.append((e.index, problems))
        elif broken:
            details = "; ".join("; ".join(p) for _, p in broken)
            raise DatasetError(
                f"cannot repair {inv.root}: episode {e.index} is complete but earlier ones are broken "
                f"({details}); repair only removes a broken tail of interrupted episodes"
            )
        else:
            kept.append(e)
    return kept


def _file_actions(inv: Inventory, kept: list[EpisodeEntry]) -> list[Action]:
    """Unreadable, unreferenced and leftover files to move aside."""
    actions = [Action("move", rel, why) for rel, why in inv.unreadable.items()]
    actions += [Action("move", rel, f"leftover {why}") for rel, why in inv.leftovers.items()]
    kept_ids = {e.index for e in kept}
    for rel in unreferenced_files(inv, kept):
        actions.append(Action("move", rel, "belongs to no saved episode (written by an interrupted save)"))
    for rel in {e.data_file for e in kept} | {e.meta_file for e in kept}:
        others = set(inv.data_rows.get(rel, {})) - kept_ids
        others |= {e.index for e in inv.episodes if e.meta_file == rel} - kept_ids
        if others:
            raise DatasetError(
                f"cannot repair {inv.root}: {rel} holds saved episodes and also interrupted episode(s) "
                f"{sorted(others)}; repair does not rewrite data files"
            )
    return actions


def _refuse_corruption(root: Path, actions: list[Action]) -> None:
    """A file that was complete when its episode was checkpointed cannot be a crash leftover.

    Its SHA-256 is in ``meta/mimic_checksums.json`` only after the save that wrote it finished, and
    such files are never written again; so if repair would move one aside, its bytes changed later
    (disk corruption, an outside edit) and dropping its episode would lose saved data.
    """
    recorded = read_checksums(root)
    hit = [a for a in actions if a.kind == "move" and a.path in recorded]
    if hit:
        raise DatasetError(
            f"cannot repair {root}: {', '.join(a.path for a in hit)} "
            f"{'was' if len(hit) == 1 else 'were'} complete when saved (SHA-256 recorded in "
            f"meta/mimic_checksums.json) and changed since: corruption, not an interrupted recording; "
            "restore the file(s) from a copy (`mimic dataset validate --deep` lists every changed file)"
        )


def _jsonl_split(root: Path, n: int) -> tuple[list[str], list[str]]:
    path = root / MIMIC_EPISODES
    keep, drop, seen = [], [], set()
    for line in path.read_text().splitlines() if path.is_file() else []:
        try:
            index = json.loads(line).get("episode_index")
        except (json.JSONDecodeError, AttributeError):
            index = None
        if isinstance(index, int) and index < n and index not in seen:
            keep.append(line)
            seen.add(index)
        else:
            drop.append(line)
    return keep, drop


def _stats_needed(root: Path, kept: list[EpisodeEntry], frames: int, info: dict[str, Any]) -> bool:

    try:
        stats = json.loads((root / "meta/stats.json").read_text())
    except (OSError, json.JSONDecodeError):
        return bool(kept) or (root / "meta/stats.json").exists()
    return stats_count(stats, info) != frames


def aggregate_episode_stats(kept: list[EpisodeEntry]) -> dict[str, Any]:
    """stats.json content: lerobot's ``aggregate_stats`` over the kept episodes' stored stats."""
    from lerobot.datasets.compute_stats import aggregate_stats
    from lerobot.datasets.utils import serialize_dict

    per_episode = [
        {feat: {k: np.asarray(v) for k, v in s.items()} for feat, s in e.stats.items()} for e in kept
    ]
    return serialize_dict(aggregate_stats(per_episode))


def _tasks_needed(root: Path) -> bool:
    import pyarrow as pa
    import pyarrow.parquet as pq

    path = root / "meta/tasks.parquet"
    if not path.is_file():
        return True
    try:
        pq.read_metadata(path)
    except (pa.ArrowInvalid, OSError):
        return True
    return False


def plan_repair(root: str | Path) -> RepairPlan:
    """What :func:`repair` would do to ``root`` (reads only; ``actions`` empty: nothing to do)."""
    root = Path(root)
    actions: list[Action] = []
    info = _load_info(root, actions)
    inv = take_inventory(root, info)
    kept = _kept_prefix(info, inv)
    plan = RepairPlan(root, info, kept, actions)
    plan.actions += _file_actions(inv, kept)
    _refuse_corruption(root, plan.actions)
    _plan_metadata(plan)
    return plan


def _plan_metadata(plan: RepairPlan) -> None:
    root, kept, info = plan.root, plan.kept, dict(plan.info)
    n, frames = len(kept), sum(e.length for e in kept)
    if kept and _tasks_needed(root):
        checkpoint = _checkpoint(root) or {}
        tasks = list(checkpoint.get("tasks") or [])
        tasks += [t for e in kept for t in e.tasks if t not in tasks]
        plan.tasks = list(dict.fromkeys(tasks))
        if (root / "meta/tasks.parquet").exists():
            plan.actions.append(Action("move", "meta/tasks.parquet", "unreadable parquet (no valid footer)"))
        plan.actions.append(Action("rewrite", "meta/tasks.parquet", f"rebuilt: {len(plan.tasks)} task(s)"))
    n_tasks = len(plan.tasks) if plan.tasks is not None else _count_tasks(root) if kept else 0
    totals = {
        "total_episodes": n,
        "total_frames": frames,
        "total_tasks": n_tasks,
        "splits": {"train": f"0:{n}"},
    }
    changed = {k: (info.get(k), v) for k, v in totals.items() if info.get(k) != v}
    if changed:
        info.update(totals)
        said = ", ".join(f"{k} {a} -> {b}" for k, (a, b) in changed.items() if k != "splits")
        plan.actions.append(
            Action("rewrite", "meta/info.json", f"totals follow the saved episodes ({said or 'splits'})")
        )
    plan.info = info
    if _stats_needed(root, kept, frames, info):
        plan.stats = aggregate_episode_stats(kept) if kept else None
        if (root / "meta/stats.json").exists():
            plan.actions.append(
                Action("move", "meta/stats.json", f"stale or unreadable (does not count {frames} frames)")
            )
        if kept:
            plan.actions.append(
                Action("rewrite", "meta/stats.json", f"aggregated from the stats of {n} saved episode(s)")
            )
    plan.jsonl_keep, plan.jsonl_drop = _jsonl_split(root, n)
    if plan.jsonl_drop:
        plan.actions.append(
            Action(
                "rewrite",
                MIMIC_EPISODES,
                f"{len(plan.jsonl_drop)} torn or stale line(s) of unsaved episodes moved aside",
            )
        )


def _count_tasks(root: Path) -> int:
    import pyarrow.parquet as pq

    return int(pq.read_metadata(root / "meta/tasks.parquet").num_rows)


def repair(root: str | Path, *, dry_run: bool = False) -> RepairPlan:
    """Repair ``root`` in place (see the module docstring); returns what was done."""
    root = Path(root)
    read_info(root) if not root.is_dir() else None  # a missing folder: the same message as everywhere
    with DatasetLock(root, purpose="repairing"):
        plan = plan_repair(root)
        if dry_run or not plan.actions:
            return plan
        quarantine = plan.quarantine = _quarantine_dir(root)
        for a in plan.actions:
            if a.kind == "move" and (root / a.path).exists():
                target = quarantine / a.path
                target.parent.mkdir(parents=True, exist_ok=True)
                shutil.move(str(root / a.path), str(target))
        _rewrite_metadata(root, plan, quarantine)
        (quarantine / "REPAIR.txt").write_text("".join(f"{a.kind} {a.reason_line()}\n" for a in plan.actions))
    return plan


def _rewrite_metadata(root: Path, plan: RepairPlan, quarantine: Path) -> None:
    if plan.tasks is not None:
        import pandas as pd
        from lerobot.datasets.io_utils import write_tasks

        staging = quarantine / ".staging"
        write_tasks(
            pd.DataFrame({"task_index": range(len(plan.tasks))}, index=pd.Index(plan.tasks, name="task")),
            staging,
        )
        shutil.move(str(staging / "meta/tasks.parquet"), str(root / "meta/tasks.parquet"))
        shutil.rmtree(staging)
    atomic_write_text(root / "meta/info.json", json.dumps(plan.info, indent=4))
    if plan.stats is not None:
        atomic_write_text(root / "meta/stats.json", json.dumps(plan.stats, indent=4))
    if plan.jsonl_drop:
        (quarantine / "meta").mkdir(parents=True, exist_ok=True)
        (quarantine / "meta/mimic_episodes.removed.jsonl").write_text(
            "".join(f"{x}\n" for x in plan.jsonl_drop)
        )
        atomic_write_text(root / MIMIC_EPISODES, "".join(f"{x}\n" for x in plan.jsonl_keep))
    write_checkpoint(root)


def _quarantine_dir(root: Path) -> Path:
    base = root / QUARANTINE / time.strftime("%Y%m%d-%H%M%S")
    path, k = base, 1
    while path.exists():
        path, k = base.with_name(f"{base.name}-{k}"), k + 1
    path.mkdir(parents=True)
    return path
