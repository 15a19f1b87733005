"""Run-log overhead: what logging every step of a 100 Hz loop costs the loop.

The loop is a kinematic Baxter replay step on robosuite's own Baxter MJCF (14 joints, 26 bodies):
set the joint positions of a smooth trajectory, ``mj_forward``, read every body pose. The logged
loop does the same and logs, every step, the time, the 14 joints (commanded vs achieved) and the
25 link poses — what ``mimic replay`` logs per frame — plus a camera frame every ``image_every``
steps (a 10 Hz camera at 100 Hz when 10).

Both loops run paced at ``rate_hz`` (a step, then a sleep to the next period), as a real-time
control loop does, so the run log's writer thread works in the loop's idle time as it would in
use. Per step, the loop thread's time is taken around the step (compute + logging calls):

- ``pct_of_period``: added wall-clock time per step / the period (10 ms at 100 Hz) — what the
  loop's budget loses to logging, including any wait for the GIL while the writer thread holds it;
  the target (≤ 1 % idle, ≤ 2 % at load 3) is about this;
- ``pct_cpu_of_period``: added CPU time of the loop thread per step / the period (the same, less
  the waits: robust to other processes on a shared machine);
- ``writer_pct_of_core``: added CPU time of the whole process (the writer thread and rerun's own
  threads included) over the loop's duration — what logging costs the machine, off the loop.

Bare and logged loops alternate ``repeats`` times; the least disturbed (smallest) of each is kept.
The run's start and close are not counted. ``load`` is the 1-minute load average at the start.

``background`` busy processes (pure-Python spin loops) run beside both loops for the whole
measurement when asked: the target's "load 3" on an otherwise idle machine is three of them (three
runnable processes besides the loop's), so both loops compete for the cores the same way.
"""

from __future__ import annotations

import contextlib
import importlib.util
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mimic.runlog.runlog import RunLog


@dataclass(frozen=True)
class RunLogOverhead:
    """Result of :func:`measure_runlog_overhead` (times in µs per step)."""

    pct_of_period: float  # added wall-clock time per step / loop period, %
    pct_cpu_of_period: float  # added CPU time of the loop thread per step / loop period, %
    writer_pct_of_core: float  # added CPU time of all threads / loop duration, % of one core
    bare_step_us: float  # baseline: wall-clock time of the bare step (set qpos, mj_forward, read poses)
    logged_step_us: float  # wall-clock time of the same step plus the logging calls
    bare_cpu_us: float  # loop-thread CPU time of the bare step
    logged_cpu_us: float  # loop-thread CPU time of the logged step
    period_us: float  # loop period (1e6 / rate_hz)
    steps: int  # steps per loop
    links: int  # link poses logged per step
    joints: int  # joints logged per step
    dropped: int  # logging calls the run log dropped (queue full)
    load: float  # 1-minute load average at the start
    background: int = 0  # busy processes run beside the loops (see the module doc)

    @property
    def pct_of_bare(self) -> float:
        """Added wall-clock time per step / the bare step's (how much slower the step itself gets)."""
        return 100.0 * (self.logged_step_us - self.bare_step_us) / self.bare_step_us


def _baxter_model():
    import mujoco

    spec = importlib.util.find_spec("robosuite")
    if spec is None or spec.origin is None:
        raise ModuleNotFoundError("robosuite is needed for the run-log overhead bench (Baxter MJCF)")
    xml = Path(spec.origin).parent / "models" / "assets" / "robots" / "baxter" / "robot.xml"
    model = mujoco.MjModel.from_xml_path(str(xml))
    return model, mujoco.MjData(model)


def _trajectory(steps: int, nq: int, rate_hz: float) -> np.ndarray:
    """Smooth joint targets (steps, nq) rad: sums of slow sines, ±0.4 rad around zero."""
    t = np.arange(steps)[:, None] / rate_hz
    f = np.linspace(0.1, 0.5, nq)[None, :]
    return 0.4 * np.sin(2 * np.pi * f * t) * np.cos(2 * np.pi * 0.5 * f * t + 0.3)


@dataclass(frozen=True)
class _Timing:
    wall_us: float  # mean wall-clock time per step (step + logging calls)
    cpu_us: float  # mean loop-thread CPU time per step
    process_cpu_s: float  # CPU time of every thread of the process over the loop
    duration_s: float  # wall-clock time of the whole loop, sleeps included


