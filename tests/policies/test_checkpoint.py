"""Checkpoints: safetensors + JSON round trip; every tensor problem reported; never unpickles."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mimic.errors import CheckpointError
from mimic.policies.checkpoint import load_checkpoint, save_checkpoint


def test_round_trip(tmp_path):
    w = np.arange(6, dtype=np.float32).reshape(2, 3)
    save_checkpoint(tmp_path, "toy", {"width": 3}, {"w": w, "b": np.zeros(3)}, extra={"loss": 0.5})
    doc, tensors = load_checkpoint(tmp_path, "toy", {"w": (2, 3), "b": (3,)})
    assert doc["config"] == {"width": 3} and doc["extra"] == {"loss": 0.5}
    np.testing.assert_array_equal(tensors["w"], w)


def test_every_tensor_problem_is_reported(tmp_path):
    save_checkpoint(tmp_path, "toy", {}, {"w": np.zeros((2, 2)), "extra": np.zeros(1)})
    with pytest.raises(CheckpointError) as exc:
        load_checkpoint(tmp_path, "toy", {"w": (2, 3), "b": (3,)})
    msg = str(exc.value)
    assert "missing tensor 'b' (expected shape [3])" in msg
    assert "unexpected tensor 'extra'" in msg
    assert "tensor 'w' has shape [2, 2], expected [2, 3]" in msg


def test_wrong_kind_and_missing_files(tmp_path):
    with pytest.raises(CheckpointError, match=r"config\.json is missing"):
        load_checkpoint(tmp_path, "toy")
    save_checkpoint(tmp_path, "toy", {}, {"w": np.zeros(1)})
    with pytest.raises(CheckpointError, match="checkpoint type is 'toy', expected mlp"):
        load_checkpoint(tmp_path, "mlp")
    (tmp_path / "config.json").write_text("{not json")
    with pytest.raises(CheckpointError, match="not valid JSON"):
        load_checkpoint(tmp_path, "toy")


def test_a_pickle_file_is_not_loaded(tmp_path):
    import pickle

    save_checkpoint(tmp_path, "toy", {}, {"w": np.zeros(1)})
    (tmp_path / "model.safetensors").write_bytes(pickle.dumps({"w": np.zeros(1)}))
    with pytest.raises(CheckpointError, match="not a readable safetensors file"):
        load_checkpoint(tmp_path, "toy")
    assert json.loads((tmp_path / "config.json").read_text())["type"] == "toy"


def test_checkpoint_files_follow_the_umask(tmp_path):
    """Checkpoints were written 0600 (safetensors' temp-file mode); they follow the umask like other files."""
    import os
    import stat

    old = os.umask(0o022)
    try:
        out = save_checkpoint(tmp_path / "ck", "k", {"a": 1}, {"w": np.zeros((2, 2), np.float32)})
    finally:
        os.umask(old)
    modes = {p.name: stat.S_IMODE(p.stat().st_mode) for p in out.iterdir()}
    assert modes == {"model.safetensors": 0o644, "config.json": 0o644}
