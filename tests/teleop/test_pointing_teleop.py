"""Goal-predictive assisted pointing teleoperation with a trained-format goal-ioc checkpoint."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mimic.cli import main
from mimic.policies.goal_ioc.model import GoalIOCModel
from mimic.policies.goal_ioc.params import initial_params
from mimic.sources.pointing_robot import fk_hand, neutral_arm
from mimic.teleop.pointing import BaxterHand, paired_difference, run_reaches, summarise


@pytest.fixture
def checkpoint(tmp_path: Path) -> Path:
    model = GoalIOCModel(initial_params(1 / 30), 1 / 30, 4.0, "goal", {"median_length": 100})
    return model.save(tmp_path / "goal", {})


def test_baxter_adapter_hand_equals_pinocchio_forward_kinematics() -> None:
    hand, rng = BaxterHand(), np.random.default_rng(0)
    lo, hi = hand.robot.joint_limits()
    for _ in range(5):
        q = np.clip(neutral_arm() + rng.normal(0, 0.4, 7), lo[:7], hi[:7])
        np.testing.assert_allclose(hand(q), fk_hand(q), atol=1e-6)  # MuJoCo vs pinocchio, one MJCF


def test_assisted_reaches_run_on_the_baxter_adapter_and_report_intervals(checkpoint: Path) -> None:
    model = GoalIOCModel.load(checkpoint)
    hand = BaxterHand()
    res = run_reaches(model, "sigmoid", 1, "test", 0, None, hand=hand)
    assert len(res) == 10 and all(r["time_s"] > 0.5 for r in res)
    assert not np.allclose(hand.q[:7], neutral_arm())  # the adapter followed the arm
    s = summarise(res)
    straight = np.mean([r["path_m"] for r in res])
    assert s["path_length_m"] == pytest.approx(straight) and 0 <= s["success"] <= 1
    lo, hi = s["reach_time_s_ci"]
    assert lo <= s["reach_time_s"] <= hi
    d = paired_difference(res, res)
    assert d["reach_time_s"] == [0.0, 0.0, 0.0]


def test_cli_rejects_zero_operators(checkpoint: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["teleop", "pointing", "--predictor", str(checkpoint), "--operators", "0"]) == 2
    assert "--operators must be >= 1, got 0" in capsys.readouterr().err
