"""`mimic teleop`: closed-loop simulated teleoperation; the second word picks the plug-in (see `mimic.plugins.TELEOP_TASKS`)."""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from mimic.commands.plugins import add_plugin_subparsers, run_plugin
from mimic.plugins import TELEOP_TASKS


def add_arguments(parser: argparse.ArgumentParser, argv: Sequence[str]) -> None:
    add_plugin_subparsers(parser, TELEOP_TASKS, "task", argv)


def run(args: argparse.Namespace) -> int:
    return run_plugin(args)
