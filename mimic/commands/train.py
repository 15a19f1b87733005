"""`mimic train`: train a policy or model; the second word picks the plug-in (see `mimic.plugins.TRAINERS`)."""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from mimic.commands.plugins import add_plugin_subparsers, run_plugin
from mimic.plugins import TRAINERS


def add_arguments(parser: argparse.ArgumentParser, argv: Sequence[str]) -> None:
    add_plugin_subparsers(parser, TRAINERS, "policy", argv)


def run(args: argparse.Namespace) -> int:
    return run_plugin(args)
