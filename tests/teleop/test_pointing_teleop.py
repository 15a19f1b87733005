"""Goal-predictive assisted pointing teleoperation with a trained-format goal-ioc checkpoint."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mimic.cli import main
from mimic.policies.goal_ioc.model import GoalIOCModel
from mimic.policies.goal_ioc.params import initial_params
from mimic.sources.pointing_robot import fk_hand, neutral_arm
from mimic.sources.pointing_sim import AssistConfig, assisted_command, capped_posterior
from mimic.teleop.pointing import BaxterHand, paired_difference, run_reaches, summarise


@pytest.fixture
def checkpoint(tmp_path: Path) -> Path:
    layout = [[0.6, -0.3 + 0.06 * g, 0.2] for g in range(10)]
    model = GoalIOCModel(
        initial_params(1 / 30), 1 / 30, 4.0, "goal", {"median_length": 100}, goal_layouts=[layout]
    )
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


def test_assistance_is_refused_for_a_checkpoint_without_a_goal_layout(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bare = GoalIOCModel(initial_params(1 / 30), 1 / 30, 4.0, "goal", {"median_length": 100}).save(
        tmp_path / "g", {}
    )
    assert main(["teleop", "pointing", "--predictor", str(bare), "--assist", "arbitration"]) != 0
    err = capsys.readouterr().err
    assert f"{bare}: assistance mode 'arbitration' needs a predictor trained on a ball layout" in err
    assert "this checkpoint has no goal layout" in err


def test_capped_posterior_and_the_new_assistance_modes() -> None:
    p = capped_posterior(np.array([0.999, 0.0005, 0.0005]), 0.99)
    np.testing.assert_allclose(p, [0.99, 0.005, 0.005])
    cfg = AssistConfig()
    q_user, q_goals = np.zeros(7), np.stack([np.full(7, 1.0), np.full(7, -1.0)])
    q, a = assisted_command("arbitration", np.array([0.5, 0.5]), q_user, q_goals, cfg)
    assert a == 0.0 and np.allclose(q, q_user)  # unsure: no assistance
    q, a = assisted_command("arbitration", np.array([0.99, 0.01]), q_user, q_goals, cfg)
    assert a == pytest.approx(0.7) and np.allclose(q, 0.7)  # sure: α_max toward the goal
    q, _ = assisted_command("posterior", np.array([0.5, 0.5]), q_user, q_goals, cfg)
    np.testing.assert_allclose(q, 0.0, atol=1e-12)  # symmetric goals cancel
    q, _ = assisted_command("posterior", np.array([1.0, 0.0]), q_user, q_goals, cfg)
    step = 0.3 / np.sqrt(7)  # a step of 0.3 rad (joint-space norm) toward goal 0
    np.testing.assert_allclose(q, 0.7 * (0.99 * step - 0.01 * step))
