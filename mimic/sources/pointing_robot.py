"""Baxter's side of the pointing stand-in: ball layouts, the linear-regression correspondence, the arm.

* **Layouts** — 10 balls hung in front of Baxter's right arm, 5 on each side of the arm's neutral
  position (an outer and an inner group), at least ``min_sep_m`` apart, each reachable (checked by
  IK). One layout for training; the test layout re-hangs them at new positions (thesis §3.4.1).
* **Correspondence** — as in Schultz et al.: a linear regression from the Kinect skeleton to
  Baxter's 7 right-arm joints, fitted to calibration pairs in which a second person moved Baxter's
  arm in zero-gravity mode in synchrony with the operator. The calibration pairs are generated
  here by sampling hand targets in the workspace, solving Baxter's IK (pinocchio, the same MJCF
  MuJoCo simulates) and posing the calibration operator's arm at the corresponding point of their
  own workspace. A linear map of a non-linear IK is imperfect, which is why operators must correct.
* **Arm** — Baxter's joint position controller tracks the command as a first-order lag with a
  joint-speed limit (τ = 0.2 s, 1.5 rad/s), so noisy skeleton commands are smoothed, as on the robot.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from mimic.data.kinds.pointing import N_GOALS
from mimic.errors import SimulationError
from mimic.robots.baxter_model import baxter_kinematics, hand_frame, joint_names, neutral_q
from mimic.sources.pointing_human import R_KINECT_BODY, J, Operator, skeleton

ARM = "right"
# Robot workspace of the hand targets (robot base frame, m) and the human↔robot scale.
ROBOT_NEUTRAL_M = np.array([0.64, -0.83, 0.08])  # approx. FK of the neutral posture (checked at use)
REACH_SCALE = 1.35  # robot metres per human metre of hand displacement (Baxter arm / human arm)
FEATURE_JOINTS = ("right_shoulder", "right_elbow", "right_hand")


@lru_cache(maxsize=1)
def _arm() -> tuple[object, np.ndarray, np.ndarray]:
    kin = baxter_kinematics()
    return kin, kin.joint_indices(joint_names(ARM)), neutral_q()


def fk_hand(q_arm: np.ndarray) -> np.ndarray:
    """Right-hand position (3,) in the robot base frame for 7 arm joints (rad)."""
    kin, idx, q0 = _arm()
    q = q0.copy()
    q[idx] = q_arm
    return kin.fk(q, hand_frame(ARM))[0]  # type: ignore[attr-defined]


def ik_hand(target_m: np.ndarray, restarts: int = 2) -> tuple[np.ndarray, float]:
    """7 arm joints (rad) placing the right hand at ``target_m`` (position only) and the error (m)."""
    kin, idx, q0 = _arm()
    r = kin.ik(  # type: ignore[attr-defined]
        (np.asarray(target_m, float), np.array([0.0, 0.0, 0.0, 1.0])), hand_frame(ARM), q0,
        joints=idx, position_only=True, q_rest_rad=q0, rest_gain=0.1, restarts=restarts,
    )  # fmt: skip
    return r.q_rad[idx], float(r.pos_err_m)


def neutral_arm() -> np.ndarray:
    _, idx, q0 = _arm()
    return q0[idx].copy()


def sample_layout(rng: np.random.Generator, min_sep_m: float = 0.15) -> np.ndarray:
    """10 reachable ball positions (10, 3): 5 outer (right of the neutral hand), 5 inner."""
    boxes = [((0.62, 0.88), (-1.0, -0.62), (0.0, 0.5)), ((0.62, 0.88), (-0.45, -0.05), (0.0, 0.5))]
    balls: list[np.ndarray] = []
    for lo_hi in boxes:
        count = 0
        for _ in range(2000):
            p = np.array([rng.uniform(*r) for r in lo_hi])
            if (
                any(np.linalg.norm(p - b) < min_sep_m for b in balls)
                or np.linalg.norm(p - ROBOT_NEUTRAL_M) < 0.25
            ):
                continue
            if ik_hand(p)[1] > 0.005:
                continue
            balls.append(p)
            count += 1
            if count == N_GOALS // 2:
                break
        else:
            raise SimulationError("could not place 5 reachable, separated balls in 2000 draws")
    return np.array(balls)


def arm_features(skel_kinect: np.ndarray) -> np.ndarray:
    """Regression inputs (9,): right shoulder, elbow, hand relative to the torso, Kinect frame."""
    rel = skel_kinect[[J[n] for n in FEATURE_JOINTS]] - skel_kinect[J["torso"]]
    return rel.reshape(-1)


def human_neutral_hand(op: Operator) -> np.ndarray:
    """The operator's 'ready' hand position (body frame): forearm forward, elbow bent."""
    return op.shoulder_body() + np.array([0.25, -0.05, -0.25]) * op.height_m / 1.72


