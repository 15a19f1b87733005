"""One closed-loop pointing episode: operator → Kinect → regression → (assistance) → Baxter arm.

Assistance (Schultz et al., ICRA 2017): the robot blends the operator's joint command with the
joint configuration of the goal predicted online, ``q_cmd = (1 − α) q_user + α q_goal``:

* ``none``: α = 0;
* ``step``: α = α_max once the predicted goal's probability exceeds a threshold, else 0;
* ``sigmoid``: α = α_max · σ(k (c − c₀)) with c the predicted goal's probability.

The online predictor used *inside the generator* is deliberately not the inverse-LQR model
trained later: it is the path-length ("legibility") predictor of Dragan & Srinivasa (2013),
``P(g | ξ_{0:t}) ∝ exp(−β (len(ξ_{0:t}) + ‖p_t − g‖ − ‖p_0 − g‖))``, in the robot's hand space.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from mimic.sources.pointing_human import KinectNoise, Operator, n_frames, skeleton, submovement
from mimic.sources.pointing_robot import (
    REACH_SCALE,
    ArmTracker,
    Correspondence,
    fk_hand,
    human_neutral_hand,
    human_target,
)

MODES = ("none", "step", "sigmoid")


@dataclass(frozen=True)
class AssistConfig:
    alpha_max: float = 0.7  # largest share of the autonomous command
    step_threshold: float = 0.5  # step mode: switch on above this goal probability
    sigmoid_gain: float = 15.0  # sigmoid mode: slope k
    sigmoid_centre: float = 0.5  # sigmoid mode: centre c₀
    predictor_beta: float = 12.0  # 1/m, rationality of the path-length predictor


class PathLengthPredictor:
    """Dragan & Srinivasa's goal posterior from path length, O(1) per step."""

    def __init__(self, goals: np.ndarray, beta: float) -> None:
        self.goals, self.beta = goals, beta
        self.p0: np.ndarray | None = None
        self.prev: np.ndarray | None = None
        self.length = 0.0

    def update(self, p: np.ndarray) -> np.ndarray:
        if self.p0 is None:
            self.p0 = self.prev = p.copy()
        self.length += float(np.linalg.norm(p - self.prev))
        self.prev = p.copy()
        d0 = np.linalg.norm(self.goals - self.p0, axis=1)
        cost = self.length + np.linalg.norm(self.goals - p, axis=1) - d0
        logit = -self.beta * cost
        w = np.exp(logit - logit.max())
        return w / w.sum()


def assist_alpha(mode: str, confidence: float, cfg: AssistConfig) -> float:
    if mode == "none":
        return 0.0
    if mode == "step":
        return cfg.alpha_max if confidence > cfg.step_threshold else 0.0
    return cfg.alpha_max / (1.0 + np.exp(-cfg.sigmoid_gain * (confidence - cfg.sigmoid_centre)))


@dataclass
class EpisodeArrays:
    skeleton: np.ndarray  # (T, 15, 3) Kinect frame, m (with noise)
    eef_pos: np.ndarray  # (T, 3) robot base frame, m
    q_cmd: np.ndarray  # (T, 7) commanded joints, rad
    q: np.ndarray  # (T, 7) achieved joints, rad
    alpha: np.ndarray  # (T,) assistance share
    reached: bool  # reached the goal before the time limit
    corrections: int  # corrective submovements


class HandPlan:
    """The operator's hand plan (body frame), extended by corrections as they are decided."""

    def __init__(self, op: Operator, start: np.ndarray, fps: float, rng: np.random.Generator) -> None:
        self.op, self.fps, self.rng = op, fps, rng
        still = round(rng.uniform(0.2, 0.4) * fps)  # reaction to the displayed goal
        self.path = [np.repeat(start[None], still, 0)]
        self.end = len(self.path[0])

    def add(self, target: np.ndarray, primary: bool) -> None:
        start = self.path[-1][-1]
        n = n_frames(float(np.linalg.norm(target - start)), self.op, self.fps, primary, self.rng)
        self.path.append(submovement(start, target, n, self.op, self.rng, primary=primary))
        self.end += n

    def hold(self, frames: int) -> None:
        self.path.append(np.repeat(self.path[-1][-1:], frames, 0))
        self.end += frames

    def at(self, k: int) -> np.ndarray:
        flat = np.concatenate(self.path)
        return flat[min(k, len(flat) - 1)]


