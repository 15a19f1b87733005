"""The operator's task phases: a pushed box is re-targeted where it lies, a fallen one ends the trial;
what a trial's account counts (per phase, the box's displacement before the grasp, the failure cause)."""

from __future__ import annotations

import numpy as np
import pytest

from mimic.robots import baxter_pick_place as scene
from mimic.sources.vive_body import Population
from mimic.teleop.operator import HandRange, Operator, Seen
from mimic.teleop.pick_place import operator_bodies
from mimic.teleop.pick_place_phases import (
    GAVE_UP,
    PRE_GRASP_M,
    PUSHED_M,
    TrialAccount,
    advance,
    box_off_table,
    phase_goal,
)

BOX = np.array([0.0, -0.4, scene.TABLE_TOP_Z_M + scene.BOX_HALF_M])
B = np.array([0.0, -0.1, BOX[2]])


def _op() -> Operator:
    return Operator(operator_bodies(1, 0)[0], 0.01, np.random.default_rng(0))


def test_a_box_pushed_during_the_descent_is_re_approached_where_it_lies():
    op = _op()
    above = BOX + np.array([0.0, 0.0, PRE_GRASP_M])
    assert advance(op, Seen(above, np.eye(3), BOX), 0.01, 0.1, 0.01) is None and op.phase == "descend"
    moved = BOX + np.array([0.6 * PUSHED_M, 0.0, 0.0])  # nudged less than PUSHED_M: keep descending
    advance(op, Seen(BOX + np.array([0, 0, 0.03]), np.eye(3), moved), 0.03, 0.1, 0.01)
    assert op.phase == "descend"
    pushed = BOX + np.array([0.0, 1.2 * PUSHED_M, 0.0])
    advance(op, Seen(BOX + np.array([0, 0, 0.03]), np.eye(3), pushed), 0.03, 0.1, 0.01)
    assert op.phase == "reach" and op.retargets == 1 and op.retries == 0
    seen = Seen(pushed + np.array([0.1, 0.0, 0.1]), np.eye(3), pushed)
    goal = phase_goal(op, seen, B, BOX)
    assert goal[:2] == pytest.approx(pushed[:2])  # the new goal is above the box where it now lies
    assert goal[2] > pushed[2] + PRE_GRASP_M


def test_an_operator_whose_box_fell_off_the_table_gives_up():
    op = _op()
    op.phase = "carry"
    fallen = np.array([0.3, -0.7, scene.TABLE_TOP_Z_M - 0.05])
    grip = np.array([0.1, -0.3, 1.0])
    assert advance(op, Seen(grip, np.eye(3), fallen), 0.2, 0.1, 0.01) == "open"
    assert op.phase == GAVE_UP
    assert advance(op, Seen(grip, np.eye(3), fallen), 0.2, 0.1, 0.01) is None and op.phase == GAVE_UP
    assert phase_goal(op, Seen(grip, np.eye(3), fallen), B, BOX) == pytest.approx(grip)  # the hand stays


def test_the_account_counts_each_phase_and_the_push_before_the_first_grasp():
    op = _op()
    acc = TrialAccount(BOX.copy())
    op.at_boundary, op.at_wrist_limit = True, False
    for err in (0.10, 0.05, 0.07):
        acc.frame(op, "reach", err, 0.01)
    op.at_boundary, op.at_wrist_limit = False, True
    acc.frame(op, "descend", 0.02, 0.01)
    acc.box(BOX + np.array([0.03, 0.0, 0.0]))
    acc.box(BOX + np.array([0.01, 0.0, 0.0]))
    op.phase = "grasp"
    acc.gripper(op, "close")
    acc.box(BOX + np.array([0.2, 0.0, 0.0]))  # carried: no longer "before the grasp"
    reach = acc.phases["reach"].to_json()
    assert reach["seconds"] == pytest.approx(0.03) and reach["closest_m"] == 0.05
    assert reach["boundary_s"] == pytest.approx(0.03) and reach["wrist_limit_s"] == 0.0
    assert acc.phases["descend"].to_json()["wrist_limit_s"] == pytest.approx(0.01)
    assert acc.pushed_m == pytest.approx(0.03) and acc.u_grasp is not None
    u = (op.hand_b - op.body.shoulder_b("right")) / op.body.reach_m
    assert acc.u_grasp == pytest.approx(u.tolist())
    assert acc.cause(False, "lift") == "box pushed" and acc.cause(True, "retreat") == ""
    acc.box(np.array([0.5, -0.9, 0.3]))
    assert acc.cause(False, GAVE_UP) == "box off table"
    assert TrialAccount(BOX.copy()).cause(False, "reach") == "time limit"


def test_the_operator_reports_when_the_range_stops_the_hand_and_the_wrist():
    hr = HandRange(np.array([0.2, -0.3, -0.4]), np.array([0.6, 0.1, 0.2]), 0.3)
    op = Operator(operator_bodies(1, 0)[0], 0.01, np.random.default_rng(0), hand_range=hr)
    grip = np.array([0.5, -0.4, 1.0])
    op.servo(grip + np.array([0.0, 0.0, 0.01]), np.eye(3), Seen(grip, np.eye(3), np.zeros(3)))
    assert not op.at_boundary
    R_far = np.array([[-1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]])
    for _ in range(300):
        op.servo(grip + np.array([0.0, 0.0, 3.0]), R_far, Seen(grip, np.eye(3), np.zeros(3)))
    assert op.at_boundary and op.at_wrist_limit


def test_operators_come_from_the_given_population_and_its_vive():
    tall = Population(stature_mean_m=1.9, stature_sd_m=0.0)
    bodies = operator_bodies(3, 0, tall)
    assert [b.stature_m for b in bodies] == pytest.approx([1.9] * 3)
    quiet = Population(vive_pos_noise_m=0.0, vive_rot_noise_deg=0.0)
    a = Operator(bodies[0], 0.01, np.random.default_rng(5), population=quiet)
    b = Operator(bodies[0], 0.01, np.random.default_rng(5), population=Population(vive_pos_noise_m=0.01))
    sa, sb = a.vive_state(), b.vive_state()
    assert 0.003 < np.abs(sa[7:10] - sb[7:10]).max() < 0.06  # same sway, 1 cm of Vive noise in one


def test_place_hand_puts_the_hand_inside_the_range_with_the_wrist_relaxed():
    hr = HandRange(np.array([0.2, -0.3, -0.4]), np.array([0.6, 0.1, 0.2]), 0.3)
    op = Operator(operator_bodies(1, 0)[0], 0.01, np.random.default_rng(0), hand_range=hr)
    op.place_hand(np.array([0.5, 0.0, -0.1]))
    u = (op.hand_b - op.body.shoulder_b("right")) / op.body.reach_m
    assert u == pytest.approx([0.5, 0.0, -0.1])
    op.place_hand(np.array([0.9, 0.5, -0.1]))  # outside: kept at the range's faces
    u = (op.hand_b - op.body.shoulder_b("right")) / op.body.reach_m
    assert u == pytest.approx([0.6, 0.1, -0.1])


def test_a_box_pressed_into_the_table_is_not_off_it_but_one_past_the_edge_is():
    top = scene.TABLE_TOP_Z_M
    assert not box_off_table(np.array([-0.12, -0.49, top - 0.004]))  # pressed 2.4 cm down by the gripper
    assert box_off_table(np.array([-0.12, -0.49, top - 0.03]))
    assert box_off_table(np.array([-0.12, -0.61, top + 0.02]))  # centre past the table's right edge
    assert not box_off_table(np.array([0.39, 0.59, top + 0.02]))
