"""A simulated Kinect teleoperator reaching with the right arm (stand-in for Schultz et al., ICRA 2017).

What it models and why:

* **Body** — segment lengths scale with the operator's height (Winter's anthropometric ratios:
  upper arm 0.186 H, forearm + hand 0.254 H, shoulder width 0.259 H), so operators differ in reach.
* **Reaching** — after a reaction pause (the goal is shown, the hand stays still for a simple
  visual reaction time) the hand follows minimum-jerk submovements (Flash & Hogan 1985:
  bell-shaped speed profile) bent through a via-point off the straight line (human reaches are
  gently curved; each operator has a habitual bend direction and size), with a duration from
  Fitts' law (Fitts 1954, Shannon form ``a + b log2(1 + D/W)``: longer for longer reaches) scaled
  per operator and jittered per movement (variable speed). With an operator-specific probability
  the reach *hesitates* (a speed dip at 40-70 % of the movement, as when the operator re-checks
  the goal).
* **Primary-movement error** — the primary submovement covers ``gain × `` the planned distance
  with ``gain ~ N(0.96, 0.06)``: it undershoots most of the time and overshoots now and then
  (about a quarter of reaches), after which a correction brings the hand back (Meyer et al.
  1988's stochastic optimised submovements; Elliott, Helsen & Chua 2001 review undershoot as the
  common, cheaper error).
* **Corrections** — the operator watches the robot's hand and, after a visual reaction delay,
  adds corrective submovements toward the remaining error (Woodworth's two-component model), so
  the robot-space error left by the imperfect correspondence is closed in a closed loop.

The parameters of what people do are :class:`MotorConfig` (``[pointing.motor]`` of
``datasets/pointing.toml``), each set once from the literature cited there, never fitted to a
model.
* **Kinect noise** — joint positions carry temporally correlated noise (AR(1), a few cm; hands
  noisier than the torso), as measured for the Kinect v1 skeleton (Obdržálek et al. 2012).

Kinect frame (metres): x to the camera's right, y up, z away from the camera; the operator stands
about 2.2 m in front of it, facing it. The 15 joints are the OpenNI/NiTE skeleton used by CAD-120.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mimic.data.kinds.pointing import KINECT_JOINTS
from mimic.errors import ConfigError

J = {name: i for i, name in enumerate(KINECT_JOINTS)}
# Body axes in the Kinect frame for an operator facing the camera: forward (toward the camera),
# the operator's left, up. Rows map body coordinates [forward, left, up] to Kinect coordinates.
R_KINECT_BODY = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0]]).T  # columns: f, l, u


@dataclass(frozen=True)
class MotorConfig:
    """Human motor parameters of the stand-in operators (``[pointing.motor]``; reasons in the TOML)."""

    reaction_s: tuple[float, float] = (0.2, 0.3)  # simple visual reaction time, per operator (s)
    duration_s: tuple[float, float] = (
        2.6,
        3.8,
    )  # Fitts duration of a 0.4 m reach through the teleop, per operator
    fitts_width_m: float = 0.05  # W of Fitts' law log2(1 + D/W)
    speed_jitter: float = 0.1  # each movement's duration × U(1 − j, 1 + j): variable speed
    primary_gain: tuple[float, float] = (0.96, 0.06)  # mean, sd of the primary movement's distance gain
    hesitate_p: tuple[float, float] = (0.05, 0.4)  # per operator probability that a reach hesitates

    def __post_init__(self) -> None:
        for name in ("reaction_s", "duration_s", "hesitate_p"):
            lo, hi = getattr(self, name)
            if not 0 <= lo <= hi:
                raise ConfigError(f"motor.{name} must be a range [lo, hi] with 0 <= lo <= hi, got {[lo, hi]}")
        if not (self.fitts_width_m > 0 and 0 <= self.speed_jitter < 1 and self.primary_gain[1] >= 0):
            raise ConfigError(
                "motor: fitts_width_m must be > 0, speed_jitter in [0, 1), primary_gain sd >= 0"
            )


@dataclass(frozen=True)
class Operator:
    """One simulated teleoperator's body and movement style."""

    index: int
    height_m: float  # standing height
    duration_s: float  # duration of a 0.4 m reach (scaled Fitts-like with distance)
    bend: float  # via-point lateral offset as a fraction of the reach distance (signed)
    bend_up: float  # via-point vertical offset fraction
    hesitate_p: float  # probability that a reach hesitates
    reaction_s: float  # visual reaction time: the pause before moving and before a correction
    aim_bias_m: np.ndarray  # (3,) habitual aiming error of the internal model, body frame
    noise_m: float  # Kinect joint noise std for this operator (clothing, distance)
    motor: MotorConfig = MotorConfig()  # the population's parameters it was drawn from

    @property
    def upper_arm_m(self) -> float:
        return 0.186 * self.height_m

    @property
    def forearm_m(self) -> float:
        return 0.254 * self.height_m

    def shoulder_body(self) -> np.ndarray:
        """Right shoulder in the body frame (origin at the torso centre): [forward, left, up]."""
        return np.array([0.0, -0.1295 * self.height_m, 0.17 * self.height_m])


