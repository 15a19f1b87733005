"""Checkpoints: tensors in ``model.safetensors`` + a JSON config; loading never unpickles.

``save_checkpoint(dir, kind, config, tensors)`` writes ``dir/model.safetensors`` and
``dir/config.json`` (``{"kind": ..., "format_version": 1, "config": {...}, "extra": {...}}``).
``load_checkpoint(dir, kind, expected)`` checks the kind and that every expected tensor is present
with the expected shape, and reports every missing, extra or mis-shaped tensor in one error.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np
from safetensors.numpy import load_file, save_file

from mimic.errors import CheckpointError

CONFIG_FILE = "config.json"
TENSORS_FILE = "model.safetensors"
FORMAT_VERSION = 1


def save_checkpoint(
    out_dir: str | Path,
    kind: str,
    config: dict[str, Any],
    tensors: dict[str, np.ndarray],
    extra: dict[str, Any] | None = None,
) -> Path:
    """Write a checkpoint atomically (tensors first, then the config that makes it valid)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    arrays = {k: np.ascontiguousarray(v) for k, v in tensors.items()}
    tmp = out / (TENSORS_FILE + ".tmp")
    save_file(arrays, str(tmp))
    os.chmod(tmp, 0o666 & ~_umask())  # safetensors creates 0600; a checkpoint is shared like any file
    os.replace(tmp, out / TENSORS_FILE)
    doc = {"kind": kind, "format_version": FORMAT_VERSION, "config": config, "extra": extra or {}}
    tmp = out / (CONFIG_FILE + ".tmp")
    tmp.write_text(json.dumps(doc, indent=2, default=_json_default))
    os.replace(tmp, out / CONFIG_FILE)
    return out


def _umask() -> int:
    """The process's umask (Linux reports it in /proc; elsewhere reading it means setting it back)."""
    status = Path("/proc/self/status")
    if status.is_file():
        for line in status.read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    mask = os.umask(0)
    os.umask(mask)
    return mask


def read_config(ckpt_dir: str | Path) -> dict[str, Any]:
    """The ``config.json`` document of a checkpoint folder."""
    path = Path(ckpt_dir) / CONFIG_FILE
    if not path.is_file():
        raise CheckpointError(f"{ckpt_dir}: {CONFIG_FILE} is missing (not a mimic checkpoint folder)")
    try:
        doc = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise CheckpointError(f"{path}: not valid JSON: {e}") from e
    for key in ("kind", "config"):
        if key not in doc:
            raise CheckpointError(f"{path}: key {key!r} is missing")
    return doc


def load_checkpoint(
    ckpt_dir: str | Path,
    kind: str | tuple[str, ...],
    expected_shapes: dict[str, tuple[int, ...]] | None = None,
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Load ``(config_doc, tensors)``; check kind and, if given, the exact tensor set and shapes."""
    doc = read_config(ckpt_dir)
    kinds = (kind,) if isinstance(kind, str) else kind
    if doc["kind"] not in kinds:
        raise CheckpointError(
            f"{ckpt_dir}: checkpoint kind is {doc['kind']!r}, expected {' or '.join(kinds)}"
        )
    path = Path(ckpt_dir) / TENSORS_FILE
    if not path.is_file():
        raise CheckpointError(f"{ckpt_dir}: {TENSORS_FILE} is missing")
    try:
        tensors = load_file(str(path))
    except Exception as e:  # safetensors raises its own SafetensorError / OSError variants
        raise CheckpointError(f"{path}: not a readable safetensors file: {e}") from e
    if expected_shapes is not None:
        check_tensors(path, tensors, expected_shapes)
    return doc, tensors


def check_tensors(path: object, tensors: dict[str, np.ndarray], expected: dict[str, tuple[int, ...]]) -> None:
    """Raise one CheckpointError listing every missing, unexpected or mis-shaped tensor."""
    problems = [
        f"missing tensor {k!r} (expected shape {list(s)})" for k, s in expected.items() if k not in tensors
    ]
    problems += [f"unexpected tensor {k!r}" for k in tensors if k not in expected]
    problems += [
        f"tensor {k!r} has shape {list(tensors[k].shape)}, expected {list(s)}"
        for k, s in expected.items()
        if k in tensors and tuple(tensors[k].shape) != tuple(s)
    ]
    if problems:
        raise CheckpointError(f"{path}: " + "; ".join(problems))


def _json_default(o: Any) -> Any:
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")