def simulate_episode(
    op: Operator,
    corr: Correspondence,
    goals: np.ndarray,
    goal: int,
    q_goals: np.ndarray,
    mode: str,
    rng: np.random.Generator,
    *,
    fps: float = 30.0,
    reach_tol_m: float = 0.06,
    max_s: float = 8.0,
    assist: AssistConfig | None = None,
    smoothing: float = 0.25,
    predictor: Any = None,
    hand: Callable[[np.ndarray], np.ndarray] | None = None,
) -> EpisodeArrays:
    """Simulate one reach of ``goals[goal]``; ends when the hand stays within ``reach_tol_m`` 3 frames.

    The teleoperation software smooths the skeleton exponentially (``smoothing`` = weight of the
    new sample, like the Kinect SDK's joint filter) before the regression; the recorded
    ``skeleton`` is the raw, noisy one. ``predictor`` (``update(p_m) -> posterior``, fresh for
    this episode) replaces the built-in path-length predictor, e.g. a trained
    :class:`~mimic.policies.goal_ioc.predictor.GoalPredictor` in ``mimic teleop pointing``.
    ``hand`` maps the achieved arm joints (7, rad) to the hand position (3, m, robot base frame);
    default: pinocchio's forward kinematics (:func:`fk_hand`); ``mimic teleop pointing`` passes
    the Baxter robot adapter's.
    """
    hand = hand or fk_hand
    assist = assist or AssistConfig()
    dt = 1.0 / fps
    origin = np.array([0.0, 0.0, 2.2]) + rng.normal(0, [0.05, 0.02, 0.1])
    noise = KinectNoise(op, rng)
    sway: np.ndarray = np.zeros(3)
    plan = HandPlan(op, human_neutral_hand(op), fps, rng)
    plan.add(human_target(op, goals[goal]) + rng.normal(0, 0.015, 3), primary=True)
    # before the trial the arm has settled on the operator's (noisy) ready pose: 1 s of warm-up
    tracker = ArmTracker(corr(skeleton(plan.at(0), op, sway, origin)), dt)
    smooth: np.ndarray | None = None  # the teleop software's exponential joint smoothing
    for _ in range(int(fps)):
        sk = skeleton(plan.at(0), op, sway, origin) + noise()
        smooth = sk if smooth is None else smooth + smoothing * (sk - smooth)
        tracker.step(corr(smooth))
    if predictor is None:
        predictor = PathLengthPredictor(goals, assist.predictor_beta)
    out: dict[str, list] = {k: [] for k in ("skeleton", "eef", "q_cmd", "q", "alpha")}
    p = hand(tracker.q)
    inside = corrections = 0
    react = round(op.reaction_s * fps)
    for k in range(int(max_s * fps)):
        if k >= plan.end + react and np.linalg.norm(p - goals[goal]) > reach_tol_m:
            err_body = (goals[goal] - p) / REACH_SCALE
            plan.add(plan.at(k) + rng.uniform(0.8, 1.0) * err_body + rng.normal(0, 0.008, 3), primary=False)
            corrections += 1
        sway = 0.95 * sway + rng.normal(0, 0.002, 3)
        sk = skeleton(plan.at(k), op, sway, origin) + noise()
        smooth = sk if smooth is None else smooth + smoothing * (sk - smooth)
        q_user = corr(smooth)
        post = predictor.update(p)
        alpha = assist_alpha(mode, float(post.max()), assist)
        q_cmd = (1 - alpha) * q_user + alpha * q_goals[int(np.argmax(post))]
        q = tracker.step(q_cmd)
        p = hand(q)
        for key, val in (("skeleton", sk), ("eef", p), ("q_cmd", q_cmd), ("q", q), ("alpha", alpha)):
            out[key].append(val)
        inside = inside + 1 if np.linalg.norm(p - goals[goal]) < reach_tol_m else 0
        if inside >= 3:
            break
    return EpisodeArrays(
        np.array(out["skeleton"]), np.array(out["eef"]), np.array(out["q_cmd"]), np.array(out["q"]),
        np.array(out["alpha"]), inside >= 3, corrections,
    )  # fmt: skip
