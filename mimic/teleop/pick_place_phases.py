"""The teleoperator's task in the pick-and-place: phase goals, transitions, and what each phase cost.

:func:`phase_goal` and :func:`advance` are what the simulated person (:class:`~mimic.teleop.operator.Operator`)
does on what it sees (200 ms late); :class:`TrialAccount` counts, frame by frame, what happened in a
trial, for Table IV's failure causes and per-phase figures (:mod:`mimic.teleop.pick_place_report`).

Beyond the behaviours of :mod:`mimic.teleop.operator` (dwell, lift-and-retry, time limit), a person

* **re-targets a pushed box where it lies**: the goals above and on the box follow the box as seen,
  and when the box moves more than :data:`PUSHED_M` = 1 cm during the descent (the gripper pushed
  it: a quarter of the 4 cm box, plainly visible in the headset) the person goes back up above the
  box where it now lies and comes down again rather than pushing on (counted as a re-target);
* **gives up when the box fell off the table** (its centre seen beyond the table's edge or more than
  half its side below the top): nothing in the task can bring it back, so the trial ends there and
  says so (failure cause ``box off table``).

Each parameter is set once, from what people do, never per model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from mimic.robots import baxter_pick_place as scene
from mimic.teleop.operator import DWELL_S, GRASP_TOL_M, RETRY_S, STEADY_M, Operator, Seen

PRE_GRASP_M, CARRY_M = 0.10, 0.12
PUSHED_M = 0.01  # the box moved this far (horizontal) during a descent: go back up and re-target it
PUSH_FAILURE_M = scene.BOX_HALF_M  # a failed trial whose box moved more than half its side before the grasp
GAVE_UP = "gave-up"  # the phase of a person who stopped (the box fell off the table)
_UP = np.array([0.0, 0.0, 1.0])


def phase_goal(op: Operator, seen: Seen, B: np.ndarray, grasp_box: np.ndarray) -> np.ndarray:
    """The grip-site goal of the phase; far from the target the operator aims higher (clears the box)."""
    phase = op.phase
    if phase == "reach":
        clear = min(0.4 * float(np.linalg.norm((seen.box_m - seen.grip_m)[:2])), 0.15)
        return seen.box_m + (PRE_GRASP_M + clear) * _UP
    if phase == "descend":
        return seen.box_m
    if phase == "grasp":
        return grasp_box
    if phase == "lift":
        return grasp_box + CARRY_M * _UP
    if phase in ("lower", "release"):
        return B + 0.005 * _UP
    if phase in ("carry", "retreat", "done"):
        return B + CARRY_M * _UP
    if phase == GAVE_UP:
        return seen.grip_m  # the hand stays where it is
    raise KeyError(phase)


def box_off_table(box_m: np.ndarray) -> bool:
    """Whether the box fell off the table: its centre beyond the table's edge, or a half side below its top.

    (Not merely below the top: a gripper pressing the box down sinks it a few mm into the soft contact.)
    """
    half_x, half_y = scene.TABLE_FULL_SIZE_M[0] / 2, scene.TABLE_FULL_SIZE_M[1] / 2
    beyond = abs(float(box_m[0])) > half_x or abs(float(box_m[1])) > half_y
    return bool(beyond or box_m[2] < scene.TABLE_TOP_Z_M - scene.BOX_HALF_M)


def advance(op: Operator, seen: Seen, err_m: float, rot_err: float, dt: float) -> str | None:
    """The operator's phase logic on what it sees; returns a gripper command ("close"/"open") or None.

    The behaviours and their reasons are in :mod:`mimic.teleop.operator` (dwell, lift-and-retry)
    and in this module's docstring (re-target a pushed box, give up on a fallen one).
    """
    op.phase_t += dt
    op.note_seen(seen.grip_m)
    if op.phase == GAVE_UP:
        return None
    if box_off_table(seen.box_m):
        op.phase, op.phase_t = GAVE_UP, 0.0
        return "open"
    nxt, cmd = _next_phase(op, seen, err_m, rot_err)
    if nxt is not None:
        if nxt == "descend":
            op.descent_box = seen.box_m.copy()
        op.phase, op.phase_t = nxt, 0.0
    return cmd


def _next_phase(op: Operator, seen: Seen, err_m: float, rot_err: float) -> tuple[str | None, str | None]:
    """The transition out of the current phase (phase, gripper command), or ``(None, None)``."""
    holding = np.linalg.norm(seen.box_m - seen.grip_m) < 0.05
    phase = op.phase
    if phase == "reach" and err_m < 0.025 and rot_err < 0.35:
        return "descend", None
    if phase == "descend":
        if op.descent_box is not None and np.linalg.norm((seen.box_m - op.descent_box)[:2]) > PUSHED_M:
            op.retargets += 1  # pushed it: back up above the box where it now lies
            return "reach", None
        if op.steady_on(seen.box_m, GRASP_TOL_M, STEADY_M, DWELL_S):
            return "grasp", "close"
        if op.phase_t > RETRY_S:
            op.retries += 1  # could not settle the gripper on the box: lift and try again
            return "reach", None
        return None, None
    if phase == "grasp":
        return ("lift", None) if op.phase_t > 0.8 else (None, None)
    if phase in ("lift", "carry", "lower") and not holding:
        op.retries += 1  # the box did not come up, or dropped: open, go back up, retry
        return "reach", "open"
    if phase == "lift" and err_m < 0.03:
        return "carry", None
    if phase == "carry" and err_m < 0.025:
        return "lower", None
    if phase == "lower" and (err_m < 0.012 or (op.phase_t > 5.0 and err_m < 0.02)):
        return "release", "open"
    if phase == "release" and op.phase_t > 0.6:
        return "retreat", None
    return None, None


@dataclass
class PhaseStats:
    """What one phase cost over a trial (all its visits together)."""

    seconds: float = 0.0
    closest_m: float = math.inf  # closest approach of the seen grip site to the phase's goal
    boundary_s: float = 0.0  # time the hand was held at the demonstrators' range (or the reach)
    wrist_limit_s: float = 0.0  # time the wrist was held at the demonstrators' wrist range

    def to_json(self) -> dict[str, float | None]:
        return {
            "seconds": self.seconds,
            "closest_m": None if math.isinf(self.closest_m) else self.closest_m,
            "boundary_s": self.boundary_s,
            "wrist_limit_s": self.wrist_limit_s,
        }


@dataclass
class TrialAccount:
    """Frame-by-frame record of a trial: per-phase figures, the box's displacement before the grasp."""

    A_m: np.ndarray  # where the box started
    phases: dict[str, PhaseStats] = field(default_factory=dict)
    pushed_m: float = 0.0  # largest horizontal displacement of the box from A before the first grasp
    grasped: bool = False  # the gripper has closed once
    off_table: bool = False
    u_grasp: list[float] | None = None  # the operator's hand (shoulder-relative, / reach) at the first close
    u_release: list[float] | None = None  # ... at the (last) release

    def frame(self, op: Operator, phase: str, err_m: float, dt: float) -> None:
        """Count one frame spent in ``phase`` (the phase the operator servoed in)."""
        s = self.phases.setdefault(phase, PhaseStats())
        s.seconds += dt
        s.closest_m = min(s.closest_m, err_m)
        s.boundary_s += dt if op.at_boundary else 0.0
        s.wrist_limit_s += dt if op.at_wrist_limit else 0.0

    def box(self, box_m: np.ndarray) -> None:
        """The box's true position this frame."""
        if not self.grasped:
            self.pushed_m = max(self.pushed_m, float(np.linalg.norm((box_m - self.A_m)[:2])))
        self.off_table = self.off_table or box_off_table(box_m)

    def gripper(self, op: Operator, cmd: str) -> None:
        """A gripper command: the first close ends "before the grasp"; note where the hand was."""
        u = ((op.hand_b - op.body.shoulder_b("right")) / op.body.reach_m).tolist()
        if cmd == "close" and not self.grasped:
            self.grasped, self.u_grasp = True, u
        elif cmd == "open" and op.phase == "release":
            self.u_release = u

    def cause(self, success: bool, phase: str) -> str:
        """One failure cause: ``box off table``, ``box pushed`` (before the grasp), else ``time limit``."""
        if success:
            return ""
        if self.off_table:
            return "box off table"
        if self.pushed_m > PUSH_FAILURE_M:
            return "box pushed"
        return "time limit"
