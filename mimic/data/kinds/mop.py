"""The ``mop-video`` kind: its column names and the reference motions of thesis Figure 14.

Columns (written by ``mimic import mop-videos``, read by the TCN, PILQR and ``mimic eval mop``):
:data:`THIRD` and :data:`FIRST` (the two video views), :data:`ENV` the evaluation-only true mop-head
position ``(u, v, z)`` in the yellow box's frame (:data:`ENV_NAMES`, simulated footage only).

Reference motions: the four mopping motions as mop-head paths in the box frame ``B`` (metres, on
the floor): ``u`` forward from the box's near edge (0 .. 0.9144, the 3 ft depth), ``v`` to the left
(−0.6096 .. 0.6096, the 4 ft width), seen by a demonstrator who stands behind the near edge facing
+u. A motion is a list of via points visited in order; each segment follows a minimum-jerk time law
(Flash & Hogan 1985: human point-to-point hand motion), ``s(τ) = 10τ³ − 15τ⁴ + 6τ⁵``, with a
duration proportional to its length over the demonstrator's speed, and a short dwell where the
stroke reverses (a human pauses to change direction).

* ``sawtooth``: straight forward strokes, each brought back at an angle one lane to the side
  (Fig. 14a: "saw tooth straight forward / angle back");
* ``forward-left`` / ``forward-right``: forward, then a 90° turn to the left/right, then back to
  the start (Fig. 14b, c);
* ``scrub``: back and forth between two points (Fig. 14d).

The simulated demonstrators (``mimic.sources.mop_video``) and the ``mimic/UR10eMop-v0`` env draw a
person's speed and stroke from :data:`SPEED_RANGE_M_S` and :data:`STROKE_RANGE_M` and a take's style
with :func:`style_for`; :func:`sample_reference` is the env's draw of one reference path.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from mimic.errors import UnknownNameError

MOTIONS = ("sawtooth", "forward-left", "forward-right", "scrub")
BOX_DEPTH_M, BOX_WIDTH_M = 0.9144, 1.2192  # 3 ft x 4 ft


@dataclass(frozen=True)
class Style:
    """How one demonstrator mops."""

    speed_m_s: float  # mean mop-head speed along a stroke
    stroke_m: float  # stroke length
    start_uv_m: tuple[float, float]  # where the mop head starts (box frame)
    dwell_s: float  # pause at each reversal
    repeats: int  # how many times the pattern is repeated


def via_points(motion: str, style: Style) -> np.ndarray:
    """Via points ``(K, 2)`` of ``motion`` in the box frame (u, v), clipped 6 cm inside the tape."""
    u0, v0 = style.start_uv_m
    L = style.stroke_m
    pts: list[tuple[float, float]] = [(u0, v0)]
    if motion == "sawtooth":
        lane = 0.14
        v = v0 - lane * (style.repeats - 1) / 2
        pts = [(u0, v)]
        for _ in range(style.repeats):
            pts += [(u0 + L, v), (u0, v + lane)]
            v += lane
    elif motion in ("forward-left", "forward-right"):
        side = 1.0 if motion == "forward-left" else -1.0
        for _ in range(style.repeats):
            pts += [(u0 + L, v0), (u0 + L, v0 + side * 0.8 * L), (u0, v0)]
    elif motion == "scrub":
        p1, p2 = (u0 + 0.15, v0 - 0.45 * L), (u0 + 0.15 + 0.3 * L, v0 + 0.45 * L)
        pts = [p1]
        for _ in range(style.repeats * 2):
            pts += [p2, p1]
    else:
        raise UnknownNameError("mop motion", motion, MOTIONS)
    out = np.array(pts)
    out[:, 0] = np.clip(out[:, 0], 0.06, BOX_DEPTH_M - 0.06)
    out[:, 1] = np.clip(out[:, 1], -BOX_WIDTH_M / 2 + 0.06, BOX_WIDTH_M / 2 - 0.06)
    return out


def min_jerk(tau: np.ndarray) -> np.ndarray:
    """Minimum-jerk progress ``s(τ) = 10τ³ − 15τ⁴ + 6τ⁵`` for ``τ ∈ [0, 1]``."""
    t = np.clip(tau, 0.0, 1.0)
    return t**3 * (10 - 15 * t + 6 * t**2)


@dataclass(frozen=True)
class MopPath:
    """A timed mop-head path: ``position(t)`` for ``t ∈ [0, duration_s]`` (box frame, m)."""

    points: np.ndarray  # (K, 2) via points
    t_knots: np.ndarray  # (2K - 1,) start of each segment / dwell; last = end
    duration_s: float

    def position(self, t_s: np.ndarray | float) -> np.ndarray:
        """Mop-head (u, v) at times ``t_s`` (any shape) → ``(..., 2)``; holds the ends outside."""
        t = np.asarray(t_s, dtype=float)
        out = np.empty((*t.shape, 2))
        flat_t, flat_o = t.reshape(-1), out.reshape(-1, 2)
        for i, ti in enumerate(flat_t):
            flat_o[i] = self._at(float(ti))
        return out

    def _at(self, t: float) -> np.ndarray:
        k = int(np.searchsorted(self.t_knots, t, side="right")) - 1
        if k < 0:
            return self.points[0]
        if k >= len(self.t_knots) - 1:
            return self.points[-1]
        seg, in_dwell = divmod(k, 2)
        if in_dwell:  # dwelling at via point seg + 1
            return self.points[seg + 1]
        a, b = self.points[seg], self.points[seg + 1]
        tau = (t - self.t_knots[k]) / (self.t_knots[k + 1] - self.t_knots[k])
        return a + (b - a) * float(min_jerk(np.array(tau)))


def make_path(motion: str, style: Style) -> MopPath:
    """Time the via points: segment duration = length / mean speed (≥ 0.25 s), a dwell between segments."""
    pts = via_points(motion, style)
    knots = [0.0]
    for a, b in itertools.pairwise(pts):
        seg = float(np.linalg.norm(b - a))
        knots.append(knots[-1] + max(0.25, seg / style.speed_m_s))
        knots.append(knots[-1] + style.dwell_s)
    knots = knots[:-1]  # no dwell after the last point
    return MopPath(pts, np.array(knots), knots[-1])


KIND = "mop-video"
# the UR10e's own mopping in ``mimic/UR10eMop-v0`` (a lerobot-eval --eval.recording rollout): the env's
# observation (joint positions and velocities, the mop joint's pose, cameras) and its joint targets
ROLLOUT_KIND = "mop-rollout"
THIRD = "observation.images.third_person"
FIRST = "observation.images.first_person"
ENV = "observation.environment_state"
ENV_NAMES = ["mop_head_u_m", "mop_head_v_m", "mop_head_z_m"]
SPEED_RANGE_M_S = (0.35, 0.75)  # a person's mean mop-head speed along a stroke
STROKE_RANGE_M = (0.40, 0.65)  # a person's stroke length


def style_for(
    speed_m_s: float, stroke_m: float, motion: str, rng: np.random.Generator, repeats: int = 0
) -> Style:
    """A take's style: a person's speed and stroke with take-to-take variation (±8 %)."""
    return Style(
        speed_m_s=speed_m_s * float(rng.uniform(0.92, 1.08)),
        stroke_m=stroke_m * float(rng.uniform(0.92, 1.08)),
        start_uv_m=(float(rng.uniform(0.12, 0.22)), float(rng.uniform(-0.12, 0.12))),
        dwell_s=float(rng.uniform(0.08, 0.2)),
        repeats=repeats or (3 if motion in ("sawtooth", "scrub") else 2),
    )


def sample_reference(motion: str | None, rng: np.random.Generator, fps: float) -> np.ndarray:
    """One reference mop-head path ``(T, 2)`` (box frame, m) sampled at ``fps``: a person's speed and
    stroke, a motion (``motion`` or drawn), a take's style (:func:`style_for`)."""
    speed = float(rng.uniform(*SPEED_RANGE_M_S))
    stroke = float(rng.uniform(*STROKE_RANGE_M))
    m = motion or MOTIONS[int(rng.integers(len(MOTIONS)))]
    if m not in MOTIONS:
        raise UnknownNameError("mop motion", m, MOTIONS)
    path = make_path(m, style_for(speed, stroke, m, rng))
    n = int(np.ceil(path.duration_s * fps)) + 1
    return path.position(np.arange(n) / fps)