def human_target(op: Operator, robot_target_m: np.ndarray) -> np.ndarray:
    """Where the operator's internal model puts the hand to bring the robot to ``robot_target_m``."""
    return human_neutral_hand(op) + (robot_target_m - ROBOT_NEUTRAL_M) / REACH_SCALE + op.aim_bias_m


@dataclass(frozen=True)
class Correspondence:
    """``q = W [f; 1]``: linear regression from skeleton features (9) to 7 joints (rad)."""

    W: np.ndarray  # (7, 10)
    rmse_rad: float  # calibration residual

    def __call__(self, skel_kinect: np.ndarray) -> np.ndarray:
        return self.W @ np.append(arm_features(skel_kinect), 1.0)


def fit_correspondence(
    op: Operator, rng: np.random.Generator, n: int = 200, noise_m: float = 0.01
) -> Correspondence:
    """Fit the regression on ``n`` calibration pairs of operator ``op`` (ridge, λ = 1e-3)."""
    lo, hi = np.array([0.45, -1.05, -0.15]), np.array([0.92, 0.0, 0.6])
    X: list[np.ndarray] = []
    Y: list[np.ndarray] = []
    origin = np.array([0.0, 0.0, 2.2])
    while len(X) < n:
        p = rng.uniform(lo, hi)
        q, err = ik_hand(p, restarts=0)
        if err > 0.005:
            continue
        hand = human_neutral_hand(op) + (p - ROBOT_NEUTRAL_M) / REACH_SCALE
        sk = skeleton(hand, op, np.zeros(3), origin) + rng.normal(0, noise_m, (15, 3))
        X.append(np.append(arm_features(sk), 1.0))
        Y.append(q)
    Xa, Ya = np.array(X), np.array(Y)
    W = np.linalg.solve(Xa.T @ Xa + 1e-3 * np.eye(Xa.shape[1]), Xa.T @ Ya).T
    rmse = float(np.sqrt(np.mean((Xa @ W.T - Ya) ** 2)))
    return Correspondence(W, rmse)


class ArmTracker:
    """Baxter's joint position control: first-order lag (``tau_s``) with a speed limit."""

    def __init__(self, q0: np.ndarray, dt: float, tau_s: float = 0.2, vmax_rad_s: float = 1.5) -> None:
        self.q = np.array(q0, float)
        self.alpha = 1.0 - np.exp(-dt / tau_s)
        self.step_max = vmax_rad_s * dt
        _, idx, _q_full = _arm()
        kin = baxter_kinematics()
        self.lo, self.hi = kin.lower_rad[idx], kin.upper_rad[idx]

    def step(self, q_cmd: np.ndarray) -> np.ndarray:
        dq = np.clip(self.alpha * (np.clip(q_cmd, self.lo, self.hi) - self.q), -self.step_max, self.step_max)
        self.q = self.q + dq
        return self.q


def body_to_kinect(v_body: np.ndarray) -> np.ndarray:
    return R_KINECT_BODY @ v_body
