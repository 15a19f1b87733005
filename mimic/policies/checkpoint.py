"""Checkpoints: tensors in ``model.safetensors`` + a JSON config; loading never unpickles.

``save_checkpoint(dir, type, config, tensors)`` writes ``dir/model.safetensors`` and
``dir/config.json`` as one folder: both go into a sibling ``.<dir>.saving-<pid>`` folder (with hard
links to every other file already in ``dir``), which then takes ``dir``'s place in one atomic
``renameat2(RENAME_EXCHANGE)``, so a kill at any moment leaves either the old or the new
checkpoint, whole. A folder left by a killed save is removed by the next save into ``dir``::

    {"type": ..., "format_version": 2, "model_sha256": ..., "config": {...}, "extra": {...}}

``load_checkpoint(dir, type, expected)`` checks the type, that ``model.safetensors`` is the file that
was saved (its SHA-256), and that every expected tensor is present with the expected shape; every
missing, extra or mis-shaped tensor is reported in one error. Checkpoints of format 1 (``"kind"``
instead of ``"type"``, no hash) are still read.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import hashlib
import json
import os
import shutil
from pathlib import Path
from typing import Any

import numpy as np
from safetensors.numpy import load_file, save_file

from mimic.data.lock import pid_alive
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
    """Write a checkpoint folder atomically as a whole (see the module docstring)."""
    given = Path(out_dir)
    out = given.resolve()  # a symlinked folder: its target is replaced, the link stays
    if out.exists() and not out.is_dir():
        raise CheckpointError(f"{given} is a file; a checkpoint is a folder (name a new or existing folder)")
    out.parent.mkdir(parents=True, exist_ok=True)
    _remove_stale_saves(out)
    tmp = out.parent / f".{out.name}.saving-{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    try:
        _write_files(tmp, kind, config, tensors, extra)
        if out.is_dir():
            _link_others(out, tmp)
            _exchange(tmp, out)  # tmp now holds the old checkpoint
            shutil.rmtree(tmp, ignore_errors=True)
        else:
            os.rename(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return given


def _write_files(
    folder: Path,
    kind: str,
    config: dict[str, Any],
    tensors: dict[str, np.ndarray],
    extra: dict[str, Any] | None,
) -> None:
    arrays = {k: np.ascontiguousarray(v) for k, v in tensors.items()}
    save_file(arrays, str(folder / TENSORS_FILE))
    os.chmod(folder / TENSORS_FILE, 0o666 & ~_umask())  # safetensors creates 0600; share it like any file
    doc = {
        "type": kind,
        "format_version": FORMAT_VERSION,
        "model_sha256": file_sha256(folder / TENSORS_FILE),
        "config": config,
        "extra": extra or {},
    }
    (folder / CONFIG_FILE).write_text(json.dumps(doc, indent=2, default=_json_default))
    for name in (TENSORS_FILE, CONFIG_FILE):
        with open(folder / name, "rb") as f:
            os.fsync(f.fileno())


def _link_others(old: Path, new: Path) -> None:
    """Hard-link every entry of ``old`` that the new checkpoint does not replace into ``new`` (files
    written beside the checkpoint, and a trainer's lock file: a link is the same inode, same lock)."""
    for entry in old.iterdir():
        if entry.name in (TENSORS_FILE, CONFIG_FILE) or entry.name.endswith(".tmp"):
            continue
        if entry.is_dir() and not entry.is_symlink():
            shutil.copytree(entry, new / entry.name, symlinks=True, copy_function=os.link)
        elif entry.is_symlink():
            os.symlink(os.readlink(entry), new / entry.name)
        else:
            os.link(entry, new / entry.name)


RENAME_EXCHANGE = 2  # linux/fs.h


def _exchange(a: Path, b: Path) -> None:
    """Swap the folders ``a`` and ``b`` in one step (Linux ``renameat2``); elsewhere two renames."""
    libc = ctypes.CDLL(ctypes.util.find_library("c") or None, use_errno=True)
    renameat2 = getattr(libc, "renameat2", None)
    if renameat2 is not None:
        at_fdcwd = -100
        if renameat2(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), RENAME_EXCHANGE) == 0:
            return
        errno = ctypes.get_errno()
        if errno not in (22, 38, 95):  # EINVAL, ENOSYS, EOPNOTSUPP: no exchange on this file system
            raise OSError(errno, f"cannot swap {a} and {b}: {os.strerror(errno)}")
    aside = b.with_name(b.name + f".old-{os.getpid()}")
    os.rename(b, aside)
    os.rename(a, b)
    os.rename(aside, a)


def _remove_stale_saves(out: Path) -> None:
    """Folders ``.<out>.saving-<pid>`` left by a save whose process is gone."""
    for folder in out.parent.glob(f".{out.name}.saving-*"):
        pid = folder.name.rsplit("-", 1)[-1]
        if pid.isdigit() and int(pid) != os.getpid() and not pid_alive(int(pid)):
            shutil.rmtree(folder, ignore_errors=True)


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
