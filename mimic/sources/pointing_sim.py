"""One closed-loop pointing episode: operator → Kinect → regression → (assistance) → Baxter arm.

Assistance (Schultz et al., ICRA 2017): the robot blends the operator's joint command with the
joint configuration of the goal predicted online, ``q_cmd = (1 − α) q_user + α q_goal``:

* ``none``: α = 0;
* ``step``: α = α_max once the predicted goal's probability exceeds a threshold, else 0;
* ``sigmoid``: α = α_max · σ(k (c − c₀)) with c the predicted goal's probability;
* ``arbitration`` (Dragan & Srinivasa 2013, linear arbitration): α = α_max · clip((c − c₀)/(c₁ − c₀), 0, 1):
  zero while the predictor is unsure (c ≤ c₀), rising with its confidence to α_max at c₁;
* ``posterior`` (after Javdani et al. 2015/2018): no single goal is chosen; the command moves
  toward every goal weighted by its probability, the posterior first capped at 0.99 (against
  runaway confidence) and renormalised: ``q_cmd = q_user + α_max Σ_g P̃(g) step(q_goal,g − q_user)``
  with ``step(d) = d · min(1, r/‖d‖)`` (a bounded step of at most ``r`` rad toward each goal, so
  that uncertain posteriors cancel toward zero instead of pulling to the goals' centroid).

``none``/``step``/``sigmoid`` are the recorded dataset's modes (:data:`~mimic.data.kinds.pointing.MODES`);
``arbitration`` and ``posterior`` exist only in ``mimic teleop pointing`` (:data:`ASSIST_MODES`).

The online predictor used *inside the generator* is deliberately not the inverse-LQR model
trained later: it is the path-length ("legibility") predictor of Dragan & Srinivasa (2013),
``P(g | ξ_{0:t}) ∝ exp(−β (len(ξ_{0:t}) + ‖p_t − g‖ − ‖p_0 − g‖))``, in the robot's hand space.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from mimic.data.kinds.pointing import MODES
from mimic.sources.pointing_human import KinectNoise, Operator, n_frames, primary_gain, skeleton, submovement
from mimic.sources.pointing_robot import (
    REACH_SCALE,
    ArmTracker,
    Correspondence,
    fk_hand,
    human_neutral_hand,
    human_target,
)

ASSIST_MODES = (*MODES, "arbitration", "posterior")  # every mode the closed loop knows


@dataclass(frozen=True)
class AssistConfig:
    alpha_max: float = 0.7  # largest share of the autonomous command
    step_threshold: float = 0.5  # step mode: switch on above this goal probability
    sigmoid_gain: float = 15.0  # sigmoid mode: slope k
    sigmoid_centre: float = 0.5  # sigmoid mode: centre c₀
    predictor_beta: float = 12.0  # 1/m, rationality of the path-length predictor
    arbitration_low: float = 0.5  # arbitration: α = 0 up to this confidence c₀ ...
    arbitration_high: float = 0.99  # ... rising linearly to α_max at c₁
    posterior_cap: float = 0.99  # posterior mode: largest probability of one goal (Javdani et al.)
    posterior_step_rad: float = 0.3  # posterior mode: largest step r toward one goal (joint-space norm)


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
    """The share α of the autonomous command at the predicted goal's probability ``confidence``."""
    if mode == "none":
        return 0.0
    if mode == "step":
        return cfg.alpha_max if confidence > cfg.step_threshold else 0.0
    if mode == "arbitration":
        ramp = (confidence - cfg.arbitration_low) / (cfg.arbitration_high - cfg.arbitration_low)
        return cfg.alpha_max * float(np.clip(ramp, 0.0, 1.0))
    if mode == "posterior":
        return cfg.alpha_max
    return cfg.alpha_max / (1.0 + np.exp(-cfg.sigmoid_gain * (confidence - cfg.sigmoid_centre)))


def capped_posterior(post: np.ndarray, cap: float) -> np.ndarray:
    """The posterior with no goal above ``cap`` (the excess spread over the others in proportion)."""
    p = np.asarray(post, float) / np.sum(post)
    top = int(np.argmax(p))
    if p[top] <= cap or len(p) == 1:
        return p
    rest = np.delete(np.arange(len(p)), top)
    out = p.copy()
    out[top] = cap
    mass = p[rest].sum()
    out[rest] = (1 - cap) * (p[rest] / mass if mass > 0 else np.full(len(rest), 1 / len(rest)))
    return out


