"""Checkpoints: tensors in ``model.safetensors`` + a JSON config; loading never unpickles.

``save_checkpoint(dir, type, config, tensors)`` writes ``dir/model.safetensors`` and
``dir/config.json``::

    {"type": ..., "format_version": 2, "model_sha256": ..., "config": {...}, "extra": {...}}

``load_checkpoint(dir, type, expected)`` checks the type, that ``model.safetensors`` is the file that
was saved (its SHA-256), and that every expected tensor is present with the expected shape; every
missing, extra or mis-shaped tensor is reported in one error. Checkpoints of format 1 (``"kind"``
instead of ``"type"``, no hash) are still read.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any

import numpy as np
from safetensors.numpy import load_file, save_file

from mimic.errors import CheckpointError

CONFIG_FILE = "config.json"
TENSORS_FILE = "model.safetensors"
FORMAT_VERSION = 2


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
    doc = {
        "type": kind,
        "format_version": FORMAT_VERSION,
        "model_sha256": file_sha256(out / TENSORS_FILE),
        "config": config,
        "extra": extra or {},
    }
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


def file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def check_hash(path: Path, expected: str | None) -> None:
    """Raise a :class:`CheckpointError` if ``path``'s SHA-256 is not ``expected`` (``None``: no record)."""
    if not path.is_file():
        raise CheckpointError(f"{path.parent}: {TENSORS_FILE} is missing")
    if expected is not None and file_sha256(path) != expected:
        raise CheckpointError(
            f"{path}: the file was changed after it was saved (SHA-256 differs from {CONFIG_FILE}'s "
            "model_sha256); retrain or restore it"
        )


def read_tensors(ckpt_dir: str | Path, model_sha256: str | None) -> tuple[Path, dict[str, np.ndarray]]:
    """``ckpt_dir/model.safetensors`` (path, arrays), checked against the SHA-256 recorded at save
    (``None``: a checkpoint from before hashes). Never unpickles; every failure is a
    :class:`CheckpointError` naming the file."""
    path = Path(ckpt_dir) / TENSORS_FILE
    if not path.is_file():
        raise CheckpointError(f"{ckpt_dir}: {TENSORS_FILE} is missing")
    try:
        tensors = load_file(str(path))
    except Exception as e:  # safetensors raises its own SafetensorError / OSError variants
        raise CheckpointError(f"{path}: not a readable safetensors file: {e}") from e
    check_hash(path, model_sha256)
    return path, tensors


def read_json(ckpt_dir: str | Path) -> dict[str, Any]:
    """The raw ``config.json`` object of a checkpoint folder (mimic's or LeRobot's layout)."""
    path = Path(ckpt_dir) / CONFIG_FILE
    if not path.is_file():
        raise CheckpointError(f"{ckpt_dir}: {CONFIG_FILE} is missing (not a policy checkpoint folder)")
    try:
        doc = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise CheckpointError(f"{path}: not valid JSON: {e}") from e
    if not isinstance(doc, dict):
        raise CheckpointError(f"{path}: expected a JSON object, got {type(doc).__name__}")
    return doc


def stored_type(doc: dict[str, Any]) -> str | None:
    """The policy type of a ``config.json`` object (``"type"``; format 1 called it ``"kind"``)."""
    t = doc.get("type", doc.get("kind"))
    return t if isinstance(t, str) else None


def check_type(ckpt_dir: str | Path, kinds: tuple[str, ...]) -> str:
    """The stored type of ``ckpt_dir``; a :class:`CheckpointError` naming both unless in ``kinds``."""
    kind = stored_type(read_json(ckpt_dir))
    if kind not in kinds:
        raise CheckpointError(f"{ckpt_dir}: checkpoint type is {kind!r}, expected {' or '.join(kinds)}")
    return kind


def read_config(ckpt_dir: str | Path) -> dict[str, Any]:
    """The ``config.json`` document of a mimic checkpoint folder, with its ``"type"`` key set."""
    doc = read_json(ckpt_dir)
    path = Path(ckpt_dir) / CONFIG_FILE
    kind = stored_type(doc)
    if kind is None:
        raise CheckpointError(f"{path}: key 'type' is missing")
    if "config" not in doc:
        raise CheckpointError(f"{path}: key 'config' is missing")
    return {**doc, "type": kind, "extra": doc.get("extra", {})}


def load_checkpoint(
    ckpt_dir: str | Path,
    kind: str | tuple[str, ...],
    expected_shapes: dict[str, tuple[int, ...]] | None = None,
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Load ``(config_doc, tensors)``; check kind and, if given, the exact tensor set and shapes."""
    doc = read_config(ckpt_dir)
    kinds = (kind,) if isinstance(kind, str) else kind
    if doc["type"] not in kinds:
        raise CheckpointError(
            f"{ckpt_dir}: checkpoint type is {doc['type']!r}, expected {' or '.join(kinds)}"
        )
    path, tensors = read_tensors(ckpt_dir, doc.get("model_sha256"))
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
