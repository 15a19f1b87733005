"""Foundation benchmarks: replay, rendering, recorder and run-log speed, each against a baseline
measured in the same call on the same machine.

| row | value | baseline | target |
|---|---|---|---|
| kinematic replay | ``set_joint_positions`` + both hand poses, frames/s | bare ``qpos`` write + ``mj_forward`` | ≥ 5,000 frames/s |
| dynamic replay | ``apply_joint_targets`` (25 substeps + computed torque), steps/s | robosuite ``env.step`` on the same Baxter world (OSC, 20 Hz) | ≥ 200 steps/s (10× real time) |
| render 128x128 | adapter "fast" renderer, fps | robosuite's ``sim.render`` with its default settings | ≥ 100 fps |
| recorder | ``Recorder.add_frame`` + ``save_episode``, frames/s | raw ``LeRobotDataset`` with the same encoder settings | overhead ≤ 10 % (≤ 1.1x its time) |
| save_episode | one 15 s episode, two 128x128 cameras, s | raw ``save_episode`` + ``finalize`` | ≤ 1 s |
| run-log overhead | % of a paced 100 Hz loop's period (``mimic.runlog.bench``) | the same loop without logging | ≤ 1 % idle, ≤ 2 % at load 3 |
"""

from __future__ import annotations

import shutil
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from mimic.bench import BenchRow
from mimic.data.io import quiet_ffmpeg
from mimic.data.recorder import Recorder, encoder_config
from mimic.robots.baxter import BaxterAdapter
from mimic.robots.render_env import setup_rendering
from mimic.robots.replay import replay_kinematic
from mimic.runlog.bench import describe, measure_runlog_overhead
from mimic.sources.baxter_motion import BaxterMotionConfig, BaxterMotionSource

SUITE = "foundation"
CAMERAS = ("frontview", "birdview")


