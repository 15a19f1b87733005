"""The simulated Vive demonstrator: body dimensions, slow random hand motion, head sway, the Vive.

Frames: the *body* frame ``b`` has its origin on the floor between the feet, x forward, y to the
demonstrator's left, z up (metres). The *room* (Vive world) frame ``w`` is z-up too (the SteamVR
y-up frame after the usual ROS conversion); the demonstrator stands at ``standing_xy_m`` facing
``facing_yaw_rad`` in it, toward the displayed robot scene. Quaternions are ``x y z w``.

Every parameter and why (each is drawn per demonstrator, so the 11 demonstrators differ):

* stature ``H ~ N(1.70, 0.09²)`` m truncated to [1.50, 1.95]: pooled adult men and women (men
  ≈ 1.76 ± 0.07, women ≈ 1.62 ± 0.07 in national surveys) give a mean ≈ 1.70 and SD ≈ 0.09;
* segment lengths as fractions of stature (Drillis & Contini 1966, as tabulated by Winter,
  *Biomechanics and Motor Control of Human Movement*): shoulder height 0.818 H, chin 0.870 H, eye
  0.936 H, shoulder (biacromial) width 0.259 H, upper arm 0.186 H, forearm 0.146 H, hand 0.108 H;
  each fraction gets an individual factor ``1 + N(0, 0.03²)`` (proportions vary by a few percent
  between people of equal height);
* the controller is gripped at mid-hand, so the reach from the shoulder is
  ``upper arm + forearm + hand / 2``;
* the controlling hand moves "slowly in random directions" (thesis §2.4.2): minimum-jerk segments
  (Flash & Hogan 1985, the profile of unconstrained human reaching) of 2–5 s between random
  waypoints inside the reachable shell (40–95 % of the reach, −35°…80° azimuth from straight ahead
  toward the own side, −55°…45° elevation), so typical speeds are ≈ 0.1–0.4 m/s (peaks below ~0.8 m/s) and the motion content is
  well under 1 Hz — far below the ≈ 2–5 Hz bandwidth of voluntary arm movement;
* the wrist turns the controller smoothly with the same segments (roll ±40°, pitch ±30°, yaw ±30°
  about the neutral grip), plus a natural 0.5 coupling of yaw to the hand's azimuth;
* the resting (non-controlling) hand holds its controller in front of the hip and drifts a
  little: Ornstein–Uhlenbeck sway, σ = 1.5 cm, 3°, time constant 2 s;
* the head (headset) sits 9 cm in front of and 0.066 H above the neck pivot (chin height); the
  torso sways (OU, σ = 1 cm, τ = 3 s — quiet-standing postural sway is ~1 cm), the head turns
  toward the moving hand with gain 0.3 and a 0.3 s lag, plus OU jitter of 2° (τ = 1 s);
* the demonstrator faces the scene: ``facing_yaw ~ N(0, 5°)``, standing position ``N(0, 0.3 m)``;
* Vive tracking noise: white, σ = 1 mm per axis and 0.5° rotation (lighthouse tracking is
  sub-millimetre to ~2 mm static, a fraction of a degree);
* rare tracking glitches per device, Poisson with one per 60 s on average: half "freeze"
  (occlusion: SteamVR holds the last pose, 0.1–0.5 s), half "jump" (reflection/IMU drift: an
  offset of 2–8 cm for 0.05–0.2 s).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from mimic.config import require
from mimic.data.kinds.vive_baxter import neutral_controller_rotation, side_sign

# Drillis & Contini fractions of stature H (see module docstring).
SHOULDER_HEIGHT_H = 0.818
CHIN_HEIGHT_H = 0.870
EYE_ABOVE_CHIN_H = 0.066
SHOULDER_WIDTH_H = 0.259
UPPER_ARM_H = 0.186
FOREARM_H = 0.146
HAND_H = 0.108
STATURE_MEAN_M, STATURE_SD_M, STATURE_RANGE_M = 1.70, 0.09, (1.50, 1.95)
PROPORTION_SD = 0.03
HEADSET_FORWARD_M = 0.09
VIVE_POS_NOISE_M = 1e-3
VIVE_ROT_NOISE_RAD = np.deg2rad(0.5)
GLITCH_RATE_HZ = 1.0 / 60.0


@dataclass(frozen=True)
class Population:
    """The demonstrator population and the Vive (``[vive-baxter.population]`` of a recipe).

    The defaults are the module docstring's values and reasons; ranges admit any plausible adult
    population and tracking setup, so another population can be studied without patching code.
    """

    stature_mean_m: float = STATURE_MEAN_M  # mean stature (pooled adults 1.70 m); 1.2..2.1
    stature_sd_m: float = STATURE_SD_M  # stature SD (pooled adults 0.09 m); 0..0.3
    stature_min_m: float = STATURE_RANGE_M[0]  # truncation of the stature draw
    stature_max_m: float = STATURE_RANGE_M[1]
    proportion_sd: float = PROPORTION_SD  # individual factor SD of each segment fraction; 0..0.15
    vive_pos_noise_m: float = VIVE_POS_NOISE_M  # white tracking noise per axis; 0..0.02 m
    vive_rot_noise_deg: float = 0.5  # white tracking noise (rotation); 0..5 degrees
    glitch_rate_hz: float = GLITCH_RATE_HZ  # tracking glitches per device per second; 0..1

    def __post_init__(self) -> None:
        problems = [
            f"{k} must be in [{lo}, {hi}], got {getattr(self, k)}"
            for k, lo, hi in (
                ("stature_mean_m", 1.2, 2.1),
                ("stature_sd_m", 0.0, 0.3),
                ("stature_min_m", 1.0, 2.3),
                ("stature_max_m", 1.0, 2.3),
                ("proportion_sd", 0.0, 0.15),
                ("vive_pos_noise_m", 0.0, 0.02),
                ("vive_rot_noise_deg", 0.0, 5.0),
                ("glitch_rate_hz", 0.0, 1.0),
            )
            if not lo <= getattr(self, k) <= hi
        ]
        if not self.stature_min_m <= self.stature_mean_m <= self.stature_max_m:
            problems.append(
                f"stature_mean_m {self.stature_mean_m} must lie in [stature_min_m, stature_max_m] = "
                f"[{self.stature_min_m}, {self.stature_max_m}]"
            )
        require(not problems, "population: " + "; ".join(problems))

    @property
    def vive_rot_noise_rad(self) -> float:
        return float(np.deg2rad(self.vive_rot_noise_deg))


@dataclass(frozen=True)
class OperatorBody:
    """One demonstrator's dimensions (metres) and stance in the room."""

    demonstrator_id: int
    stature_m: float
    shoulder_height_m: float
    shoulder_half_width_m: float
    chin_height_m: float
    eye_above_chin_m: float
    upper_arm_m: float
    forearm_m: float
    hand_m: float
    standing_xy_m: tuple[float, float]
    facing_yaw_rad: float

    @property
    def reach_m(self) -> float:
        """Shoulder → controller grip (mid-hand) with the arm straight."""
        return self.upper_arm_m + self.forearm_m + 0.5 * self.hand_m

    def shoulder_b(self, arm: str) -> np.ndarray:
        """Shoulder joint centre in the body frame (3,)."""
        return np.array([0.0, side_sign(arm) * self.shoulder_half_width_m, self.shoulder_height_m])

    def neck_b(self) -> np.ndarray:
        return np.array([0.0, 0.0, self.chin_height_m])

    def T_world_body(self) -> tuple[np.ndarray, Rotation]:
        x, y = self.standing_xy_m
        return np.array([x, y, 0.0]), Rotation.from_euler("z", self.facing_yaw_rad)

    def to_json(self) -> dict[str, float | int | list[float]]:
        d = {k: getattr(self, k) for k in self.__dataclass_fields__}
        d["standing_xy_m"] = list(self.standing_xy_m)
        d["reach_m"] = self.reach_m
        return d