def _loop(
    model: Any, data: Any, q_ref: np.ndarray, rate_hz: float, log: RunLog | None = None, image_every: int = 0
) -> _Timing:
    """Run the replay loop paced at ``rate_hz``; with ``log`` each step also logs joints + link poses."""
    import mujoco

    names = [model.joint(i).name for i in range(model.njnt)]
    bodies = tuple(model.body(i).name for i in range(1, model.nbody))
    img = np.zeros((128, 128, 3), np.uint8)
    period = 1.0 / rate_hz
    wall = cpu = 0.0
    p0, t_start = time.process_time(), time.perf_counter()
    next_t = t_start
    for k in range(q_ref.shape[0]):
        c0, t0 = time.thread_time(), time.perf_counter()
        data.qpos[:] = q_ref[k]
        mujoco.mj_forward(model, data)
        pos, quat_wxyz = data.xpos[1:].copy(), data.xquat[1:].copy()
        if log is not None:
            log.set_time(frame=k, sim_time=k / rate_hz)
            log.joints("robot/joints", names, commanded=q_ref[k], achieved=data.qpos)
            log.poses("world/robot", bodies, pos, quat_wxyz, quat_order="wxyz")
            if image_every and k % image_every == 0:
                img[..., 0] = k % 256
                log.image("camera/front", img)
        t1 = time.perf_counter()
        wall += t1 - t0
        cpu += time.thread_time() - c0
        next_t += period
        if next_t > t1:
            time.sleep(next_t - t1)
        else:
            next_t = t1  # late (a loaded machine): start the next period now
    n = q_ref.shape[0]
    return _Timing(1e6 * wall / n, 1e6 * cpu / n, time.process_time() - p0, time.perf_counter() - t_start)


@contextlib.contextmanager
def busy_processes(n: int):
    """``n`` pure-Python spin loops beside the caller while the block runs; stopped (by pid) after it."""
    procs = [
        subprocess.Popen([sys.executable, "-c", "while True: pass"], stdin=subprocess.DEVNULL)
        for _ in range(n)
    ]
    try:
        if procs:
            time.sleep(1.0)  # started and spinning before the first measured step
        yield procs
    finally:
        for p in procs:
            p.kill()
        for p in procs:
            p.wait()


def measure_runlog_overhead(
    steps: int = 1000,
    rate_hz: float = 100.0,
    image_every: int = 10,
    repeats: int = 2,
    root: Path | None = None,
    background: int = 0,
) -> RunLogOverhead:
    """Bare vs logged paced replay loop, ``repeats`` times each (alternating; the smallest of each
    kept), with ``background`` busy processes beside them."""

    model, data = _baxter_model()
    q_ref = _trajectory(steps, model.nq, rate_hz)
    load = os.getloadavg()[0]
    bare: list[_Timing] = []
    logged: list[_Timing] = []
    dropped = 0
    with tempfile.TemporaryDirectory() as tmp, busy_processes(background):
        for _ in range(repeats):
            bare.append(_loop(model, data, q_ref, rate_hz))
            log = RunLog("bench-runlog", root=root or tmp)
            try:
                logged.append(_loop(model, data, q_ref, rate_hz, log, image_every))
            finally:
                log.close()
            dropped += log.dropped
    period_us = 1e6 / rate_hz
    b_wall, l_wall = (min(t.wall_us for t in x) for x in (bare, logged))
    b_cpu, l_cpu = (min(t.cpu_us for t in x) for x in (bare, logged))
    b_proc, l_proc = (min(t.process_cpu_s / t.duration_s for t in x) for x in (bare, logged))
    return RunLogOverhead(
        pct_of_period=100.0 * max(l_wall - b_wall, 0.0) / period_us,
        pct_cpu_of_period=100.0 * max(l_cpu - b_cpu, 0.0) / period_us,
        writer_pct_of_core=100.0 * max(l_proc - b_proc, 0.0),
        bare_step_us=b_wall,
        logged_step_us=l_wall,
        bare_cpu_us=b_cpu,
        logged_cpu_us=l_cpu,
        period_us=period_us,
        steps=steps,
        links=model.nbody - 1,
        joints=model.njnt,
        dropped=dropped,
        load=load,
        background=background,
    )


def runlog_overhead(steps: int = 1000, rate_hz: float = 100.0, image_every: int = 10) -> float:
    """Run-log overhead as % of a ``rate_hz`` loop's period (see :func:`measure_runlog_overhead`)."""
    return measure_runlog_overhead(steps, rate_hz, image_every).pct_of_period


def describe(r: RunLogOverhead) -> str:
    """One line: the overhead, its parts, the load."""
    return (
        f"run-log overhead: {r.pct_of_period:.2f} % of a {1e6 / r.period_us:.0f} Hz loop "
        f"(wall clock, {r.logged_step_us - r.bare_step_us:.0f} µs/step added to a {r.bare_step_us:.0f} µs step; "
        f"loop-thread CPU {r.pct_cpu_of_period:.2f} %; writer and rerun threads {r.writer_pct_of_core:.1f} % "
        f"of a core; {r.joints} joints + {r.links} link poses per step, {r.steps} steps; "
        f"{r.dropped} dropped; load average {r.load:.1f}"
        + (f" + {r.background} busy processes" if r.background else "")
        + ")"
    )


if __name__ == "__main__":  # python -m mimic.runlog.bench [BUSY_PROCESSES]
    print(describe(measure_runlog_overhead(background=int(sys.argv[1]) if len(sys.argv) > 1 else 0)))