def _rate(fn: Callable[[], object], n: int, repeats: int = 3) -> float:
    """Calls per second of ``fn``: the best of ``repeats`` runs of ``n // repeats`` calls (after a
    warm-up call). Best-of-N is the figure least disturbed by other processes on a shared machine.
    """
    fn()
    per = max(1, n // repeats)
    best = 0.0
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(per):
            fn()
        best = max(best, per / (time.perf_counter() - t0))
    return best


def _row(
    name: str,
    value: float,
    unit: str,
    baseline_name: str,
    baseline: float | None,
    target: str,
    met: bool,
    note: str = "",
) -> BenchRow:
    return BenchRow(SUITE, name, value, unit, baseline_name, baseline, target, met, note)


def bench_kinematic(adapter: Any, n: int) -> BenchRow:
    import mujoco

    lo, hi = adapter.joint_limits()
    q = np.random.default_rng(0).uniform(lo, hi, (n, lo.size))
    m, d = adapter.model, adapter.data

    def bare() -> None:
        for q_t in q:
            d.qpos[adapter._qadr] = q_t
            mujoco.mj_forward(m, d)

    fps = n * _rate(lambda: replay_kinematic(adapter, q, ("right", "left")), 3)
    base = n * _rate(bare, 3)
    return _row(
        "kinematic replay",
        fps,
        "frames/s",
        "bare mj_forward loop",
        base,
        ">= 5000 frames/s",
        fps >= 5000,
        "mimic.robots.replay.replay_kinematic: set qpos + mj_kinematics + both hand poses, no logging",
    )


def _robosuite_env() -> Any:
    """robosuite's own environment on the adapter's model: Baxter without grippers, empty arena.

    robosuite ships no empty-arena Baxter task, so this is the smallest ``TwoArmEnv`` that
    composes the same ``ManipulationTask`` as :func:`mimic.robots.baxter_scene.compile_scene`
    (robosuite's default OSC controllers, its observables, 20 Hz).
    """
    from robosuite.environments.manipulation.two_arm_env import TwoArmEnv
    from robosuite.models.arenas import EmptyArena
    from robosuite.models.tasks import ManipulationTask

    class MimicBenchEmptyBaxter(TwoArmEnv):
        def reward(self, action: Any = None) -> float:
            return 0.0

        def _check_success(self) -> bool:
            return False

        def _load_model(self) -> None:
            super()._load_model()
            model = self.robots[0].robot_model
            model.set_base_xpos(model.base_xpos_offset["empty"])
            arena = EmptyArena()
            arena.set_origin([0, 0, 0])
            self.model = ManipulationTask(mujoco_arena=arena, mujoco_robots=[model])

    return MimicBenchEmptyBaxter(
        robots="Baxter",
        env_configuration="single-robot",
        gripper_types=None,
        has_renderer=False,
        has_offscreen_renderer=True,
        use_camera_obs=False,
        control_freq=20,
        ignore_done=True,
    )


def bench_dynamic(adapter: Any, env: Any, n: int) -> BenchRow:
    adapter.reset(0)
    q = adapter.joint_positions()
    steps = _rate(lambda: adapter.apply_joint_targets(q), n)
    env.reset()
    zero = np.zeros(env.action_dim)
    base = _rate(lambda: env.step(zero), max(5, n // 10))
    rt = steps / adapter.control_freq_hz
    return _row(
        "dynamic replay",
        steps,
        "steps/s",
        "robosuite env.step, same Baxter world (OSC)",
        base,
        ">= 200 steps/s (10x real time at 20 Hz)",
        steps >= 200,
        f"{rt:.1f}x real time vs robosuite {base / adapter.control_freq_hz:.2f}x",
    )


def bench_render(adapter: Any, env: Any, n: int) -> BenchRow:
    adapter.reset(0)
    fps = _rate(lambda: adapter.render("frontview", 128, 128), n)
    base = _rate(lambda: env.sim.render(width=128, height=128, camera_name="frontview"), max(3, n // 20))
    return _row(
        "offscreen render 128x128",
        fps,
        "fps",
        "robosuite default render settings",
        base,
        ">= 100 fps",
        fps >= 100,
        "fast mode: geom groups 0+2, no shadows/multisampling/reflections (osmesa)",
    )


def _frames(seconds: float) -> tuple[Any, list[dict[str, Any]]]:

    src = BaxterMotionSource(BaxterMotionConfig(episode_s=seconds, cameras=CAMERAS))
    frames = list(src.episode(0, np.random.default_rng(0)))
    meta = src.episode_meta()
    spec = src.spec()
    src.close()
    return (spec, meta), frames


def _raw_lerobot(root: Path, spec: Any, frames: list[dict[str, Any]]) -> tuple[float, float, float]:
    """Plain lerobot with the recorder's writer settings (h264 and its preset, streaming encoding,
    queue, quiet FFmpeg), none of the recorder's own work (checkpoints, checksums, sampled video stats)."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    quiet_ffmpeg()
    ds = LeRobotDataset.create(
        "local/raw",
        fps=spec.fps,
        features=spec.features,
        root=root,
        robot_type=spec.robot,
        use_videos=True,
        rgb_encoder=encoder_config(),
        metadata_buffer_size=1,
        streaming_encoding=True,
        encoder_queue_maxsize=1024,
    )
    t0 = time.perf_counter()
    for f in frames:
        ds.add_frame(dict(f))
    t1, c1 = time.perf_counter(), time.process_time()
    ds.save_episode()
    ds.finalize()
    return time.perf_counter() - t0, time.perf_counter() - t1, time.process_time() - c1


def _mimic_recorder(
    root: Path, spec: Any, meta: dict[str, Any], frames: list[dict[str, Any]]
) -> tuple[float, float, float]:
    """(total s, save_episode s, save_episode CPU s of all threads) of the recorder."""

    with Recorder(root, spec) as rec:
        t0 = time.perf_counter()
        for f in frames:
            rec.add_frame(dict(f))
        t1, c1 = time.perf_counter(), time.process_time()
        rec.save_episode(meta)
        t2, c2 = time.perf_counter(), time.process_time()
    return t2 - t0, t2 - t1, c2 - c1


def bench_recorder(quick: bool) -> list[BenchRow]:
    seconds = 5.0 if quick else 15.0
    (spec, meta), frames = _frames(seconds)
    tmp = Path(tempfile.mkdtemp(prefix="mimic-bench-"))
    try:  # warm-up of both paths first (imports, encoder start-up), then the measured runs
        _raw_lerobot(tmp / "raw-warm", spec, frames[:10])
        _mimic_recorder(tmp / "rec-warm", spec, meta, frames[:10])
        runs = [
            (
                _raw_lerobot(tmp / f"raw{i}", spec, frames),
                _mimic_recorder(tmp / f"rec{i}", spec, meta, frames),
            )
            for i in range(1 if quick else 2)
        ]  # alternating, best of each (least disturbed)
        t_raw, t_raw_save, c_raw_save = (min(r[0][k] for r in runs) for k in range(3))
        t_rec, t_save, c_save = (min(r[1][k] for r in runs) for k in range(3))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)

    n = len(frames)
    overhead = 100.0 * (t_rec - t_raw) / t_raw
    return [
        _row(
            "recorder",
            n / t_rec,
            "frames/s",
            "raw LeRobotDataset add_frame/save_episode",
            n / t_raw,
            "overhead <= 10 %",
            overhead <= 10,
            f"overhead {overhead:+.1f} %, total time {t_rec:.2f} s vs {t_raw:.2f} s = {t_rec / t_raw:.2f}x "
            f"({n} frames, two 128x128 cameras)",
        ),
        _row(
            f"save_episode ({seconds:.0f} s, 2 cameras)",
            t_save,
            "s",
            "raw lerobot save_episode + finalize",
            t_raw_save,
            "<= 1 s",
            t_save <= 1.0,
            "Recorder.save_episode incl. finalize, checkpoint and checksums; both h264 "
            f"{encoder_config().preset}, streaming; the recorder's video stats from sampled frames; "
            f"CPU time (all threads) {c_save:.2f} s vs raw {c_raw_save:.2f} s",
        ),
    ]


def bench_runlog(quick: bool = False) -> list[BenchRow]:
    """Two rows: the machine as found (the ≤ 1 % target when it is idle), then with busy processes
    added to bring it to load 3 (the ≤ 2 % target); each a ratio of two loops measured together."""
    steps, repeats = (300, 1) if quick else (1000, 2)
    rows = []
    idle = measure_runlog_overhead(steps=steps, repeats=repeats)
    target = 1.0 if idle.load < 1.0 else 2.0  # a machine found busy is held to the loaded target
    rows.append(_runlog_row("run-log overhead", idle, target, "<= 1 % idle"))
    busy = 0 if quick else max(0, 3 - round(idle.load))
    if busy:
        loaded = measure_runlog_overhead(steps=steps, repeats=repeats, background=busy)
        rows.append(_runlog_row("run-log overhead at load 3", loaded, 2.0, "<= 2 % at load 3"))
    return rows


def _runlog_row(name: str, r: Any, target: float, target_text: str) -> BenchRow:
    return _row(
        name,
        r.pct_of_period,
        "% of a 100 Hz loop",
        "the same paced loop without logging",
        None,
        target_text,
        r.pct_of_period <= target,
        describe(r).removeprefix("run-log overhead: ")
        + ("" if r.load + r.background <= 3.5 else "; the machine was loaded past the target's load 3"),
    )


def run(quick: bool) -> list[BenchRow]:
    """Every foundation figure (``quick``: fewer repetitions, a 5 s recorder episode)."""
    setup_rendering()

    adapter = BaxterAdapter()
    adapter.reset(0)
    n = 500 if quick else 5000
    rows = [bench_kinematic(adapter, n)]
    env = _robosuite_env()
    try:
        rows.append(bench_dynamic(adapter, env, 50 if quick else 400))
        rows.append(bench_render(adapter, env, 50 if quick else 300))
    finally:
        env.close()
    adapter.close()
    rows += bench_recorder(quick)
    rows += bench_runlog(quick)
    return rows
