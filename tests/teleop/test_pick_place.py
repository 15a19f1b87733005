"""Closed-loop pick-and-place teleoperation: the delayed operator, Table IV, a true-IK trial that succeeds."""

from __future__ import annotations

import numpy as np
import pytest

from mimic.sources.vive_body import neutral_controller_rotation
from mimic.teleop.operator import DWELL_S, HandRange, Operator, Seen
from mimic.teleop.pick_place import operator_bodies, run_trial, true_ik_policy
from mimic.teleop.pick_place_report import TrialResult, phase_table, table4, table4_rows, wilson_interval


def test_operator_sees_the_scene_200_ms_late():
    op = Operator(operator_bodies(1, 0)[0], 0.01, np.random.default_rng(0))
    seen = [op.see(Seen(np.full(3, float(k)), np.eye(3), np.zeros(3))) for k in range(40)]
    assert seen[39].grip_m[0] == 20.0  # 20 frames = 0.2 s at 100 Hz
    state = op.vive_state()
    assert state.shape == (14,) and np.allclose(np.linalg.norm(state[3:7]), 1.0)


def test_operator_servo_moves_the_hand_toward_the_goal():
    op = Operator(operator_bodies(1, 0)[0], 0.01, np.random.default_rng(0))
    start = op.hand_b.copy()
    grip = np.array([0.5, -0.4, 1.0])
    for _ in range(10):
        op.servo(grip + np.array([0.05, 0.0, 0.0]), np.eye(3), Seen(grip, np.eye(3), np.zeros(3)))
    step = op.hand_b - start
    assert step[0] > 0 and abs(step[1]) < 1e-9 and abs(step[2]) < 1e-9


def test_table4_counts_successes_times_wilson_intervals_and_failure_causes():
    rs = [
        TrialResult(
            "mlp", 0, t, t < 4, 40.0 + t, "retreat" if t < 4 else "descend", 0.01, t, pushed_m=0.01 * t
        )
        for t in range(5)
    ]
    rs += [TrialResult("linear", 0, 0, False, 12.0, "gave-up", 0.3, 0, "box off table", 0.08, 2)]
    md = table4(rs)
    assert (
        "| mlp | 80 (4/5) | 38–96 | 41.5 ± 1.1 | time limit (descend) 1 | 2.0 / 4.0 | 10 | 0 | 80 | 41 |"
        in md
    )
    assert "| linear | 0 (0/1) | 0–79 | n/a | box off table 1 | 8.0 / 8.0 | 0 | 2 | 60 | 56 |" in md
    row = table4_rows(rs)[0]
    assert row["failed_in"] == {"descend": 1} and row["wilson95"][0] == pytest.approx(0.3755, abs=1e-3)
    assert row["causes"] == {"time limit (descend)": 1} and row["pushed_max_m"] == pytest.approx(0.04)


def test_phase_table_pools_the_visits_of_a_phase_over_trials():
    def ph(seconds: float, closest: float, boundary: float) -> dict[str, float | None]:
        return {"seconds": seconds, "closest_m": closest, "boundary_s": boundary, "wrist_limit_s": 0.5}

    rs = [
        TrialResult("mlp", 0, 0, False, 60.0, "reach", 0.2, phases={"reach": ph(50.0, 0.04, 40.0)}),
        TrialResult("mlp", 0, 1, False, 60.0, "reach", 0.2, phases={"reach": ph(10.0, 0.02, 5.0)}),
    ]
    row = table4_rows(rs)[0]["phases"]["reach"]
    assert row["mean_s"] == 30.0 and row["closest_median_m"] == pytest.approx(0.03)
    assert row["boundary_share"] == pytest.approx(45.0 / 60.0) and row["wrist_share"] == pytest.approx(
        1.0 / 60
    )
    assert "| mlp | reach | 30.0 | 3.0 | 75 | 2 | 2 |" in phase_table(rs)


def test_wilson_interval_matches_the_closed_form_at_the_extremes():
    z = 1.959964
    lo, hi = wilson_interval(0, 10)
    assert lo == 0.0 and hi == pytest.approx(z * z / (10 + z * z))
    lo, hi = wilson_interval(10, 10)
    assert hi == pytest.approx(1.0) and lo == pytest.approx(10 / (10 + z * z))


def test_operator_keeps_hand_and_wrist_inside_the_demonstrators_range():
    body = operator_bodies(1, 0)[0]
    hr = HandRange(np.array([0.2, -0.3, -0.4]), np.array([0.6, 0.1, 0.2]), 0.5)
    op = Operator(body, 0.01, np.random.default_rng(0), hand_range=hr)
    far = np.array([0.0, 2.0, 3.0])  # up and across the body midline: never covered
    R_far = np.array([[-1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]])  # 180° about z
    for _ in range(400):
        op.servo(far, R_far, Seen(np.zeros(3), np.eye(3), np.zeros(3)))
    u = (op.hand_b - body.shoulder_b("right")) / body.reach_m
    assert np.all(u >= hr.u_lo - 1e-9) and np.all(u <= hr.u_hi + 1e-9)
    assert u[1] == pytest.approx(hr.u_hi[1]) and u[2] == pytest.approx(hr.u_hi[2])
    turned = (neutral_controller_rotation("right").inv() * op.R_hand).magnitude()
    assert turned == pytest.approx(0.5, abs=1e-6)


def test_operator_closes_only_on_a_steady_gripper_after_the_dwell():
    op = Operator(operator_bodies(1, 0)[0], 0.01, np.random.default_rng(0))
    box = np.array([0.0, -0.4, 0.82])
    n = round(DWELL_S / 0.01)
    off = np.array([0.005, 0.0, 0.0])
    for _ in range(n - 1):
        op.note_seen(box + off)
        assert not op.steady_on(box, 0.015, 0.01, DWELL_S)
    op.note_seen(box + off)
    assert op.steady_on(box, 0.015, 0.01, DWELL_S)
    rng = np.random.default_rng(1)
    for _ in range(n):  # on target on average but jittering by more than 1 cm: keep waiting
        op.note_seen(box + 0.012 * rng.uniform(-1, 1, 3) * [1, 1, 0])
    assert not op.steady_on(box, 0.015, 0.01, DWELL_S)


def test_oracle_reads_the_vive_state_not_the_true_hand():
    op = Operator(operator_bodies(1, 0)[0], 0.01, np.random.default_rng(0))
    pol = true_ik_policy()
    s = op.vive_state()
    q = pol(s, op)
    moved = s.copy()
    moved[7:10] += [0.0, 0.0, 0.05]  # what the Vive reports 5 cm higher
    assert np.abs(pol(moved, op) - q).max() > 0.01
    assert np.abs(pol(s, op) - q).max() < 1e-3  # same input, same output


def test_true_ik_trial_succeeds():
    """The oracle correspondence must complete the task well inside the 60 s limit."""
    body = operator_bodies(1, 0)[0]
    r = run_trial(true_ik_policy(), body, seed=1, max_seconds=25.0, name="true-ik")
    assert r.success, r
    assert r.time_s < 25.0 and r.box_error_m < 0.04
    assert r.cause == "" and r.u_grasp is not None and r.u_release is not None
    assert set(r.phases) >= {"reach", "descend", "grasp", "lift", "carry", "lower", "release"}
    reach = r.phases["reach"]
    assert reach["closest_m"] is not None and reach["closest_m"] < 0.025  # it met the criterion
    assert r.pushed_m < 0.05  # a finger may nudge the box on the way down (then re-targeted), no more
