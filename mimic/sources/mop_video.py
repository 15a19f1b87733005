"""``mimic record mop-video --raw DIR``: raw two-camera footage of simulated people mopping (thesis §4.3.2).

Per take, two cameras film the same scene — a static third-person camera on a bench and a
head-strap first-person camera — and each writes its own mp4, as GoPros do: each camera starts at
its own random time (0-2 s before the clapper), stops at its own time, and has its own colour gain
and sensor noise. Each take begins with an off-screen helper bringing a blue sheet into view and
taking it back out (the clapper of thesis Fig. 15); the demonstrator then performs one of the four
motions (:mod:`mimic.sources.mop_motions`) inside the yellow 3 ft × 4 ft box.

Output layout (one folder per take)::

    DIR/d03_scrub_t1/third_person.mp4   first_person.mp4
                     take.json    what a person would note: demonstrator, motion, take, fps
                     truth.json   EVALUATION ONLY: camera start times, the clapper's frame in each
                                  video, the mop head's true position at every frame of each video

Population (``scale``): 15 demonstrators × 4 motions × 2 takes as in the thesis by default; the
heights (1.55-1.92 m), clothing (no blue or yellow: those colours are the sheet's and the tape's),
handedness, speed and stroke length are drawn per demonstrator from ``--seed``.
"""

from __future__ import annotations

import argparse
import json
import time
import tomllib
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mimic.config import from_dict, require, to_dict
from mimic.data.kinds.mop import (
    MOTIONS,
    SPEED_RANGE_M_S,
    STROKE_RANGE_M,
    MopPath,
    Style,
    make_path,
    style_for,
)
from mimic.errors import ConfigError
from mimic.robots.render_env import setup_rendering
from mimic.runlog import RunLog
from mimic.sources.mop_human import Demonstrator, HumanPoser, scene_xml, sheet_position
from mimic.vision.video import Mp4Writer

CAMERAS = ("third_person", "first_person")
SHIRTS = [
    (0.75, 0.12, 0.10),
    (0.15, 0.55, 0.20),
    (0.55, 0.55, 0.55),
    (0.92, 0.92, 0.90),
    (0.10, 0.10, 0.10),
    (0.90, 0.45, 0.10),
    (0.50, 0.10, 0.18),
    (0.45, 0.30, 0.20),
    (0.85, 0.55, 0.60),
    (0.35, 0.45, 0.15),
]
TROUSERS = [
    (0.12, 0.12, 0.14),
    (0.35, 0.28, 0.20),
    (0.45, 0.45, 0.45),
    (0.25, 0.20, 0.15),
    (0.55, 0.50, 0.40),
]
SKIN = [(0.95, 0.80, 0.68), (0.85, 0.65, 0.50), (0.65, 0.45, 0.32), (0.45, 0.30, 0.20)]


@dataclass(frozen=True)
class MopVideoConfig:
    """Recipe of the raw mop footage (``datasets/mop-video.toml``, table ``[mop-video]``)."""

    demonstrators: int = 15  # people (thesis: 15)
    motions: list[str] = field(default_factory=lambda: list(MOTIONS))  # subset of the four motions
    takes: int = 2  # takes per person and motion (thesis: 2)
    fps: int = 30  # camera frame rate (thesis GoPros: 60; 30 halves the CPU rendering)
    width: int = 256  # raw video size (thesis: 1080p, reduced; small for CPU rendering)
    height: int = 192
    max_start_offset_s: float = 2.0  # each camera starts up to this long before the clapper
    noise_std: float = 3.0  # sensor noise (grey levels, Gaussian)
    repeats: int = 0  # pattern repeats per take (0: the motion's own, 3 for sawtooth/scrub, 2 for the turns)

    def __post_init__(self) -> None:
        require(self.demonstrators >= 1, f"demonstrators must be >= 1, got {self.demonstrators}")
        bad = [m for m in self.motions if m not in MOTIONS]
        require(
            not bad and bool(self.motions),
            f"motions must be a non-empty subset of {list(MOTIONS)}, got {self.motions}",
        )
        require(self.takes >= 1, f"takes must be >= 1, got {self.takes}")
        require(10 <= self.fps <= 120, f"fps must be in 10..120, got {self.fps}")
        require(
            64 <= self.width <= 640 and 48 <= self.height <= 480,
            f"video size must be within 64x48..640x480, got {self.width}x{self.height}",
        )
        require(
            0.2 <= self.max_start_offset_s <= 10,
            f"max_start_offset_s must be in 0.2..10, got {self.max_start_offset_s}",
        )
        require(self.noise_std >= 0, f"noise_std must be >= 0, got {self.noise_std}")
        require(0 <= self.repeats <= 10, f"repeats must be in 0..10, got {self.repeats}")