def assisted_command(
    mode: str, post: np.ndarray, q_user: np.ndarray, q_goals: np.ndarray, cfg: AssistConfig
) -> tuple[np.ndarray, float]:
    """``(q_cmd, α)``: the operator's joint command ``q_user`` with the assistance of ``mode``."""
    alpha = assist_alpha(mode, float(np.max(post)), cfg)
    if mode != "posterior":
        return (1 - alpha) * q_user + alpha * q_goals[int(np.argmax(post))], alpha
    d = q_goals - q_user[None]  # (G, 7)
    n = np.linalg.norm(d, axis=1, keepdims=True)
    steps = d * np.minimum(1.0, cfg.posterior_step_rad / np.maximum(n, 1e-9))
    return q_user + alpha * capped_posterior(post, cfg.posterior_cap) @ steps, alpha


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
        still = round(op.reaction_s * fps)  # reaction to the displayed goal: the hand stays still
        self.path = [np.repeat(start[None], max(1, still), 0)]
        self.end = len(self.path[0])

    def add(self, target: np.ndarray, primary: bool) -> None:
        """A submovement toward ``target``; a primary one covers ``gain ×`` the distance (under/overshoot)."""
        start = self.path[-1][-1]
        if primary:
            target = start + primary_gain(self.op, self.rng) * (target - start)
        n = n_frames(float(np.linalg.norm(target - start)), self.op, self.fps, primary, self.rng)
        self.path.append(submovement(start, target, n, self.op, self.rng, primary=primary))
        self.end += n

    def hold(self, frames: int) -> None:
        self.path.append(np.repeat(self.path[-1][-1:], frames, 0))
        self.end += frames

    def at(self, k: int) -> np.ndarray:
        flat = np.concatenate(self.path)
        return flat[min(k, len(flat) - 1)]


class TeleopSoftware:
    """Kinect → exponential joint smoothing → correspondence: the operator's joint command.

    The teleoperation software smooths the skeleton exponentially (``smoothing`` = weight of the
    new sample, like the Kinect SDK's joint filter) before the regression; the returned skeleton is
    the raw, noisy one. The upper body sways slowly (AR(1)) while the reach runs.
    """

    def __init__(
        self, op: Operator, corr: Correspondence, smoothing: float, rng: np.random.Generator
    ) -> None:
        self.op, self.corr, self.smoothing, self.rng = op, corr, smoothing, rng
        self.origin = np.array([0.0, 0.0, 2.2]) + rng.normal(0, [0.05, 0.02, 0.1])
        self.noise = KinectNoise(op, rng)
        self.sway: np.ndarray = np.zeros(3)
        self.smooth: np.ndarray | None = None

    def command(self, hand_body: np.ndarray, sway: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """``(raw skeleton (15, 3), q_user (7,))`` for the operator's hand at ``hand_body``."""
        if sway:
            self.sway = 0.95 * self.sway + self.rng.normal(0, 0.002, 3)
        sk = skeleton(hand_body, self.op, self.sway, self.origin) + self.noise()
        self.smooth = sk if self.smooth is None else self.smooth + self.smoothing * (sk - self.smooth)
        return sk, self.corr(self.smooth)


def _settle(teleop: TeleopSoftware, plan: HandPlan, dt: float, fps: float) -> ArmTracker:
    """Before the trial the arm has settled on the operator's (noisy) ready pose: 1 s of warm-up."""
    tracker = ArmTracker(teleop.corr(skeleton(plan.at(0), teleop.op, teleop.sway, teleop.origin)), dt)
    for _ in range(int(fps)):
        tracker.step(teleop.command(plan.at(0), sway=False)[1])
    return tracker


def _correct(plan: HandPlan, k: int, p: np.ndarray, goal: np.ndarray, rng: np.random.Generator) -> None:
    """A corrective submovement toward the robot hand's remaining error (seen, then acted on)."""
    err_body = (goal - p) / REACH_SCALE
    plan.add(plan.at(k) + rng.uniform(0.8, 1.0) * err_body + rng.normal(0, 0.008, 3), primary=False)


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

    ``predictor`` (``update(p_m) -> posterior``, fresh for this episode) replaces the built-in
    path-length predictor, e.g. a trained :class:`~mimic.policies.goal_ioc.predictor.GoalPredictor`
    in ``mimic teleop pointing``. ``hand`` maps the achieved arm joints (7, rad) to the hand
    position (3, m, robot base frame); default: pinocchio's forward kinematics (:func:`fk_hand`);
    ``mimic teleop pointing`` passes the Baxter robot adapter's. The operator does not know about
    the assistance: it keeps its own plan and corrects only from the hand it sees.
    """
    hand = hand or fk_hand
    assist = assist or AssistConfig()
    teleop = TeleopSoftware(op, corr, smoothing, rng)
    plan = HandPlan(op, human_neutral_hand(op), fps, rng)
    plan.add(human_target(op, goals[goal]) + rng.normal(0, 0.015, 3), primary=True)
    tracker = _settle(teleop, plan, 1.0 / fps, fps)
    predictor = predictor or PathLengthPredictor(goals, assist.predictor_beta)
    out: dict[str, list] = {k: [] for k in ("skeleton", "eef", "q_cmd", "q", "alpha")}
    p = hand(tracker.q)
    inside = corrections = 0
    react = round(op.reaction_s * fps)
    for k in range(int(max_s * fps)):
        if k >= plan.end + react and np.linalg.norm(p - goals[goal]) > reach_tol_m:
            _correct(plan, k, p, goals[goal], rng)
            corrections += 1
        sk, q_user = teleop.command(plan.at(k))
        q_cmd, alpha = assisted_command(mode, predictor.update(p), q_user, q_goals, assist)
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