def sample_body(
    demonstrator_id: int, rng: np.random.Generator, population: Population | None = None
) -> OperatorBody:
    """Draw one demonstrator from the adult population model (module docstring)."""
    pop = population or Population()
    H = float(np.clip(rng.normal(pop.stature_mean_m, pop.stature_sd_m), pop.stature_min_m, pop.stature_max_m))
    f = 1.0 + pop.proportion_sd * rng.standard_normal(6)
    return OperatorBody(
        demonstrator_id=demonstrator_id,
        stature_m=H,
        shoulder_height_m=SHOULDER_HEIGHT_H * H * f[0],
        shoulder_half_width_m=0.5 * SHOULDER_WIDTH_H * H * f[1],
        chin_height_m=CHIN_HEIGHT_H * H * f[2] ** 0.3,
        eye_above_chin_m=EYE_ABOVE_CHIN_H * H,
        upper_arm_m=UPPER_ARM_H * H * f[3],
        forearm_m=FOREARM_H * H * f[4],
        hand_m=HAND_H * H * f[5],
        standing_xy_m=(float(rng.normal(0, 0.3)), float(rng.normal(0, 0.3))),
        facing_yaw_rad=float(np.deg2rad(rng.normal(0.0, 5.0))),
    )


# -- motion ---------------------------------------------------------------------------------------


