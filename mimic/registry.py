"""Lazy, name-based registries.

A registry maps a user-facing name to ``"module:attribute"`` and imports the module only when the
name is used, so ``mimic --help`` does not import torch or robosuite. Entries are written out in one
place per registry (no registration by import side effects); an unknown name lists the known ones.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any

from mimic.errors import UnknownNameError


@dataclass(frozen=True)
class Entry:
    target: str  # "package.module:attribute"
    help: str  # one line shown in --help listings


class Registry:
    """Names → lazily imported objects."""

    def __init__(self, what: str, entries: dict[str, Entry]) -> None:
        self.what = what
        self._entries = dict(entries)

    def names(self) -> list[str]:
        return sorted(self._entries)

    def __contains__(self, name: object) -> bool:
        return name in self._entries

    def entry(self, name: str) -> Entry:
        if name not in self._entries:
            raise UnknownNameError(self.what, name, self._entries)
        return self._entries[name]

    def load(self, name: str) -> Any:
        """Import and return the object registered as ``name``."""
        module_name, _, attr = self.entry(name).target.partition(":")
        module = importlib.import_module(module_name)
        return getattr(module, attr) if attr else module

    def describe(self) -> str:
        width = max((len(n) for n in self._entries), default=0)
        return "\n".join(f"  {n:<{width}}  {e.help}" for n, e in sorted(self._entries.items()))
