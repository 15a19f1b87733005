"""`mimic demo`: the three systems end to end, small enough for a laptop, into one report.

Each step (``mimic.plugins.DEMO_STEPS``) records its data, trains, evaluates and returns a section of
``<out>/report.md``. A failing step is reported (with its error) and the others still run; the
command exits non-zero if any step failed.
"""

from __future__ import annotations

import argparse
import time
import traceback
from collections.abc import Sequence
from pathlib import Path

from mimic.config import non_negative_int
from mimic.demo import DemoContext, DemoSection
from mimic.errors import MimicError
from mimic.plugins import DEMO_STEPS
from mimic.runlog import RunLog


def add_arguments(parser: argparse.ArgumentParser, argv: Sequence[str]) -> None:
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("demo-out"),
        help="working folder for datasets, policies and report.md (default: demo-out)",
    )
    parser.add_argument(
        "--step",
        action="append",
        choices=DEMO_STEPS.names(),
        help="run only this step (repeatable; default: all, in order)",
    )
    parser.add_argument("--seed", type=non_negative_int, default=0, help="base seed (>= 0, default 0)")
    parser.add_argument("--full", action="store_true", help="larger runs, closer to the paper (slow)")


def _run_step(name: str, ctx: DemoContext) -> tuple[DemoSection, bool]:
    try:
        section = DEMO_STEPS.load(name).run(ctx)
        return section, True
    except Exception as e:  # a broken step must not hide the others; its error goes in the report
        tb = traceback.format_exc(limit=6)
        text = f"**This step failed:** `{type(e).__name__}: {e}`\n\n```\n{tb}\n```\n"
        return DemoSection(title=f"{name} (failed)", markdown=text, summary=f"failed: {e}"), False


def write_report(out: Path, sections: list[tuple[str, DemoSection, bool, float]]) -> Path:
    lines = ["# mimic demo report", ""]
    lines += ["| step | status | time (s) | summary |", "|---|---|---|---|"]
    lines += [f"| {n} | {'ok' if ok else 'FAILED'} | {dt:.0f} | {s.summary} |" for n, s, ok, dt in sections]
    for _, section, _, _ in sections:
        lines += ["", f"## {section.title}", "", section.markdown.strip(), ""]
        lines += [
            f"![{f.stem}]({f.as_posix()})" for f in section.figures if f.as_posix() not in section.markdown
        ]
    path = out / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def run(args: argparse.Namespace) -> int:

    steps = sorted(args.step or DEMO_STEPS.names())
    if args.out.exists() and not args.out.is_dir():
        raise MimicError(f"--out {args.out} is a file; the demo needs a working folder (new or existing)")
    args.out.mkdir(parents=True, exist_ok=True)
    ctx = DemoContext(out_dir=args.out.resolve(), seed=args.seed, quick=not args.full)
    results: list[tuple[str, DemoSection, bool, float]] = []
    t0 = time.perf_counter()
    with RunLog(
        "demo", config={"steps": steps, "out": str(args.out), "full": args.full}, seed=args.seed
    ) as log:
        for name in steps:
            print(f"demo: step {name}: {DEMO_STEPS.entry(name).help}", flush=True)
            t = time.perf_counter()
            section, ok = _run_step(name, ctx)
            results.append((name, section, ok, time.perf_counter() - t))
            print(f"demo: step {name}: {'ok' if ok else 'FAILED'} ({section.summary})", flush=True)
            log.text("demo/steps", f"{name}: {'ok' if ok else 'FAILED'}: {section.summary}")
            report = write_report(args.out, results)
        log.add_output(report, "demo report")
        n_ok = sum(ok for *_, ok, _ in results)
        log.summary(steps=len(results), ok=n_ok)
    print(
        f"demo: {n_ok}/{len(results)} steps ok in {time.perf_counter() - t0:.0f} s; "
        f"report: {report}; run logs: {log.dir.parent}"
    )
    return 0 if n_ok == len(results) else 1