def ou_process(
    rng: np.random.Generator, n: int, dim: int, sigma: float, tau_s: float, dt_s: float
) -> np.ndarray:
    """Stationary Ornstein–Uhlenbeck samples ``(n, dim)``: std ``sigma``, correlation time ``tau_s``."""
    a = np.exp(-dt_s / tau_s)
    out = np.empty((n, dim))
    x = sigma * rng.standard_normal(dim)
    s = sigma * np.sqrt(1 - a * a)
    for i in range(n):
        out[i] = x
        x = a * x + s * rng.standard_normal(dim)
    return out


def min_jerk_path(waypoints: np.ndarray, durations_s: np.ndarray, n: int, dt_s: float) -> np.ndarray:
    """Minimum-jerk interpolation ``s(τ) = 10τ³ − 15τ⁴ + 6τ⁵`` through ``waypoints (K, d)``; ``(n, d)``.

    Segment k runs from ``waypoints[k]`` to ``waypoints[k+1]`` in ``durations_s[k]`` seconds; after
    the last waypoint the path holds.
    """
    t = np.arange(n) * dt_s
    starts = np.concatenate([[0.0], np.cumsum(durations_s)])
    k = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(durations_s) - 1)
    tau = np.clip((t - starts[k]) / durations_s[k], 0.0, 1.0)
    s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    return waypoints[k] + s[:, None] * (waypoints[k + 1] - waypoints[k])


def random_hand_waypoints(
    body: OperatorBody, arm: str, start_b: np.ndarray, n_segments: int, rng: np.random.Generator
) -> np.ndarray:
    """``(n_segments + 1, 6)`` waypoints: hand position (body frame) and wrist roll/pitch/yaw (rad)."""
    k = n_segments
    az = np.deg2rad(rng.uniform(-35.0, 80.0, k))
    el = np.deg2rad(rng.uniform(-55.0, 45.0, k))
    r = body.reach_m * rng.uniform(0.40, 0.95, k)
    d = np.stack([np.cos(el) * np.cos(az), side_sign(arm) * np.cos(el) * np.sin(az), np.sin(el)], axis=1)
    pos = body.shoulder_b(arm) + r[:, None] * d
    wrist = np.deg2rad(
        np.stack([rng.uniform(-40, 40, k), rng.uniform(-30, 30, k), rng.uniform(-30, 30, k)], axis=1)
    )
    first = np.concatenate([start_b, np.zeros(3)])
    return np.vstack([first, np.concatenate([pos, wrist], axis=1)])