def sample_operator(index: int, rng: np.random.Generator, motor: MotorConfig | None = None) -> Operator:
    m = motor or MotorConfig()
    return Operator(
        index=index,
        height_m=float(np.clip(rng.normal(1.72, 0.08), 1.52, 1.95)),
        duration_s=float(rng.uniform(*m.duration_s)),
        bend=float(rng.choice([-1, 1]) * rng.uniform(0.05, 0.2)),
        bend_up=float(rng.uniform(0.0, 0.15)),
        hesitate_p=float(rng.uniform(*m.hesitate_p)),
        reaction_s=float(rng.uniform(*m.reaction_s)),
        aim_bias_m=rng.normal(0.0, 0.025, 3),
        noise_m=float(rng.uniform(0.01, 0.025)),
        motor=m,
    )


def primary_gain(op: Operator, rng: np.random.Generator) -> float:
    """The primary movement's distance gain (< 1 undershoot, > 1 overshoot), at least 0.5."""
    mean, sd = op.motor.primary_gain
    return float(max(0.5, rng.normal(mean, sd)))


def min_jerk(u: np.ndarray) -> np.ndarray:
    """Minimum-jerk progress ``10u³ − 15u⁴ + 6u⁵`` for u ∈ [0, 1] (zero speed/acceleration at ends)."""
    u = np.clip(u, 0.0, 1.0)
    return u**3 * (10 - 15 * u + 6 * u**2)


def hesitation_warp(n: int, rng: np.random.Generator, depth: float) -> np.ndarray:
    """Phase u(k) (n,) in [0, 1] whose speed dips by ``depth`` around a random phase."""
    c, w = rng.uniform(0.4, 0.7), rng.uniform(0.08, 0.15)
    k = np.linspace(0.0, 1.0, n)
    speed = 1.0 - depth * np.exp(-0.5 * ((k - c) / w) ** 2)
    u = np.concatenate([[0.0], np.cumsum(speed[1:] + speed[:-1])])
    return u / u[-1]


def submovement(
    start: np.ndarray, end: np.ndarray, n: int, op: Operator, rng: np.random.Generator, *, primary: bool
) -> np.ndarray:
    """Hand positions (n, 3) in the body frame of one curved minimum-jerk submovement."""
    d = end - start
    dist = float(np.linalg.norm(d))
    u = np.linspace(0.0, 1.0, n)
    if primary and rng.random() < op.hesitate_p:
        u = hesitation_warp(n, rng, depth=rng.uniform(0.5, 0.85))
    s = min_jerk(u)
    up = np.array([0.0, 0.0, 1.0])
    side = np.cross(up, d / max(dist, 1e-9))
    bend = (op.bend + rng.normal(0, 0.03)) * side + (op.bend_up + rng.normal(0, 0.02)) * up
    bump = np.sin(np.pi * s)[:, None] * (bend * dist if primary else 0.3 * bend * dist)
    return start + s[:, None] * d + bump


