"""The ``mimic`` command: thin subcommands that call library functions.

Each top-level command lives in ``mimic/commands/<name>.py`` and each plug-in (a dataset kind to
record, a policy to train or evaluate, a format to import, a teleop task) in the module its registry
names. A command module provides ``add_arguments(parser, argv)`` and ``run(args) -> int``; only the module
of the command being run is imported, so ``mimic --help`` is instant.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import math
import os
import sys
from pathlib import Path
from types import TracebackType
from typing import Any

from mimic.errors import ConfigError, MimicError, WriteFailedError, disk_full_cause
from mimic.registry import Entry, Registry
from mimic.robots.render_env import setup_rendering

COMMANDS = Registry(
    "command",
    {
        "record": Entry("mimic.commands.record", "record a dataset from a demonstration source"),
        "import": Entry("mimic.commands.importer", "import real or raw data into a dataset"),
        "dataset": Entry("mimic.commands.dataset", "inspect, validate, repair, push and pull datasets"),
        "replay": Entry("mimic.commands.replay", "replay a dataset episode on the simulated robot"),
        "train": Entry("mimic.commands.train", "train a policy or model"),
        "eval": Entry("mimic.commands.evaluate", "evaluate policies and write the paper-style report"),
        "policy": Entry("mimic.commands.policy", "inspect policy checkpoints; export them for LeRobot"),
        "teleop": Entry("mimic.commands.teleop", "closed-loop simulated teleoperation"),
        "view": Entry("mimic.commands.view", "open the rerun viewer on a run folder or .rrd file"),
        "runlog": Entry("mimic.commands.runlog", "recover a killed run's run.mcap and run.rrd"),
        "bench": Entry(
            "mimic.commands.bench", "benchmarks, as ratios against baselines measured in the same run"
        ),
        "demo": Entry("mimic.commands.demo", "the end-to-end demo of the three systems"),
    },
)


def build_parser(command: str | None = None, argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The full parser; only ``command``'s module is imported (it sees ``argv`` to pick plug-ins)."""
    parser = argparse.ArgumentParser(
        prog="mimic",
        description="mimic: LeRobot-style datasets, policies and record/replay for collaborative robots.",
        epilog="Run `mimic COMMAND --help` for one command.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS.names():
        entry = COMMANDS.entry(name)
        p = sub.add_parser(name, help=entry.help, description=entry.help)
        if name == command:
            module = importlib.import_module(entry.target)
            module.add_arguments(p, argv or [])
            p.set_defaults(_run=module.run)
    return parser


def check_finite(args: argparse.Namespace) -> None:
    """No option takes NaN or infinity (``float()`` parses "nan" and "inf"), no seed is negative
    (numpy refuses them deep inside a run): refuse them by name before anything runs."""
    for key, value in vars(args).items():
        if isinstance(value, float) and not math.isfinite(value):
            raise ConfigError(f"--{key.replace('_', '-')} must be a finite number, got {value}")
        if key == "seed" and isinstance(value, int) and not isinstance(value, bool) and value < 0:
            raise ConfigError(f"--seed must be a non-negative integer, got {value}")


#: local names that hold the file being written, most telling first (see :func:`_path_of`)
_PATH_NAMES = ("tmp", "path", "dst", "dest", "target", "filename", "fname", "file", "f", "fp", "where")
_PATH_ATTRS = ("path", "filename", "name", "where", "root")


def _as_path(value: Any) -> Path | None:
    if isinstance(value, Path):
        return value
    if isinstance(value, str) and os.sep in value and Path(value).parent.is_dir():
        return Path(value)
    return None


def _frames(tb: TracebackType | None) -> list[Any]:
    frames = []
    while tb is not None:
        frames.append(tb.tb_frame)
        tb = tb.tb_next
    return frames


def _path_of(exc: BaseException) -> Path | None:
    """The file a failed write was writing: the error's ``filename``, else a path-like local of the
    innermost frame that has one (a library's own error often names no file)."""
    chain, seen = [], set()
    e: BaseException | None = exc
    while e is not None and id(e) not in seen:
        seen.add(id(e))
        chain.append(e)
        e = e.__cause__ or e.__context__
    for e in reversed(chain):  # the innermost error has the frames nearest the write
        if isinstance(e, OSError) and e.filename is not None:
            return Path(str(e.filename))
        for frame in reversed(_frames(e.__traceback__)):
            local = frame.f_locals
            for name in _PATH_NAMES:
                found = _as_path(local.get(name)) or _as_path(getattr(local.get(name), "name", None))
                if found is not None:
                    return found
            for attr in _PATH_ATTRS:
                found = _as_path(getattr(local.get("self"), attr, None))
                if found is not None:
                    return found
    return None


def _write_failed(exc: BaseException) -> WriteFailedError | None:
    """``exc`` as a :class:`WriteFailedError` naming the file, when a write failed for want of room."""
    if isinstance(exc, WriteFailedError):
        return exc
    cause = disk_full_cause(exc)
    if cause is None:
        return None
    return WriteFailedError(_path_of(exc), cause.strerror or str(cause))


def _exit_now(code: int) -> None:
    """End the process at once: after a failed write every ``with`` block has closed its files
    already; the interpreter's own teardown (threads a library left, their flushes) could block."""
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(OSError, ValueError):
            stream.flush()
    os._exit(code)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    # mimic reports a failed write of a run log itself, naming the file; rerun's own lines would repeat it
    os.environ.setdefault("RUST_LOG", "warn,re_log_encoding=off,re_sdk::recording_stream=off")
    try:
        return _main(argv)
    except Exception as e:
        failed = _write_failed(e)
        if failed is None:
            raise
        _say_error(failed)
        if __name__ == "__main__" or _is_entry_point():
            _exit_now(failed.exit_code)
        return failed.exit_code


def _say_error(error: object) -> None:
    """``mimic: error: ...`` on a line of its own: a progress bar left open by the failure is closed first."""
    with contextlib.suppress(Exception):
        from tqdm import tqdm

        for bar in list(getattr(tqdm, "_instances", ())):
            bar.close()
    print(f"mimic: error: {error}", file=sys.stderr)


def _is_entry_point() -> bool:
    """Whether this process is the ``mimic`` command itself (not a test calling :func:`main`)."""
    return Path(sys.argv[0]).name in ("mimic", "__main__.py", "cli.py")


def _main(argv: list[str]) -> int:
    setup_rendering()  # before any command imports mujoco/robosuite/torchrl (they fix the GL backend)
    command = next((a for a in argv if not a.startswith("-")), None)
    try:
        parser = build_parser(command if command in COMMANDS else None, argv)
        args = parser.parse_args(argv)
        check_finite(args)
        if not getattr(args, "_run", None):
            parser.print_help()
            return 2  # no command given: usage error (help was printed)
        return int(args._run(args) or 0)
    except MimicError as e:
        if _write_failed(e) is not None:
            raise  # reported by main(), naming the file
        _say_error(e)
        return e.exit_code
    except KeyboardInterrupt:
        print("mimic: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
