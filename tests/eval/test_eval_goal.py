"""Goal-prediction metrics as numbers, and a tiny record → train → eval chain through the CLI."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from mimic.cli import main
from mimic.eval import goal_intervals as gi
from mimic.eval import goal_metrics as gm
from mimic.eval import goal_time as gt


def _posts(rows: list[list[float]]) -> list[np.ndarray]:
    """Trajectories of 2 states whose prefix posterior is ``row`` (the prefix index is always 1)."""
    return [np.log(np.array([np.full(len(r), 1 / len(r)), r])) for r in rows]


def test_table_counts_accuracy_macro_precision_and_recall() -> None:
    posts = _posts([[0.9, 0.1, 0.0], [0.2, 0.8, 0.0], [0.6, 0.3, 0.1], [0.1, 0.1, 0.8]])
    truth = np.array([0, 1, 1, 2])
    t = gm.table(posts, truth, fractions=(1.0,))
    # predictions 0, 1, 0, 2: class 0 precision 1/2, class 1 1/1, class 2 1/1; recalls 1, 1/2, 1
    assert t["Accuracy"] == [75.0]
    assert t["Macro Prec."][0] == pytest.approx(100 * (0.5 + 1 + 1) / 3)
    assert t["Macro Recall"][0] == pytest.approx(100 * (1 + 0.5 + 1) / 3)
    classes = [np.array([7, 7, 9])] * 4  # goals 0 and 1 are both class 7
    assert gm.table(posts, truth, classes, fractions=(1.0,))["Accuracy"] == [100.0]


def test_expected_calibration_error_and_log_loss() -> None:
    posts = _posts([[0.99, 0.01], [0.99, 0.01]])
    truth = np.array([0, 1])  # confident (0.99) and right half of the time
    assert gm.expected_calibration_error(posts, truth, fractions=(1.0,)) == pytest.approx(0.49)
    ll = gm.log_loss_curve(posts, truth, np.array([1.0]))
    assert ll[0] == pytest.approx(-(np.log(0.99) + np.log(0.01)) / 2)
    assert gm.first_fraction(np.array([0.2, 0.6, 0.4, 0.7, 0.8]), np.arange(5) / 4, 0.5) == 0.75


def test_record_train_eval_chain(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    torch.set_num_threads(1)
    root, pol = tmp_path / "pointing", tmp_path / "policies"
    # 1 operator, 2 balls reached: episodes 0-1 on the training layout, 2-7 on the test layout
    rec = [
        "record",
        "pointing",
        "--root",
        str(root),
        "--operators",
        "1",
        "--goals-used",
        "2",
        "--episodes",
        "4",
    ]
    assert main(rec) == 0
    # a few L-BFGS steps from the neutral start: with 2 training reaches a model trained further
    # (e.g. 40 BFGS iterations) overfits them and misses 1 of the 2 test reaches even at 100 %
    assert main(["train", "goal-ioc", "--dataset", str(root), "--objective", "trajectory", "--optimizer", "lbfgs",
                 "--out", str(pol / "traj"), "--traj-iters", "4"]) == 0  # fmt: skip
    assert main(["train", "goal-ioc", "--dataset", str(root), "--objective", "goal", "--init", str(pol / "traj"),
                 "--optimizer", "lbfgs", "--out", str(pol / "goal"), "--goal-iters", "3"]) == 0  # fmt: skip
    before = (pol / "goal" / "model.safetensors").read_bytes()
    again = ["train", "goal-ioc", "--dataset", str(root), "--objective", "goal", "--init", str(pol / "traj"),
             "--out", str(pol / "goal"), "--goal-iters", "1"]  # fmt: skip
    assert main(again) == 2
    assert "already holds a checkpoint; pass --overwrite" in capsys.readouterr().err
    assert (pol / "goal" / "model.safetensors").read_bytes() == before  # nothing written over it
    out = tmp_path / "report"
    assert main(["eval", "goal-ioc", "--dataset", str(root), "--policies", str(pol / "traj"), str(pol / "goal"),
                 "--out", str(out)]) == 0  # fmt: skip
    res = json.loads((out / "results.json").read_text())
    assert res["protocol"] == "online" and "online protocol" in (out / "report.md").read_text()
    assert res["training"]["Goal likelihood"]["note"] == ""  # trained and evaluated online
    assert res["training"]["Goal likelihood"]["stages"]["goal"]["iters"] == 3
    assert res["training"]["Goal likelihood"]["stages"]["goal"]["converged"] is False  # the cap of 3 ended it
    assert len(res["paired"]["accuracy_verdict"]) == 5
    for iv in res["intervals"].values():
        for (lo, hi), v in zip(iv["Accuracy"], iv["values"]["Accuracy"], strict=True):
            assert lo <= v <= hi
    kl = tmp_path / "report-kl"
    assert main(["eval", "goal-ioc", "--dataset", str(root), "--policies", str(pol / "goal"), "--no-baselines",
                 "--protocol", "known-length", "--out", str(kl)]) == 0  # fmt: skip
    res_kl = json.loads((kl / "results.json").read_text())
    assert res_kl["training"]["Goal likelihood (trained online)"]["note"] == (
        "goal objective trained under online, evaluated under known-length"
    )
    assert "known-length protocol (the thesis's)" in (kl / "report.md").read_text()
    assert res["n_train"] == 2 and res["n_test"] == 2
    assert set(res["tables"]) == {
        "Nearest goal",
        "Logistic regression",
        "Trajectory likelihood",
        "Goal likelihood",
    }
    for t in res["tables"].values():
        assert t["Accuracy"][-1] == 100.0  # at 100 % the hand is on the goal: every method finds it
    assert "Table V" in (out / "report.md").read_text() and (out / "figure10.png").stat().st_size > 10_000
    assert (out / "online_posteriors_online.png").stat().st_size > 10_000
    assert (out / "accuracy_vs_time.png").stat().st_size > 10_000
    tt = res["time_from_onset"]
    assert tt["times_ms"][4] == 500 and set(tt["methods"]) == set(res["tables"])
    assert "Accuracy (%) against time from movement onset" in (out / "report.md").read_text()
    cfg = json.loads((pol / "goal" / "config.json").read_text())
    assert cfg["extra"]["objective"] == "goal" and "trajectory" in cfg["extra"]["history"]["init"]


def test_bootstrap_ece_equals_the_metric_and_intervals_cover_the_estimate() -> None:
    rng = np.random.default_rng(0)
    posts = [np.log(rng.dirichlet(np.ones(4), 12)) for _ in range(30)]
    truth = rng.integers(0, 4, 30)
    o = gi.Outcomes.of(posts, truth)
    assert o.ece() == pytest.approx(gm.expected_calibration_error(posts, truth), abs=1e-12)
    np.testing.assert_allclose(o.accuracy(), gm.table(posts, truth)["Accuracy"])
    sets = gi.resamples(np.arange(30), rng, 200)
    iv = gi.intervals(o, sets)
    for (lo, hi), v in zip(iv["Log loss"], o.log_loss(), strict=True):
        assert lo < v < hi
    same = gi.paired(o, o, sets)  # a method against itself: zero difference, a tie everywhere
    assert same["accuracy_verdict"] == ["tie"] * 5 and np.allclose(same["accuracy_ci"], 0)


def test_paired_comparison_calls_a_clear_difference_a_win() -> None:
    truth = np.zeros(40, int)
    good = [np.log(np.array([[0.9, 0.1]] * 11)) for _ in range(40)]
    bad = [np.log(np.array([[0.2, 0.8]] * 11)) for _ in range(40)]
    a, b = gi.Outcomes.of(good, truth), gi.Outcomes.of(bad, truth)
    p = gi.paired(a, b, gi.resamples(np.arange(40), np.random.default_rng(1), 100))
    assert p["accuracy_verdict"] == ["win"] * 5 and p["log_loss_verdict"] == ["win"] * 5
    assert p["accuracy_diff"] == [100.0] * 5


def test_cluster_bootstrap_draws_whole_operators() -> None:
    groups = np.array([0, 0, 0, 1, 1, 2])
    for idx in gi.resamples(groups, np.random.default_rng(2), 50):
        counts = np.bincount(groups[idx], minlength=3)
        assert all(c % n == 0 for c, n in zip(counts, (3, 2, 1), strict=True))


def test_accuracy_against_time_from_movement_onset() -> None:
    still, reach = np.zeros((10, 3)), np.linspace(0, 0.3, 21)[:, None] * np.array([1.0, 0, 0])
    pos = np.concatenate([still, reach])  # 31 frames: 10 at rest, then 1.5 cm per frame
    assert gt.onset_index(pos) == 12  # 3 cm from the start (0.02 m needs two 1.5 cm steps)
    lp = np.log(np.full((31, 2), 0.5))
    lp[:20] = np.log([0.9, 0.1])
    lp[20:] = np.log([0.1, 0.9])  # right (goal 1) from frame 20 on
    hits, third = gt.time_hits([lp], [pos], np.array([1]), fps=10.0, times_ms=(500, 1000, 5000))
    assert hits.tolist() == [[False, True, True]]  # frames 17, 22, and the last
    assert third.tolist() == [False]  # frame 12 + round(18 / 3) = 18
