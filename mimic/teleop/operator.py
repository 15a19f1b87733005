"""A simulated VR teleoperator: sees the scene ~200 ms late and moves the Vive controllers to servo the gripper.

The operator is a demonstrator body (:mod:`mimic.sources.vive_body`) holding the right controller.
Every Vive frame it looks at what the headset shows — the gripper's grip site and the box, as they
were ``delay_s`` = 0.2 s ago (visual-feedback latency of VR teleoperation: display pipeline + human
visual reaction) — and moves the hand in its own body frame:

    v_h = clip(k_p · (L_h / L_b) · (g − p̂_grip), v_max),      ω_h = clip(k_r · log(R_g R̂_gripᵀ), ω_max)

i.e. a proportional visual servo (human manual tracking behaves like a delayed proportional
controller, McRuer's crossover model) with ``k_p`` = 2.5 /s and ``k_r`` = 2 /s (k·delay ≈ 0.5 rad,
stable), hand speed ≤ 0.4 m/s and wrist speed ≤ 1.5 rad/s; ``L_h / L_b`` is the operator's learned
sense of scale (own reach over Baxter's). The goal ``g`` comes from the task phase: above the box,
down to it, close the trigger, lift, carry above B, lower, open. The rotation goal keeps the gripper
pointing down. The resting left hand and the head sway as in the demonstration generator; the Vive
adds its 1 mm / 0.5° noise.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from mimic.sources import vive_body as vb
from mimic.sources.vive import relative_state
from mimic.sources.vive_trainer import baxter_arm_geometry, human_start_b

K_P, K_R = 2.5, 2.0  # visual-servo gains (1/s)
V_MAX_M_S, W_MAX_RAD_S = 0.4, 1.5
PHASES = ("reach", "descend", "grasp", "lift", "carry", "lower", "release", "retreat", "done")


@dataclass
class Seen:
    """What the operator perceives (world frame): grip site position/rotation, box position."""

    grip_m: np.ndarray
    R_grip: np.ndarray
    box_m: np.ndarray


@dataclass
class Operator:
    """The teleoperator's body, hand state and task phase."""

    body: vb.OperatorBody
    dt_s: float
    rng: np.random.Generator
    delay_s: float = 0.2
    hand_b: np.ndarray = field(init=False)  # controlling (right) hand position, body frame
    R_hand: Rotation = field(init=False)  # controlling hand orientation, body frame
    phase: str = "reach"
    phase_t: float = 0.0
    gripper_closed: bool = False

    def __post_init__(self) -> None:
        # ready posture: the demonstration start (elbow at 90°) with the hand raised 15 cm, so that
        # the robot, engaged at this pose, starts above the table
        self.hand_b = human_start_b(self.body, "right") + np.array([0.0, 0.0, 0.15])
        self.R_hand = vb.neutral_controller_rotation("right")
        n = int(self.delay_s / self.dt_s)
        self._seen: deque[Seen] = deque(maxlen=max(n, 1))
        self._hand_hist: deque[np.ndarray] = deque(
            [self.hand_b.copy()] * int(0.3 / self.dt_s), maxlen=int(0.3 / self.dt_s)
        )
        self._scale = self.body.reach_m / baxter_arm_geometry("right").reach_m
        self._sway = {k: np.zeros(3) for k in ("torso", "rest_p", "rest_r", "head")}

    def see(self, seen: Seen) -> Seen:
        """Push the current scene; return what reaches the operator's awareness now (``delay_s`` old)."""
        self._seen.append(seen)
        return self._seen[0]

    def _ou(self, key: str, sigma: float, tau_s: float) -> np.ndarray:
        a = np.exp(-self.dt_s / tau_s)
        self._sway[key] = a * self._sway[key] + sigma * np.sqrt(1 - a * a) * self.rng.standard_normal(3)
        return self._sway[key]

    def servo(self, goal_m: np.ndarray, R_goal: np.ndarray, seen: Seen) -> None:
        """One Vive frame of the visual servo (module docstring)."""
        v = K_P * self._scale * (goal_m - seen.grip_m)
        speed = np.linalg.norm(v)
        if speed > V_MAX_M_S:
            v *= V_MAX_M_S / speed
        # the operator moves the hand in its own body frame as it wants the gripper to move in the
        # robot's frame (the body and base frames are aligned by the workspace map: x forward, z up)
        self.hand_b = self._clip_reach(self.hand_b + v * self.dt_s)
        w = K_R * Rotation.from_matrix(R_goal @ seen.R_grip.T).as_rotvec()
        wn = np.linalg.norm(w)
        if wn > W_MAX_RAD_S:
            w *= W_MAX_RAD_S / wn
        self.R_hand = Rotation.from_rotvec(w * self.dt_s) * self.R_hand
        self._hand_hist.append(self.hand_b.copy())

    def _clip_reach(self, p_b: np.ndarray) -> np.ndarray:
        s = self.body.shoulder_b("right")
        d = p_b - s
        r = np.linalg.norm(d)
        lo, hi = 0.3 * self.body.reach_m, 0.98 * self.body.reach_m
        return s + d * np.clip(r, lo, hi) / max(r, 1e-9)

    def vive_state(self) -> np.ndarray:
        """``observation.state`` (14,) the Vive reports now (noise included)."""
        b = self.body
        rest = (
            b.shoulder_b("left")
            + np.array([0.30 * b.reach_m, -0.05, -0.75 * b.reach_m])
            + self._ou("rest_p", 0.015, 2.0)
        )
        R_rest = vb.neutral_controller_rotation("left") * Rotation.from_rotvec(
            self._ou("rest_r", np.deg2rad(3.0), 2.0)
        )
        neck = b.neck_b() + self._ou("torso", 0.01, 3.0) * np.array([1.0, 1.0, 0.3])
        look = self._hand_hist[0] - neck
        R_head = Rotation.from_euler(
            "zy", [0.3 * np.arctan2(look[1], look[0]), -0.3 * np.arctan2(look[2], np.linalg.norm(look[:2]))]
        )
        R_head = R_head * Rotation.from_rotvec(self._ou("head", np.deg2rad(2.0), 1.0))
        head = neck + R_head.apply([vb.HEADSET_FORWARD_M, 0.0, b.eye_above_chin_m])
        poses = {
            k: vb.body_to_world(b, p[None], r.as_rotvec()[None])[0]
            for k, (p, r) in {
                "right": (self.hand_b, self.R_hand),
                "left": (rest, R_rest),
                "headset": (head, R_head),
            }.items()
        }
        for k in poses:
            poses[k][:3] += vb.VIVE_POS_NOISE_M * self.rng.standard_normal(3)
            noise = Rotation.from_rotvec(vb.VIVE_ROT_NOISE_RAD * self.rng.standard_normal(3) / np.sqrt(3.0))
            poses[k][3:] = (noise * Rotation.from_quat(poses[k][3:])).as_quat()
        return relative_state(poses["left"], poses["right"], poses["headset"])

    def truth(self) -> tuple[np.ndarray, np.ndarray]:
        """The true controlling-hand pose (body frame): ``(pos (3,), rotvec (3,))`` — for the true-IK oracle."""
        return self.hand_b.copy(), self.R_hand.as_rotvec()
