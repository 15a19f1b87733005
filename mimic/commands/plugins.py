"""Commands whose second word picks a plug-in (``mimic train NAME``, ``mimic eval NAME``, ...).

A plug-in module provides ``add_arguments(parser)`` and ``run(args) -> int`` like a command.
Only the chosen plug-in is imported.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Sequence

from mimic.registry import Registry


def add_plugin_subparsers(
    parser: argparse.ArgumentParser, registry: Registry, dest: str, argv: Sequence[str]
) -> None:
    """Add one sub-parser per registry name; import only the one named in ``argv``."""
    words = [a for a in argv if not a.startswith("-")]
    chosen = next((w for w in words[1:] if w in registry), None)
    sub = parser.add_subparsers(dest=dest, metavar=dest.upper(), required=True)
    for name in registry.names():
        p = sub.add_parser(name, help=registry.entry(name).help, description=registry.entry(name).help)
        if name == chosen:
            module = registry.load(name)
            module.add_arguments(p, argv)
            p.set_defaults(_plugin_run=module.run)


def run_plugin(args: argparse.Namespace) -> int:
    run: Callable[[argparse.Namespace], int] | None = getattr(args, "_plugin_run", None)
    if run is None:  # argparse already rejected unknown names; nothing chosen means --help
        return 2
    return int(run(args) or 0)
