"""Can a person drive it? The controllability of a correspondence, measured through the whole map.

A teleoperator closes the loop by eye: they move the hand in the direction the gripper should go.
That converges only where the local map from hand to gripper is well-conditioned and points the
right way, and it holds still only if a still hand gives a still gripper. Over points of the
operator's hand range (``observation.state`` rows), with ``grip(state) -> gripper position (3,)``
any correspondence — a learned model with its IK and the forward kinematics, an IK baseline, the
oracle — this module measures:

* the **local Jacobian** ``J = ∂ grip / ∂ hand`` (3 × 3, central differences of ``step_m`` on the
  controlling controller's position, through everything ``grip`` does): its smallest singular value
  (m of gripper per m of hand; 0: some hand motion does not move the gripper) and whether it has an
  eigenvalue with non-positive real part (a hand motion that moves the gripper *against* itself:
  a visual servo through it diverges along that direction). The hand's frame (the room's axes,
  the headset's position subtracted: x forward, z up) and Baxter's base frame share their axes for
  an operator facing the scene; a person's facing yaw (``N(0, 5°)``) turns them by a few degrees,
  which moves no eigenvalue across 0 (on the default operators, undoing the yaw changes no point's
  sign). An IK map (the oracle, calibrated IK) has non-positive points where the hand pose asks
  for more than the arm can do: at the far edge of the range neither posture-IK solve reaches the
  pose (position and orientation together; 0.4–3.7 cm off), the fallback keeps the one nearer the
  habit posture, not the one nearer the pose, and the two samples of a central difference land on
  different failed solves — the gripper really does move against the hand there;
* the **sensitivity to the other controller**: ``‖∂ grip / ∂ other hand‖₂`` (the true map: 0);
* the **hand-still jitter**: the RMS distance of the gripper from its mean while a resting hand
  drifts (``drift``: a sequence of position offsets added to one controller), separately for the
  controlling and the other controller;
* the **offset from a reference** (calibrated IK): the mean ``‖grip(s) − ref(s)‖``.

:func:`controllability` computes them all; :func:`jacobians` and :func:`hand_still_jitter` are the
pieces. ``mimic eval correspondence`` reports them per model, and the teleoperation report can call
the same function on its own operators.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np

from mimic.data.kinds.vive_baxter import STATE_SLICES
from mimic.robots.baxter_model import baxter_kinematics, hand_frame, joint_names, neutral_q

Grip = Callable[[np.ndarray], np.ndarray]  # observation.state (14,) -> gripper position (3,)
STEP_M = (
    0.01  # finite-difference step on the hand (1 cm: above the IK tolerance, below the range's curvature)
)


@dataclass(frozen=True)
class Controllability:
    """The numbers of :func:`controllability` over ``n_points`` states."""

    n_points: int
    sigma_min_median: float  # median smallest singular value of ∂grip/∂hand (m/m)
    sigma_min_p10: float  # its 10th percentile
    nonpositive_eig_share: float  # share of points whose J has an eigenvalue with Re ≤ 0
    other_gain_median: float  # median ‖∂grip/∂other hand‖₂ (m/m)
    jitter_own_m: float  # RMS gripper motion while the controlling hand drifts (nan: not measured)
    jitter_other_m: float  # ... while the other hand drifts
    offset_m: float  # mean distance from the reference map's gripper (nan: no reference)

    def as_dict(self) -> dict[str, float]:
        return {k: float(v) for k, v in asdict(self).items()}


def _columns(arm: str) -> tuple[np.ndarray, np.ndarray]:
    own, other = STATE_SLICES[arm], STATE_SLICES["left" if arm == "right" else "right"]
    return np.arange(own.start, own.start + 3), np.arange(other.start, other.start + 3)


def jacobian_at(grip: Grip, state: np.ndarray, cols: np.ndarray, step_m: float = STEP_M) -> np.ndarray:
    """``∂ grip / ∂ state[cols]`` (3 × len(cols)) by central differences of ``step_m``."""
    J = np.empty((3, len(cols)))
    for k, c in enumerate(cols):
        up, down = state.copy(), state.copy()
        up[c] += step_m
        down[c] -= step_m
        J[:, k] = (np.asarray(grip(up)) - np.asarray(grip(down))) / (2.0 * step_m)
    return J


def jacobians(
    grip: Grip, states: np.ndarray, arm: str = "right", step_m: float = STEP_M
) -> tuple[np.ndarray, np.ndarray]:
    """Per state: ``J_own (n, 3, 3)`` (controlling hand) and ``J_other (n, 3, 3)`` (the other hand)."""
    own, other = _columns(arm)
    S = np.atleast_2d(np.asarray(states, dtype=np.float64))
    J_own = np.stack([jacobian_at(grip, s, own, step_m) for s in S])
    J_other = np.stack([jacobian_at(grip, s, other, step_m) for s in S])
    return J_own, J_other


def hand_still_jitter(grip: Grip, state: np.ndarray, drift: np.ndarray, cols: np.ndarray) -> float:
    """RMS distance (m) of the gripper from its mean while ``state[cols]`` drifts by ``drift (m, 3)``."""
    G = []
    for d in np.asarray(drift, dtype=np.float64):
        s = np.asarray(state, dtype=np.float64).copy()
        s[cols] += d
        G.append(np.asarray(grip(s)))
    P = np.asarray(G)
    return float(np.sqrt(np.mean(np.sum((P - P.mean(0)) ** 2, axis=1))))


def controllability(
    grip: Grip,
    states: np.ndarray,
    arm: str = "right",
    *,
    drift: np.ndarray | None = None,
    reference: Grip | None = None,
    step_m: float = STEP_M,
) -> Controllability:
    """All of the module docstring's numbers over ``states`` (jitter averaged in the mean-square
    sense over the states, each with the same ``drift``; nan where ``drift``/``reference`` is None)."""
    S = np.atleast_2d(np.asarray(states, dtype=np.float64))
    J_own, J_other = jacobians(grip, S, arm, step_m)
    smin = np.linalg.svd(J_own, compute_uv=False)[:, -1]
    eig = np.linalg.eigvals(J_own)
    nonpos = np.any(eig.real <= 0.0, axis=1)
    other_gain = np.linalg.svd(J_other, compute_uv=False)[:, 0]
    own_cols, other_cols = _columns(arm)
    nan = float("nan")
    jit_own = jit_other = nan
    if drift is not None:
        jit_own = float(np.sqrt(np.mean([hand_still_jitter(grip, s, drift, own_cols) ** 2 for s in S])))
        jit_other = float(np.sqrt(np.mean([hand_still_jitter(grip, s, drift, other_cols) ** 2 for s in S])))
    offset = nan
    if reference is not None:
        offset = float(np.mean([np.linalg.norm(np.asarray(grip(s)) - np.asarray(reference(s))) for s in S]))
    return Controllability(
        len(S), float(np.median(smin)), float(np.percentile(smin, 10)), float(np.mean(nonpos)),
        float(np.median(other_gain)), jit_own, jit_other, offset,
    )  # fmt: skip


def policy_grip(predict: Callable[[np.ndarray], np.ndarray], arm: str = "right") -> Grip:
    """``grip`` of a joint-space predictor ``state (14,) -> arm joints (7,)``: its FK hand position."""
    kin = baxter_kinematics()
    idx = kin.joint_indices(joint_names(arm))
    frame = hand_frame(arm)
    q = neutral_q()

    def grip(state: np.ndarray) -> np.ndarray:
        q[idx] = np.asarray(predict(state), dtype=np.float64).reshape(7)
        return kin.fk(q, frame)[0]

    return grip