def sample_demonstrators(n: int, rng: np.random.Generator) -> list[Demonstrator]:
    """``n`` distinct people (heights from a 1.55-1.92 m range, clothes from the palettes)."""
    people = []
    for i in range(n):
        people.append(
            Demonstrator(
                ident=i,
                height_m=float(rng.uniform(1.55, 1.92)),
                shirt_rgb=SHIRTS[int(rng.integers(len(SHIRTS)))],
                trousers_rgb=TROUSERS[int(rng.integers(len(TROUSERS)))],
                skin_rgb=SKIN[int(rng.integers(len(SKIN)))],
                right_handed=bool(rng.random() < 0.85),
                speed_m_s=float(rng.uniform(*SPEED_RANGE_M_S)),
                stroke_m=float(rng.uniform(*STROKE_RANGE_M)),
            )
        )
    return people


def take_style(person: Demonstrator, motion: str, rng: np.random.Generator, repeats: int = 0) -> Style:
    """A take's style: the person's speed and stroke with take-to-take variation (±8 %)."""
    return style_for(person.speed_m_s, person.stroke_m, motion, rng, repeats)


@dataclass(frozen=True)
class _TakeTiming:
    """When a take's events happen (world s): the clapper sheet's reversal, the motion's start, the end."""

    half_s: float  # sheet in (and out) time
    t_rev: float
    t_start: float
    t_end: float
    phase: float  # the sheet's wobble phase


def _take_timing(path: MopPath, cfg: MopVideoConfig, rng: np.random.Generator) -> _TakeTiming:
    half_s = float(rng.uniform(0.55, 0.85))
    t_rev = cfg.max_start_offset_s + 0.3 + half_s  # every camera is running before the sheet comes in
    t_start = t_rev + half_s + float(rng.uniform(0.3, 0.7))
    return _TakeTiming(half_s, t_rev, t_start, t_start + path.duration_s + 0.5, 0.0)


def _record_camera(
    cam: str, scene: tuple[Any, Any, Any], person: Demonstrator, path: MopPath, timing: _TakeTiming,
    cfg: MopVideoConfig, out: Path, rng: np.random.Generator,
) -> dict[str, Any]:  # fmt: skip
    """Render and write one camera's video of the take; returns its truth entry."""
    import mujoco

    model, data, renderer = scene
    t0 = cfg.max_start_offset_s - float(rng.uniform(0.0, cfg.max_start_offset_s))  # camera start (world s)
    n = int((timing.t_end + float(rng.uniform(0.2, 1.2)) - t0) * cfg.fps)
    gain = rng.uniform(0.93, 1.07, 3)
    noise = rng.normal(0.0, cfg.noise_std, (8, cfg.height, cfg.width, 3)).astype(np.float32)  # a bank
    poser = HumanPoser(model, data, person, np.random.default_rng(rng.integers(1 << 31)))
    heads = []
    with Mp4Writer(out / f"{cam}.mp4", cfg.fps, cfg.width, cfg.height) as w:
        for k in range(n):
            t = t0 + k / cfg.fps
            uv = path.position(t - timing.t_start)
            poser.pose(uv, sheet_position(t, timing.t_rev, timing.half_s, timing.phase), 1.0 / cfg.fps)
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=cam)
            img = renderer.render().astype(np.float32) * gain
            img += noise[int(rng.integers(len(noise)))]
            w.write(np.clip(img, 0, 255).astype(np.uint8))
            heads.append([float(uv[0]), float(uv[1]), 0.0])
    return {"start_s": t0, "n_frames": n, "clapper_frame": round((timing.t_rev - t0) * cfg.fps),
            "mop_head_box_m": np.round(np.array(heads), 5).tolist()}  # fmt: skip


