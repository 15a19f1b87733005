"""Run-log overhead: what logging every step of a 100 Hz loop costs.

The loop is a kinematic Baxter replay step on robosuite's own Baxter MJCF (14 joints, 26 bodies):
set the joint positions of a smooth trajectory, ``mj_forward``, read every body pose. The logged
loop does the same and logs, every step, the time, the 14 joints (commanded vs achieved) and the
25 link poses — what ``mimic replay`` logs per frame — plus a JPEG camera frame every
``image_every`` steps (a 10 Hz camera at 100 Hz when 10).

The overhead is reported two ways:

- ``pct_of_period``: added time per step / the loop period (10 ms at 100 Hz) — the target
  (≤ 5 %) is about this: how much of a real-time 100 Hz control loop's budget logging takes;
- ``pct_of_bare``: added time per step / the bare step's compute time — how much slower an
  as-fast-as-possible replay gets when it logs every frame.

The bench loop runs faster than real time, so instead of the background thread's flush once a
wall-clock second the logged loop flushes once per simulated second (every ``rate_hz`` steps):
the flush cost per step is then what a loop that really runs at ``rate_hz`` pays. Both loops run
for the same number of steps. Times are process CPU time (``time.process_time``:
every thread of the process, so rerun's own encoder/writer threads and the flushes —
``send_columns`` + MCAP chunk writes — are counted), which makes the figure a
conservative one and robust to other processes on a shared machine; wall-clock times are kept
alongside. The run's start and close are not counted.
"""

from __future__ import annotations

import importlib.util
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mimic.runlog.runlog import RunLog


@dataclass(frozen=True)
class RunLogOverhead:
    """Result of :func:`measure_runlog_overhead` (times in µs per step)."""

    pct_of_period: float  # added CPU time per step / loop period, %
    pct_of_bare: float  # added CPU time per step / bare step CPU time, %
    bare_step_us: float  # baseline: CPU time of the bare step (set qpos, mj_forward, read poses)
    logged_step_us: float  # CPU time of the same step plus logging (all threads)
    bare_wall_us: float  # wall-clock time of the bare step
    logged_wall_us: float  # wall-clock time of the logged step
    period_us: float  # loop period (1e6 / rate_hz)
    steps: int  # steps per loop
    links: int  # link poses logged per step
    joints: int  # joints logged per step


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


def _loop(
    model, data, q_ref: np.ndarray, rate_hz: float, log=None, image_every: int = 0
) -> tuple[float, float]:
    """Run the replay loop; returns (CPU s, wall s). With ``log`` each step also logs joints + link poses."""
    import mujoco

    names = [model.joint(i).name for i in range(model.njnt)]
    bodies = [model.body(i).name for i in range(1, model.nbody)]
    img = np.zeros((128, 128, 3), np.uint8)
    flush_every = max(1, round(rate_hz))  # one flush per second of simulated (= real) time
    c0, t0 = time.process_time(), time.perf_counter()
    for k in range(q_ref.shape[0]):
        data.qpos[:] = q_ref[k]
        mujoco.mj_forward(model, data)
        pos, quat_wxyz = data.xpos[1:].copy(), data.xquat[1:].copy()
        if log is None:
            continue
        log.set_time(frame=k, sim_time=k / rate_hz)
        log.joints("robot/joints", names, commanded=q_ref[k], achieved=data.qpos)
        quat_xyzw = quat_wxyz[:, [1, 2, 3, 0]]
        log.transforms("world/robot", {b: (pos[i], quat_xyzw[i]) for i, b in enumerate(bodies)})
        if image_every and k % image_every == 0:
            img[..., 0] = k % 256
            log.image("camera/front", img)
        if (k + 1) % flush_every == 0:
            log.flush()  # what the 1 s background flush does in a loop that runs in real time
    return time.process_time() - c0, time.perf_counter() - t0


def measure_runlog_overhead(
    steps: int = 1000,
    rate_hz: float = 100.0,
    image_every: int = 10,
    repeats: int = 3,
    root: Path | None = None,
) -> RunLogOverhead:
    """Bare vs logged replay loop, ``repeats`` times each (interleaved; best of each kept)."""

    model, data = _baxter_model()
    q_ref = _trajectory(steps, model.nq, rate_hz)
    bare, logged = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(repeats):
            bare.append(_loop(model, data, q_ref, rate_hz))
            log = RunLog("bench-runlog", root=root or tmp, flush_interval_s=1e6)
            try:
                logged.append(_loop(model, data, q_ref, rate_hz, log, image_every))
            finally:
                log.close()
    bare_us, logged_us = (1e6 * min(c for c, _ in x) / steps for x in (bare, logged))
    bare_wall, logged_wall = (1e6 * min(w for _, w in x) / steps for x in (bare, logged))
    period_us = 1e6 / rate_hz
    added = max(logged_us - bare_us, 0.0)
    return RunLogOverhead(
        pct_of_period=100.0 * added / period_us,
        pct_of_bare=100.0 * added / bare_us,
        bare_step_us=bare_us,
        logged_step_us=logged_us,
        bare_wall_us=bare_wall,
        logged_wall_us=logged_wall,
        period_us=period_us,
        steps=steps,
        links=model.nbody - 1,
        joints=model.njnt,
    )


def runlog_overhead(steps: int = 1000, rate_hz: float = 100.0, image_every: int = 10) -> float:
    """Run-log overhead as % of a ``rate_hz`` loop's period (see :func:`measure_runlog_overhead`)."""
    return measure_runlog_overhead(steps, rate_hz, image_every).pct_of_period


if __name__ == "__main__":  # python -m mimic.runlog.bench
    r = measure_runlog_overhead()
    print(
        f"run-log overhead: {r.pct_of_period:.2f} % of a {1e6 / r.period_us:.0f} Hz loop "
        f"({r.logged_step_us - r.bare_step_us:.0f} µs/step added to a {r.bare_step_us:.0f} µs bare step "
        f"= {r.pct_of_bare:.0f} % of bare replay time; {r.joints} joints + {r.links} link poses per step; "
        f"CPU time, all threads; wall clock {r.logged_wall_us - r.bare_wall_us:.0f} µs/step added)"
    )
