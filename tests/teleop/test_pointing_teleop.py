"""Goal-predictive assisted pointing teleoperation with a trained-format goal-ioc checkpoint."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mimic.cli import main
from mimic.policies.goal_ioc.model import GoalIOCModel
from mimic.policies.goal_ioc.params import initial_params
from mimic.teleop.pointing import run_reaches, summarise


@pytest.fixture
def checkpoint(tmp_path: Path) -> Path:
    model = GoalIOCModel(initial_params(1 / 30), 1 / 30, 4.0, "goal", {"median_length": 100})
    return model.save(tmp_path / "goal", {})


def test_assisted_reaches_use_the_predictor_and_report_time_and_path(checkpoint: Path) -> None:
    model = GoalIOCModel.load(checkpoint)
    res = run_reaches(model, "sigmoid", 1, "test", 0, None)
    assert len(res) == 10 and all(r["time_s"] > 0.5 for r in res)
    s = summarise(res)
    straight = np.mean([r["path_m"] for r in res])
    assert s["path_length_m"] == pytest.approx(straight) and 0 <= s["success"] <= 1


def test_cli_rejects_zero_operators(checkpoint: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["teleop", "pointing", "--predictor", str(checkpoint), "--operators", "0"]) == 2
    assert "--operators must be >= 1, got 0" in capsys.readouterr().err
