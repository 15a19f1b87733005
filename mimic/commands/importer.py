"""`mimic import`: import data; the second word picks the plug-in (see `mimic.plugins.IMPORTERS`)."""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from mimic.commands.plugins import add_plugin_subparsers, run_plugin
from mimic.plugins import IMPORTERS


def add_arguments(parser: argparse.ArgumentParser, argv: Sequence[str]) -> None:
    add_plugin_subparsers(parser, IMPORTERS, "importer", argv)


def run(args: argparse.Namespace) -> int:
    return run_plugin(args)
