"""The ``mimic`` command: thin subcommands that call library functions.

Each top-level command lives in ``mimic/commands/<name>.py`` and each plug-in (a dataset kind to
record, a policy to train or evaluate, a format to import, a teleop task) in the module its registry
names. A command module provides ``add_arguments(parser, argv)`` and ``run(args) -> int``; only the module
of the command being run is imported, so ``mimic --help`` is instant.
"""

from __future__ import annotations

import argparse
import importlib
import math
import sys

from mimic.errors import ConfigError, MimicError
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


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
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
        print(f"mimic: error: {e}", file=sys.stderr)
        return e.exit_code
    except KeyboardInterrupt:
        print("mimic: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
