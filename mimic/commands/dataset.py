"""``mimic dataset info|validate|repair|push|pull``: inspect, check, repair and move datasets.

``info`` and ``validate`` read only; ``repair`` moves what it cannot prove good into
``DIR/.mimic-quarantine/<timestamp>/`` and rewrites the metadata (see :mod:`mimic.data.repair`);
``push``/``pull`` are :mod:`mimic.data.hub`'s (imported only when used).
"""

from __future__ import annotations

import argparse
import importlib
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from types import ModuleType
from typing import Any

from mimic.data.io import read_info
from mimic.data.rebuild import default_sources, rebuild
from mimic.data.repair import plan_repair
from mimic.data.repair import repair as repair_dataset
from mimic.data.spec import MIMIC_META, read_spec
from mimic.data.validate import check_dataset
from mimic.errors import DatasetError, MimicError, ValidationError
from mimic.plugins import RECORD_KINDS
from mimic.runlog import RunLog


def _hub() -> ModuleType:
    try:
        return importlib.import_module("mimic.data.hub")
    except ModuleNotFoundError as e:
        if e.name != "mimic.data.hub":
            raise
        raise MimicError("dataset push/pull is not available: mimic.data.hub is not installed") from e


def add_arguments(parser: argparse.ArgumentParser, argv: Sequence[str]) -> None:
    sub = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    p = sub.add_parser("info", help="episodes, frames, fps, features, robot, tasks, size")
    p.add_argument("dir", type=Path, metavar="DIR")
    p = sub.add_parser("validate", help="check everything; list every problem at once")
    p.add_argument("dir", type=Path, metavar="DIR")
    p.add_argument(
        "--deep",
        action="store_true",
        help="also verify every parquet file against its checksum recorded at save",
    )
    p = sub.add_parser("repair", help="restore the saved episodes after a crash (moves the rest aside)")
    p.add_argument("dir", type=Path, metavar="DIR")
    p.add_argument("--dry-run", action="store_true", help="only say what would be done")
    p.add_argument(
        "--source",
        type=Path,
        action="append",
        default=None,
        metavar="SRC",
        help="mimic dataset(s) DIR was made from by lerobot-edit-dataset (delete/split/merge): "
        "rebuild meta/mimic.json and meta/mimic_episodes.jsonl from them (default: DIR_old if DIR "
        "has no meta/mimic.json)",
    )
    words = [a for a in argv if not a.startswith("-")]
    wants_hub = any(w in ("push", "pull") for w in words[1:3])
    p = sub.add_parser(
        "push",
        help="upload DIR to a Hub repo id or an fsspec URL (s3://, file://); DIR must validate first",
    )
    p.add_argument("dir", type=Path, metavar="DIR")
    p.add_argument("dest", metavar="DEST")
    p.add_argument(
        "--force",
        action="store_true",
        help="publish DIR even though `mimic dataset validate` rejects it (its problems are printed)",
    )
    if wants_hub and "push" in words[1:3]:
        _hub().add_push_arguments(p)
    p = sub.add_parser("pull", help="download a pushed dataset into DIR, verifying its manifest")
    p.add_argument("src", metavar="SRC")
    p.add_argument("dir", type=Path, metavar="DIR")
    if wants_hub and "pull" in words[1:3]:
        _hub().add_pull_arguments(p)


def run(args: argparse.Namespace) -> int:
    return {"info": info, "validate": validate, "repair": repair, "push": push, "pull": pull}[args.action](
        args
    )


# -- info --------------------------------------------------------------------------------------


def _size(root: Path) -> int:
    return sum(
        p.stat().st_size for p in root.rglob("*") if p.is_file() and ".mimic-quarantine" not in p.parts
    )


def _human(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n:.1f} GiB"


def _tasks(root: Path) -> list[str]:
    import pyarrow as pa
    import pyarrow.parquet as pq

    path = root / "meta/tasks.parquet"
    if not path.is_file():
        return []
    try:
        table = pq.read_table(path).to_pandas()
        return [str(t) for t in table.sort_values("task_index").index]
    except (pa.ArrowException, OSError, KeyError) as e:
        first = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise DatasetError(
            f"{path}: unreadable task list ({first}); `mimic dataset validate {root}` lists what is wrong"
        ) from None