def controlling_hand_motion(
    body: OperatorBody, arm: str, start_b: np.ndarray, n: int, dt_s: float, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """The controlling hand's true path: ``(pos_b (n, 3), rotvec_b (n, 3))`` in the body frame."""
    n_segments = int(n * dt_s / 2.0) + 2
    wp = random_hand_waypoints(body, arm, start_b, n_segments, rng)
    dur = rng.uniform(2.0, 5.0, n_segments)
    path = min_jerk_path(wp, dur, n, dt_s)
    pos_b = path[:, :3]
    rel = pos_b - body.shoulder_b(arm)
    azimuth = np.arctan2(side_sign(arm) * rel[:, 1], rel[:, 0]) - np.arctan2(
        side_sign(arm) * (start_b - body.shoulder_b(arm))[1], (start_b - body.shoulder_b(arm))[0]
    )
    wrist = Rotation.from_euler("xyz", path[:, 3:]) * Rotation.from_euler(
        "z", side_sign(arm) * 0.5 * azimuth[:, None]
    )
    R = neutral_controller_rotation(arm) * wrist
    return pos_b, R.as_rotvec()


def resting_hand_motion(
    body: OperatorBody, arm: str, n: int, dt_s: float, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """The non-controlling hand in front of the hip with a small OU drift: ``(pos_b, rotvec_b)``."""
    L = body.reach_m
    rest = body.shoulder_b(arm) + np.array([0.30 * L, -side_sign(arm) * 0.05, -0.75 * L])
    pos_b = rest + ou_process(rng, n, 3, 0.015, 2.0, dt_s)
    R = neutral_controller_rotation(arm) * Rotation.from_rotvec(
        ou_process(rng, n, 3, np.deg2rad(3.0), 2.0, dt_s)
    )
    return pos_b, R.as_rotvec()


def headset_motion(
    body: OperatorBody, hand_b: np.ndarray, dt_s: float, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Headset ``(pos_b (n,3), rotvec_b (n,3))``: torso sway + head turning toward the moving hand."""
    n = len(hand_b)
    torso = ou_process(rng, n, 3, 0.01, 3.0, dt_s) * np.array([1.0, 1.0, 0.3])
    neck = body.neck_b() + torso
    look = hand_b - neck
    yaw = 0.3 * np.arctan2(look[:, 1], look[:, 0])
    pitch = 0.3 * -np.arctan2(look[:, 2], np.linalg.norm(look[:, :2], axis=1))
    lag = round(0.3 / dt_s)
    yaw = np.concatenate([np.full(lag, yaw[0]), yaw[: n - lag]])[:n]
    pitch = np.concatenate([np.full(lag, pitch[0]), pitch[: n - lag]])[:n]
    jitter = ou_process(rng, n, 3, np.deg2rad(2.0), 1.0, dt_s)
    R = Rotation.from_euler("zy", np.stack([yaw, pitch], axis=1)) * Rotation.from_rotvec(jitter)
    pos_b = neck + R.apply(np.array([HEADSET_FORWARD_M, 0.0, body.eye_above_chin_m]))
    return pos_b, R.as_rotvec()


# -- the Vive --------------------------------------------------------------------------------------


def body_to_world(body: OperatorBody, pos_b: np.ndarray, rotvec_b: np.ndarray) -> np.ndarray:
    """Body-frame poses → room-frame 7-D poses ``(n, 7)`` (x y z qx qy qz qw), quaternion w ≥ 0."""
    p0, R0 = body.T_world_body()
    pos_w = p0 + R0.apply(pos_b)
    quat = (R0 * Rotation.from_rotvec(rotvec_b)).as_quat()
    quat *= np.where(quat[:, 3:4] < 0, -1.0, 1.0)
    return np.concatenate([pos_w, quat], axis=1)


def vive_measure(
    pose_w: np.ndarray, dt_s: float, rng: np.random.Generator, population: Population | None = None
) -> tuple[np.ndarray, int]:
    """What the Vive reports for a true pose track ``(n, 7)``: noise + rare glitches; also the glitch count."""
    pop = population or Population()
    n = len(pose_w)
    out = pose_w.copy()
    out[:, :3] += pop.vive_pos_noise_m * rng.standard_normal((n, 3))
    noise = Rotation.from_rotvec(pop.vive_rot_noise_rad * rng.standard_normal((n, 3)) / np.sqrt(3.0))
    out[:, 3:] = (noise * Rotation.from_quat(pose_w[:, 3:])).as_quat()
    n_glitch = rng.poisson(pop.glitch_rate_hz * n * dt_s)
    for _ in range(n_glitch):
        i = int(rng.integers(1, max(n - 1, 2)))
        if rng.random() < 0.5:  # freeze: the last pose is held
            m = int(rng.uniform(0.1, 0.5) / dt_s)
            out[i : i + m] = out[i - 1]
        else:  # jump: a spurious offset
            m = max(1, int(rng.uniform(0.05, 0.2) / dt_s))
            d = rng.standard_normal(3)
            out[i : i + m, :3] += rng.uniform(0.02, 0.08) * d / np.linalg.norm(d)
    out[:, 3:] *= np.where(out[:, 6:7] < 0, -1.0, 1.0)
    return out, int(n_glitch)
