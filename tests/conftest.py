"""Test-wide setup: CPU rendering, a private recordings folder, the `slow` marker."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "osmesa")
os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("HF_DATASETS_OFFLINE", "1")

import pytest


@pytest.fixture(autouse=True)
def _recordings(tmp_path, monkeypatch):
    """Every test writes its run logs under its own tmp folder."""
    monkeypatch.setenv("MIMIC_RECORDINGS", str(tmp_path / "recordings"))
