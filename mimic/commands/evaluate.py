"""`mimic eval`: evaluate and write the report; the second word picks the plug-in (see `mimic.plugins.EVALUATORS`)."""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from mimic.commands.plugins import add_plugin_subparsers, run_plugin
from mimic.plugins import EVALUATORS


def add_arguments(parser: argparse.ArgumentParser, argv: Sequence[str]) -> None:
    add_plugin_subparsers(parser, EVALUATORS, "evaluation", argv)


def run(args: argparse.Namespace) -> int:
    return run_plugin(args)