def n_frames(dist_m: float, op: Operator, fps: float, primary: bool, rng: np.random.Generator) -> int:
    """Frames of a submovement: Fitts' law ``MT ∝ log2(1 + D/W)`` scaled per operator, jittered."""
    w = op.motor.fitts_width_m
    base = op.duration_s * np.log2(1 + dist_m / w) / np.log2(1 + 0.4 / w)
    if not primary:
        base = max(0.3, 0.5 * base)
    j = op.motor.speed_jitter
    return max(4, round(base * rng.uniform(1 - j, 1 + j) * fps))


def elbow_body(shoulder: np.ndarray, hand: np.ndarray, op: Operator) -> np.ndarray:
    """Elbow position (body frame) by two-link IK with the elbow hanging down and out."""
    a, b = op.upper_arm_m, op.forearm_m
    d = hand - shoulder
    dist = float(np.clip(np.linalg.norm(d), 1e-6, a + b - 1e-6))
    n = d / np.linalg.norm(d)
    x = (a * a - b * b + dist * dist) / (2 * dist)
    r = np.sqrt(max(a * a - x * x, 0.0))
    down = np.array([0.0, -0.4, -1.0])  # swivel: elbow below and outside the shoulder-hand line
    perp = down - n * (down @ n)
    perp /= max(np.linalg.norm(perp), 1e-9)
    return shoulder + x * n + r * perp


def skeleton(hand_body: np.ndarray, op: Operator, sway: np.ndarray, origin_kinect: np.ndarray) -> np.ndarray:
    """Noise-free skeleton (15, 3) in the Kinect frame for one right-hand position (body frame)."""
    H = op.height_m
    pts = {
        "head": [0, 0, 0.36 * H], "neck": [0, 0, 0.22 * H], "torso": [0, 0, 0.0],
        "left_shoulder": [0, 0.1295 * H, 0.17 * H], "left_elbow": [0, 0.15 * H, -0.016 * H],
        "left_hand": [0.02, 0.16 * H, -0.20 * H], "left_hip": [0, 0.09 * H, -0.2 * H],
        "right_hip": [0, -0.09 * H, -0.2 * H], "left_knee": [0.01, 0.09 * H, -0.45 * H],
        "right_knee": [0.01, -0.09 * H, -0.45 * H], "left_foot": [0, 0.09 * H, -0.7 * H],
        "right_foot": [0, -0.09 * H, -0.7 * H],
    }  # fmt: skip
    body = np.zeros((len(KINECT_JOINTS), 3))
    for name, p in pts.items():
        body[J[name]] = p
    sh = op.shoulder_body()
    body[J["right_shoulder"]] = sh
    body[J["right_elbow"]] = elbow_body(sh, hand_body, op)
    body[J["right_hand"]] = hand_body
    body[: J["left_hip"]] += sway  # upper body sways; legs stay planted
    return origin_kinect + body @ R_KINECT_BODY.T


class KinectNoise:
    """AR(1) joint noise: ``e_k = ρ e_{k−1} + sqrt(1−ρ²) σ_j ξ``; hands and elbows 1.5× noisier."""

    def __init__(self, op: Operator, rng: np.random.Generator, rho: float = 0.7) -> None:
        self.rng, self.rho = rng, rho
        scale = np.ones(len(KINECT_JOINTS))
        scale[[J["right_hand"], J["left_hand"], J["right_elbow"], J["left_elbow"]]] = 1.5
        self.sigma = op.noise_m * scale[:, None]
        self.e = self.sigma * rng.standard_normal(self.sigma.shape)

    def __call__(self) -> np.ndarray:
        xi = self.rng.standard_normal(self.sigma.shape)
        self.e = self.rho * self.e + np.sqrt(1 - self.rho**2) * self.sigma * xi
        return self.e
