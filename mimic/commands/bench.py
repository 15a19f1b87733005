"""`mimic bench`: every suite's figures as ratios against baselines measured in the same run."""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path

from mimic.bench import BenchRow
from mimic.errors import MimicError
from mimic.plugins import BENCH_SUITES
from mimic.runlog import RunLog

DEFAULT_SUITES = ("foundation", "correspondence", "goal", "mop")


def add_arguments(parser: argparse.ArgumentParser, argv: Sequence[str]) -> None:
    parser.add_argument(
        "--suite",
        action="append",
        choices=BENCH_SUITES.names(),
        help="run only this suite (repeatable; default: all but 'long')",
    )
    parser.add_argument("--long", action="store_true", help="also run the hour-long recording suite")
    parser.add_argument("--quick", action="store_true", help="smaller sizes (for smoke tests)")
    parser.add_argument("--json", type=Path, help="also write the rows as JSON to this file")


def format_table(rows: list[BenchRow]) -> str:
    head = ("suite", "measurement", "value", "baseline", "ratio", "target", "met")
    body = []
    for r in rows:
        base = (
            f"{r.baseline:,.4g} {r.unit} ({r.baseline_name})" if r.baseline is not None else r.baseline_name
        )
        ratio = f"{r.ratio:,.2f}x" if r.ratio is not None else ""
        met = {True: "yes", False: "NO", None: ""}[r.met]
        body.append((r.suite, r.name, f"{r.value:,.4g} {r.unit}", base, ratio, r.target, met))
    widths = [max(len(str(x)) for x in col) for col in zip(head, *body, strict=False)]
    line = lambda cells: "  ".join(str(c).ljust(w) for c, w in zip(cells, widths, strict=False))  # noqa: E731
    out = [line(head), line(["-" * w for w in widths])] + [line(b) for b in body]
    notes = [f"  [{r.suite}/{r.name}] {r.note}" for r in rows if r.note]
    return "\n".join(out + (["", "notes:", *notes] if notes else []))


def check_json_path(path: Path | None) -> None:
    """``--json FILE`` is checked before the suites run, not after (they take minutes)."""
    if path is None:
        return
    if path.is_dir():
        raise MimicError(f"--json {path}: is a folder; name a file to write the rows to")
    if not path.parent.is_dir():
        raise MimicError(f"--json {path}: the folder {path.parent} does not exist")


def run(args: argparse.Namespace) -> int:
    check_json_path(args.json)
    suites = list(args.suite or DEFAULT_SUITES) + (["long"] if args.long and not args.suite else [])
    rows: list[BenchRow] = []
    with RunLog("bench", config={"suites": suites, "quick": args.quick}) as log:
        for name in suites:
            try:
                rows += BENCH_SUITES.load(name).run(quick=args.quick)
            except (ImportError, AttributeError) as e:
                raise MimicError(f"bench suite {name!r} is not available: {e}") from e
            print(format_table([r for r in rows if r.suite == name]), flush=True)
        table = format_table(rows)
        out = log.dir / "bench.txt"
        out.write_text(table + "\n")
        log.add_output(out, "benchmark table")
        doc = [r.__dict__ | {"ratio": r.ratio} for r in rows]
        (log.dir / "bench.json").write_text(json.dumps(doc, indent=2))
        if args.json:
            args.json.write_text(json.dumps(doc, indent=2))
        missed = [r for r in rows if r.met is False]
        log.summary(rows=len(rows), targets_missed=len(missed))
    print(f"bench: {len(rows)} measurements, {len(missed)} target(s) missed; table in {out}")
    return 0