def _feature_line(key: str, ft: dict[str, Any]) -> str:
    names = ft.get("names")
    if ft["dtype"] in ("video", "image"):
        codec = (ft.get("info") or {}).get("video.codec")
        detail = f"camera {'x'.join(map(str, ft['shape'][:2]))}" + (f", {codec}" if codec else "")
    elif isinstance(names, list):
        detail = ", ".join(map(str, names))
        detail = detail if len(detail) <= 90 else detail[:87] + "..."
    else:
        detail = ""
    kind = f"{ft['dtype']}{list(ft['shape'])}"
    return f"    {key:<32} {kind:<18} {detail}".rstrip()


def info_text(root: Path) -> str:
    """The text ``mimic dataset info`` prints."""

    info = read_info(root)
    spec = read_spec(root)
    n, frames, fps = info["total_episodes"], info["total_frames"], info["fps"]
    kind = spec.kind if spec else "(not recorded by mimic)"
    lines = [
        f"{root}: LeRobot {info['codebase_version']} dataset, kind {kind}, robot {info.get('robot_type') or '(none)'}",
        f"  episodes {n}, frames {frames} ({frames / fps:.1f} s at {fps} fps), size on disk {_human(_size(root))}",
    ]
    tasks = _tasks(root)
    lines.append(
        f"  tasks ({len(tasks)}): "
        + "; ".join(repr(t) for t in tasks[:5])
        + (" ..." if len(tasks) > 5 else "")
    )
    lines.append("  features:")
    lines += [_feature_line(k, ft) for k, ft in info["features"].items()]
    limits = spec.joint_limits() if spec else None
    lines.append(
        f"  joint limits: {len(limits['names'])} joints stored in meta/mimic.json"
        if limits
        else "  joint limits: none stored"
    )
    lines += _kind_lines(spec.kind if spec else None, root)
    return "\n".join(lines)


def _kind_lines(kind: str | None, root: Path) -> list[str]:
    """Lines a dataset kind adds to ``info`` (its module's optional ``info_lines(root)``)."""

    if kind is None or kind not in RECORD_KINDS:
        return []
    hook = getattr(RECORD_KINDS.load(kind), "info_lines", None)
    return list(hook(root)) if hook is not None else []


def info(args: argparse.Namespace) -> int:
    print(info_text(args.dir))
    return 0


# -- validate / repair -------------------------------------------------------------------------


def _repair_hint(root: Path) -> str:

    try:
        plan = plan_repair(root)
    except DatasetError as e:
        return f"\n`mimic dataset repair` cannot fix this: {e}"
    if plan.actions:
        return f"\nrun `mimic dataset repair {root}` to restore the {len(plan.kept)} saved episode(s)"
    return ""


def _failed(report: Any, hint: str = "") -> ValidationError:
    error = ValidationError(str(report.root), report.problems)
    error.args = (str(error.args[0]) + hint,)
    return error


def validate(args: argparse.Namespace) -> int:

    t0 = time.monotonic()
    with RunLog("dataset-validate", config={"dir": str(args.dir), "deep": args.deep}) as log:
        report = check_dataset(args.dir, progress=True, deep=args.deep)
        for problem in report.problems:
            log.text("validate/problems", problem, level="ERROR")
        log.summary(problems=len(report.problems), episodes=report.episodes, frames=report.frames)
    if report.fatal:
        raise DatasetError(report.problems[0])
    if report.problems:
        hint = _repair_hint(args.dir) if (args.dir / "meta").is_dir() else ""
        raise _failed(report, hint)
    print(
        f"{args.dir}: valid ({report.episodes} episodes, {report.frames} frames; checked "
        f"{', '.join(report.checked)} in {time.monotonic() - t0:.1f} s)"
    )
    return 0


