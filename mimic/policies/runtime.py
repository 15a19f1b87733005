"""The runtime every ``mimic train <policy>`` plug-in shares.

A train plug-in supplies its config class, the command-line overrides of its recipe and its fit;
this module owns the rest, once:

* ``--threads`` (:func:`add_threads_argument`, :func:`set_threads`);
* ``--config`` recipe + CLI overrides → the typed config (:func:`load_recipe`; unknown keys are an
  error, nested tables merge key by key);
* ``--out`` and its default ``policies/<kind>`` (:func:`add_out_argument`);
* the run log ``recordings/<time>-train-<kind>/`` (:func:`train_log`) and what a finished run
  records: the checkpoint written through the policy contract, its outputs and the summary
  (:func:`finish`);
* the one summary line ``train <kind>: ... -> OUT; run log DIR`` (:func:`summary_line`).
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch

from mimic.config import DataclassInstance, load_with_overrides, positive_int
from mimic.policies.base import Policy
from mimic.resources import origin, resource_path
from mimic.runlog import RunLog

POLICIES_DIR = Path("policies")  # checkpoints (git-ignored) and recipes of the repository layout


def add_threads_argument(parser: argparse.ArgumentParser, default: int = 1) -> None:
    parser.add_argument(
        "--threads",
        type=positive_int,
        default=default,
        help=f"torch CPU threads (default {default}: small nets train fastest on one; more only add contention)",
    )


def set_threads(n: int) -> None:
    torch.set_num_threads(max(1, int(n)))


def default_out(kind: str) -> Path:
    """Where ``mimic train <kind>`` writes its checkpoint without ``--out``."""
    return POLICIES_DIR / kind


def add_out_argument(parser: argparse.ArgumentParser, kind: str) -> None:
    parser.add_argument(
        "--out", type=Path, default=default_out(kind), help=f"checkpoint folder (default {default_out(kind)})"
    )


def add_config_argument(
    parser: argparse.ArgumentParser, default: str | Path | None = None, table: str | None = None
) -> None:
    where = f" with a [{table}] table" if table else ""
    dflt = f" (default {default} when it exists)" if default else ""
    parser.add_argument("--config", type=Path, default=None, help=f"TOML hyper-parameters{where}{dflt}")


def recipe_file(path: Path | None, default: str | Path | None = None) -> Path | None:
    """The recipe to read: the user's ``path`` (it must exist), else ``default`` — a recipe shipped
    with mimic by name (``"policies/tcn.toml"``, found by :mod:`mimic.resources`, never relative to
    the working directory) or a file that is used if it exists — else ``None`` (built-in defaults)."""
    if path is not None:
        return resource_path(str(default), path) if isinstance(default, str) else Path(path)
    if isinstance(default, str):
        return resource_path(default)
    return default if default is not None and default.is_file() else None


def load_recipe[C: DataclassInstance](
    cls: type[C],
    path: Path | None,
    overrides: Mapping[str, Any] | None = None,
    *,
    table: str | None = None,
    default: str | Path | None = None,
) -> C:
    """The config ``cls`` from the recipe :func:`recipe_file` picks, with ``overrides`` (``None``
    values are ignored; nested dicts merge)."""
    return load_with_overrides(cls, recipe_file(path, default), overrides, table=table)


def train_log(kind: str, config: Any, seed: int | None = None, recipe: Path | None = None) -> RunLog:
    """The run log of ``mimic train <kind>``; ``recipe`` (the file the config came from) is listed
    in its inputs, saying whether it is mimic's default or the user's own."""
    log = RunLog(f"train-{kind}", config=config, seed=seed)
    if recipe is not None:
        log.add_input(recipe, f"{kind} hyper-parameters ({origin(recipe)})")
    return log


def finish(log: RunLog, policy: Policy, out: Path, description: str, **summary: Any) -> Path:
    """Write ``policy`` to ``out`` and record it and the summary in the run log."""
    written = policy.save_pretrained(out)
    log.add_output(written, description)
    log.summary(**summary)
    return Path(written)


def summary_line(kind: str, text: str, out: Path, log: RunLog) -> str:
    """The one line a train command prints at the end."""
    return f"train {kind}: {text} -> {out}; run log {log.dir}"
