"""Typed dataclass configs loaded from TOML recipes.

Every config is a frozen dataclass with one comment per field. :func:`from_dict` builds one from a
mapping and reports *every* unknown or ill-typed key in one :class:`~mimic.errors.ConfigError` that
names the file and the key; ``__post_init__`` of each config validates ranges.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import tomllib
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, ClassVar, Protocol

from mimic.errors import ConfigError


class DataclassInstance(Protocol):
    """Any dataclass (class or instance): what :func:`dataclasses.fields` accepts."""

    __dataclass_fields__: ClassVar[dict[str, dataclasses.Field[Any]]]


def _type_name(tp: Any) -> str:
    return getattr(tp, "__name__", str(tp).replace("typing.", ""))


def _check(value: Any, tp: Any) -> tuple[bool, Any]:
    """Return (ok, converted) for ``value`` against the annotation ``tp``."""
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        for arg in typing.get_args(tp):
            ok, conv = _check(value, arg)
            if ok:
                return True, conv
        return False, value
    if tp is type(None):
        return value is None, value
    if tp is Any:
        return True, value
    if tp is float:
        ok = isinstance(value, int | float) and not isinstance(value, bool)
        return ok, float(value) if ok else value
    if tp is int:
        return isinstance(value, int) and not isinstance(value, bool), value
    if tp is bool:
        return isinstance(value, bool), value
    if tp is str:
        return isinstance(value, str), value
    if tp is Path:
        return isinstance(value, str | Path), Path(value) if isinstance(value, str | Path) else value
    if origin in (tuple, list):
        args = typing.get_args(tp)
        if not isinstance(value, list | tuple):
            return False, value
        item_tp = args[0] if args else Any
        out = []
        for v in value:
            ok, conv = _check(v, item_tp)
            if not ok:
                return False, value
            out.append(conv)
        return True, tuple(out) if origin is tuple else out
    if origin is dict or tp is dict:
        return isinstance(value, dict), value
    if typing.get_origin(tp) is typing.Literal:
        return value in typing.get_args(tp), value
    return isinstance(value, tp), value


def from_dict[C: DataclassInstance](cls: type[C], data: dict[str, Any], *, source: str = "config") -> C:
    """Build the dataclass ``cls`` from ``data``; every bad key is reported at once."""
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    problems: list[str] = []
    kwargs: dict[str, Any] = {}
    for key, value in data.items():
        if key not in fields:
            problems.append(f"unknown key {key!r} (known: {', '.join(sorted(fields))})")
            continue
        tp = hints[key]
        if isinstance(tp, type) and dataclasses.is_dataclass(tp) and isinstance(value, dict):
            try:
                kwargs[key] = from_dict(tp, value, source=f"{source} [{key}]")
            except ConfigError as e:
                problems.append(str(e))
            continue
        ok, conv = _check(value, tp)
        if not ok:
            problems.append(f"key {key!r} must be {_type_name(tp)}, got {value!r}")
        elif isinstance(conv, float) and not math.isfinite(conv):  # TOML has inf and nan
            problems.append(f"key {key!r} must be a finite number, got {value!r}")
        else:
            kwargs[key] = conv
    problems += [
        f"missing key {name!r} (required)"
        for name, f in fields.items()
        if f.init
        and name not in data
        and f.default is dataclasses.MISSING
        and f.default_factory is dataclasses.MISSING
    ]
    if problems:
        raise ConfigError(f"{source}: " + "; ".join(problems))
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as e:
        raise ConfigError(f"{source}: {e}") from e


def read_toml(path: str | Path) -> dict[str, Any]:
    """Parse the TOML file ``path``; a missing file or a syntax error is a ConfigError naming it."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"config file {path} does not exist")
    try:
        return tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: not valid TOML: {e}") from e


def load_toml[C: DataclassInstance](cls: type[C], path: str | Path, *, table: str | None = None) -> C:
    """Load ``cls`` from a TOML file (optionally from one of its tables)."""
    data = read_toml(path)
    if table is not None:
        data = data.get(table, {})
    return from_dict(cls, data, source=str(path))


def load_with_overrides[C: DataclassInstance](
    cls: type[C],
    path: str | Path | None,
    overrides: Mapping[str, Any] | None = None,
    *,
    table: str | None = None,
) -> C:
    """``cls`` from the TOML file ``path`` (built-in defaults when ``None``) with ``overrides`` on top:
    ``None`` values are ignored (an option not given), nested dicts merge key by key; every key is
    checked as :func:`from_dict` does."""
    base = load_toml(cls, path, table=table) if path is not None else cls()
    over = {k: v for k, v in (overrides or {}).items() if v is not None}
    if not over:
        return base
    return from_dict(cls, _merge(to_dict(base), over), source=f"{path or 'defaults'} + options")


def _merge(base: dict[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, Mapping) and isinstance(out.get(k), dict) else v
    return out


def to_dict(cfg: DataclassInstance) -> dict[str, Any]:
    """A JSON/TOML-friendly dict of a config dataclass (Paths become strings)."""

    def conv(v: Any) -> Any:
        if isinstance(v, Path):
            return str(v)
        if isinstance(v, tuple | list):
            return [conv(x) for x in v]
        if isinstance(v, dict):
            return {k: conv(x) for k, x in v.items()}
        return v

    return {k: conv(v) for k, v in dataclasses.asdict(cfg).items()}


def _int_at_least(text: str, minimum: int, what: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}") from None
    if value < minimum:
        raise argparse.ArgumentTypeError(f"must be {what}, got {value}")
    return value


def non_negative_int(text: str) -> int:
    """An argparse type for seeds and counts that may be 0: an integer >= 0, refused by name otherwise."""
    return _int_at_least(text, 0, "a non-negative integer")


def positive_int(text: str) -> int:
    """An argparse type: an integer >= 1 (``--threads 0`` is refused, not clamped)."""
    return _int_at_least(text, 1, "an integer >= 1")


def require(cond: bool, message: str) -> None:
    """Raise ConfigError(message) unless ``cond``; used in ``__post_init__`` range checks."""
    if not cond:
        raise ConfigError(message)
