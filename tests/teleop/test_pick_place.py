"""Closed-loop pick-and-place teleoperation: the delayed operator, Table IV, a true-IK trial that succeeds."""

from __future__ import annotations

import numpy as np

from mimic.teleop.operator import Operator, Seen
from mimic.teleop.pick_place import TrialResult, operator_bodies, run_trial, table4, true_ik_policy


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


def test_table4_counts_successes_and_times():
    rs = [TrialResult("mlp", 0, t, t < 4, 40.0 + t, "retreat", 0.01) for t in range(5)]
    md = table4(rs)
    assert "| mlp | 80 (4/5) | 41.5 | 80 | 41 |" in md


def test_true_ik_trial_succeeds():
    """The oracle correspondence must complete the task well inside the 60 s limit."""
    body = operator_bodies(1, 0)[0]
    r = run_trial(true_ik_policy(), body, seed=1, max_seconds=25.0, name="true-ik")
    assert r.success, r
    assert r.time_s < 25.0 and r.box_error_m < 0.04