def repair(args: argparse.Namespace) -> int:

    _rebuild_mimic_meta(args)
    with RunLog("dataset-repair", config={"dir": str(args.dir), "dry_run": args.dry_run}) as log:
        plan = repair_dataset(args.dir, dry_run=args.dry_run)
        for a in plan.actions:
            log.text("repair/actions", f"{a.kind} {a.reason_line()}")
        log.summary(
            kept_episodes=len(plan.kept), actions=len(plan.actions), quarantine=str(plan.quarantine or "")
        )
        if plan.quarantine:
            log.add_output(plan.quarantine, "paths moved aside by the repair")
    frames = sum(e.length for e in plan.kept)
    verb = {
        "move": "would move" if args.dry_run else "moved",
        "rewrite": "would rewrite" if args.dry_run else "rewrote",
    }
    for a in plan.actions:
        print(f"  {verb[a.kind]} {a.path}: {a.reason}")
    if not plan.actions:
        report = check_dataset(args.dir)
        if report.problems:  # not a crash tail: repair has nothing to move, but the dataset is not valid
            raise _failed(
                report,
                "\n(repair found no crash leftovers to move aside; it restores files and counts, not values)",
            )
        print(f"{args.dir}: nothing to repair ({len(plan.kept)} episodes, {frames} frames); it validates")
        return 0
    moved = sum(a.kind == "move" for a in plan.actions)
    where = f" to {plan.quarantine}" if plan.quarantine else ""
    if args.dry_run:
        print(
            f"{args.dir}: dry run; would keep {len(plan.kept)} episodes ({frames} frames), move {moved} path(s)"
        )
        return 0
    report = check_dataset(args.dir)
    if report.problems:
        raise _failed(report, "\n(after repair; repair restores files and counts, not values)")
    print(
        f"repaired {args.dir}: kept {len(plan.kept)} episodes ({frames} frames), moved {moved} path(s){where}, "
        f"rewrote {len(plan.actions) - moved} file(s); it validates"
    )
    return 0


def _rebuild_mimic_meta(args: argparse.Namespace) -> None:
    """After a stock LeRobot edit: mimic's metadata from the source dataset(s) (mimic.data.rebuild)."""

    sources = getattr(args, "source", None) or []
    if not sources and ((args.dir / MIMIC_META).is_file() or not default_sources(args.dir)):
        return
    if args.dry_run:
        print(
            f"  would rebuild {args.dir}/{MIMIC_META} and its episode metadata from {', '.join(map(str, sources or default_sources(args.dir)))}"
        )
        return
    report = rebuild(args.dir, sources)
    print(
        f"rebuilt {args.dir}/{MIMIC_META} and the metadata of {len(report.origin)} episode(s) from "
        + ", ".join(map(str, report.sources))
    )


# -- push / pull -------------------------------------------------------------------------------


def push(args: argparse.Namespace) -> int:
    """Validate, then upload; ``--force`` publishes a dataset that does not validate, saying so."""
    read_info(args.dir)
    report = check_dataset(args.dir)
    forced = ""
    if report.problems and not args.force:
        raise _failed(
            report,
            f"\nnot pushed: {args.dir} does not validate (pass --force to publish it anyway)",
        )
    if report.problems:
        lines = "\n".join(f"  - {p}" for p in report.problems)
        print(
            f"mimic dataset push: warning: {args.dir} does not validate ({len(report.problems)} problem(s)); "
            f"publishing it anyway (--force):\n{lines}",
            file=sys.stderr,
        )
        forced = f" (--force: published with {len(report.problems)} validation problem(s))"
    stats = _hub().push(args.dir, args.dest, **_opts(args))
    print(f"pushed {args.dir} -> {args.dest}: {_transfer(stats)}{forced}")
    return 0


def pull(args: argparse.Namespace) -> int:
    with RunLog("dataset-pull", config={"src": args.src, "dir": str(args.dir)}) as log:
        stats = _hub().pull(args.src, args.dir, **_opts(args))
        log.add_output(args.dir, f"dataset pulled from {args.src}")
    if stats.get("moved_aside"):
        print(f"moved the dataset that was in {args.dir} aside to {stats['moved_aside']}")
    print(f"pulled {args.src} -> {args.dir}: {_transfer(stats)}")
    return 0


def _opts(args: argparse.Namespace) -> dict[str, Any]:
    """The hub options of ``args`` (without the positionals and the CLI's own entries)."""
    return {
        k: v
        for k, v in vars(args).items()
        if k not in ("dir", "dest", "src", "action", "command", "_run")
        and not (k == "force" and args.action == "push")
    }


def _transfer(stats: dict[str, Any]) -> str:
    return (
        f"{stats.get('files', 0)} file(s), {_human(stats.get('bytes', 0))} in {stats.get('seconds', 0.0):.1f} s"
        + (f", {stats['skipped']} already there" if stats.get("skipped") else "")
    )