def record_take(
    person: Demonstrator, motion: str, take: int, cfg: MopVideoConfig, out: Path, rng: np.random.Generator
) -> dict[str, Any]:
    """Render and write one take (two mp4 files, take.json, truth.json); return the truth document."""
    import dataclasses

    import mujoco

    path = make_path(motion, take_style(person, motion, rng, cfg.repeats))
    timing = _take_timing(path, cfg, rng)
    model = mujoco.MjModel.from_xml_string(scene_xml(person))  # the one lab room (robots/scene/mop_room.xml)
    data = mujoco.MjData(model)
    renderer = mujoco.Renderer(model, height=cfg.height, width=cfg.width)
    out.mkdir(parents=True, exist_ok=True)
    truth: dict[str, Any] = {"evaluation_only": True, "fps": cfg.fps, "t_clapper_s": timing.t_rev,
                             "t_motion_start_s": timing.t_start, "cameras": {}}  # fmt: skip
    timing = dataclasses.replace(timing, phase=float(rng.uniform(0, 6.28)))
    for cam in CAMERAS:
        truth["cameras"][cam] = _record_camera(
            cam, (model, data, renderer), person, path, timing, cfg, out, rng
        )
    renderer.close()
    meta = {"demonstrator": person.ident, "motion": motion, "take": take, "fps": cfg.fps,
            "cameras": {c: f"{c}.mp4" for c in CAMERAS},
            "person": {k: v for k, v in asdict(person).items() if k != "ident"}}  # fmt: skip
    (out / "take.json").write_text(json.dumps(meta, indent=1))
    (out / "truth.json").write_text(json.dumps(truth))
    return truth


def take_id(person: int, motion: str, take: int) -> str:
    return f"d{person:02d}_{motion}_t{take}"


# -- CLI (a record kind that writes raw footage, not a dataset) ------------------------------


def add_arguments(parser: argparse.ArgumentParser | Any, argv: Sequence[str]) -> None:
    parser.add_argument(
        "--raw",
        type=Path,
        required=True,
        metavar="DIR",
        help="folder for the raw footage (one sub-folder per take)",
    )
    parser.add_argument(
        "--demonstrators", type=int, default=None, help="number of people (default: recipe / 15)"
    )
    parser.add_argument("--motions", default=None, help="comma-separated subset of " + ",".join(MOTIONS))
    parser.add_argument("--takes", type=int, default=None, help="takes per person and motion (default 2)")


def load_config(args: argparse.Namespace) -> MopVideoConfig:
    data: dict[str, Any] = {}
    if getattr(args, "config", None):
        try:
            doc = tomllib.loads(Path(args.config).read_text())
        except (OSError, tomllib.TOMLDecodeError) as e:
            raise ConfigError(f"{args.config}: cannot read the recipe: {e}") from e
        data = dict(doc.get("mop-video", {}))
        if not data:
            raise ConfigError(f"{args.config}: no [mop-video] table")
    for key in ("demonstrators", "takes"):
        if getattr(args, key, None) is not None:
            data[key] = getattr(args, key)
    if getattr(args, "motions", None):
        data["motions"] = [m.strip() for m in args.motions.split(",") if m.strip()]
    return from_dict(MopVideoConfig, data, source=str(getattr(args, "config", None) or "mop-video options"))


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    setup_rendering()
    cfg = load_config(args)
    seed = int(getattr(args, "seed", 0) or 0)
    rng = np.random.default_rng([seed, 5])
    people = sample_demonstrators(cfg.demonstrators, rng)
    jobs = [(p, m, k) for p in people for m in cfg.motions for k in range(1, cfg.takes + 1)]
    t_wall = time.monotonic()
    frames = 0
    with RunLog("record-mop-video", config=to_dict(cfg), seed=seed) as log:
        for i, (p, m, k) in enumerate(tqdm(jobs, unit="take", desc="mop footage", dynamic_ncols=True)):
            folder = args.raw / take_id(p.ident, m, k)
            truth = record_take(
                p, m, k, cfg, folder, np.random.default_rng([seed, p.ident, MOTIONS.index(m), k])
            )
            n = sum(c["n_frames"] for c in truth["cameras"].values())
            frames += n
            log.set_time(frame=i)
            log.scalars(
                "record/clapper_frame", {c: float(v["clapper_frame"]) for c, v in truth["cameras"].items()}
            )
        dt = time.monotonic() - t_wall
        log.summary(takes=len(jobs), frames=frames, seconds=round(dt, 2), frames_per_s=frames / dt)
        log.add_output(args.raw, "raw two-camera mop footage (mp4 per camera per take)")
    print(
        f"wrote {len(jobs)} take(s), {frames} frames in {dt:.1f} s ({frames / dt:.0f} frames/s) -> {args.raw}; run log {log.dir}"
    )
    return 0
