"""A tiny record kind for the dataset-layer tests: ``mimic record fake``.

Two joints follow ``q_j(t) = A sin(2π f_j t + φ_j)`` with phases drawn from the episode's rng, so
a test can regenerate exactly what an episode must hold (:func:`expected_episode`). The action
is the next target, the state ``[q, q̇]``; an optional 32x32 camera shows a bar whose position
encodes the frame. ``--sleep`` paces frames and ``--progress FILE`` appends ``"episode frame"``
lines, so that kill tests know how far a recording got.
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from mimic.config import require
from mimic.data.spec import DatasetSpec, image, joint_limits, vector
from mimic.registry import Entry, Registry

KIND = "fake"
JOINTS = ["q1", "q2"]
LIMITS = (-1.0, 1.0)  # rad, both joints
TASK = "wave both joints"


@dataclass(frozen=True)
class FakeConfig:
    """Recipe of a ``fake`` dataset (``[fake]`` table)."""

    frames: int = 12  # frames per episode
    fps: int = 10  # frames per second
    amplitude: float = 0.5  # A (rad), below the limits
    camera: bool = False  # record observation.images.cam (32x32)

    def __post_init__(self) -> None:
        require(self.frames >= 1, f"frames must be >= 1, got {self.frames}")
        require(0 < self.amplitude < 1, f"amplitude must be in (0, 1), got {self.amplitude}")


def features(camera: bool) -> dict[str, dict[str, Any]]:
    out = {
        "observation.state": vector([*JOINTS, *(f"{j}_vel" for j in JOINTS)]),
        "action": vector(JOINTS),
    }
    if camera:
        out["observation.images.cam"] = image(32, 32)
    return out


def expected_episode(cfg: FakeConfig, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """``(T, 4)`` states and ``(T, 2)`` actions of one episode drawn from ``rng``."""
    phase = rng.uniform(0, 2 * np.pi, size=2)
    freq = np.array([0.5, 0.8])
    t = np.arange(cfg.frames + 1)[:, None] / cfg.fps
    q = cfg.amplitude * np.sin(2 * np.pi * freq * t + phase)
    qd = cfg.amplitude * 2 * np.pi * freq * np.cos(2 * np.pi * freq * t + phase)
    return {
        "observation.state": np.hstack([q[:-1], qd[:-1]]).astype(np.float32),
        "action": q[1:].astype(np.float32),
    }


class FakeSource:
    def __init__(self, cfg: FakeConfig, sleep_s: float = 0.0, progress: str | None = None) -> None:
        self.cfg, self.sleep_s, self.progress = cfg, sleep_s, progress
        self._meta: dict[str, Any] = {}
        self.closed = False

    def spec(self) -> DatasetSpec:
        meta = {"joint_limits": joint_limits(JOINTS, [LIMITS[0]] * 2, [LIMITS[1]] * 2)}
        return DatasetSpec(KIND, self.cfg.fps, features(self.cfg.camera), robot="fake-arm", meta=meta)

    def episode(self, index: int, rng: np.random.Generator) -> Iterator[dict[str, Any]]:
        ep = expected_episode(self.cfg, rng)
        self._meta = {"index_seen": index, "initial_q": ep["observation.state"][0, :2]}
        for t in range(self.cfg.frames):
            if self.progress:
                with open(self.progress, "a") as f:
                    f.write(f"{index} {t}\n")
            frame = {k: v[t] for k, v in ep.items()}
            if self.cfg.camera:
                img = np.zeros((32, 32, 3), np.uint8)
                img[:, (2 * t) % 32] = 255
                frame["observation.images.cam"] = img
            frame["task"] = TASK
            if self.sleep_s:
                time.sleep(self.sleep_s)
            yield frame

    def episode_meta(self) -> dict[str, Any]:
        return dict(self._meta)

    def close(self) -> None:
        self.closed = True


Config = FakeConfig


def add_arguments(parser: argparse.ArgumentParser, argv: Sequence[str]) -> None:
    parser.add_argument("--frames", type=int, default=None, help="frames per episode")
    parser.add_argument("--camera", action="store_true", default=None, help="record a 32x32 camera")
    parser.add_argument("--sleep", type=float, default=0.0, help="seconds per frame")
    parser.add_argument("--progress", default=None, help="append 'episode frame' lines here")


def make_source(args: argparse.Namespace) -> FakeSource:
    from mimic.config import from_dict, load_toml, to_dict

    base = load_toml(FakeConfig, args.config, table=KIND) if args.config else FakeConfig()
    overrides = {k: v for k, v in {"frames": args.frames, "camera": args.camera}.items() if v is not None}
    cfg = from_dict(FakeConfig, {**to_dict(base), **overrides}, source="fake options")
    return FakeSource(cfg, args.sleep, args.progress)


def register() -> None:
    """Add ``fake`` to ``mimic.plugins.RECORD_KINDS`` (for a subprocess; tests use monkeypatch)."""
    import mimic.plugins

    mimic.plugins.RECORD_KINDS = registry_with_fake(mimic.plugins.RECORD_KINDS)


def registry_with_fake(base: Registry) -> Registry:
    entries = {n: base.entry(n) for n in base.names()}
    entries[KIND] = Entry(__name__, "test-only: two waving joints")
    return Registry(base.what, entries)


def child_main(argv: list[str]) -> None:  # pragma: no cover (runs in a forked child)
    """Run ``mimic`` with ``argv`` in a forked child and leave with its exit status."""
    from mimic.cli import main

    code = 1
    try:
        code = main(argv)
    finally:
        os._exit(code)
