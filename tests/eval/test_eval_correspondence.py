"""Offline correspondence metrics, and the record → train → eval chain through the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from mimic.cli import main
from mimic.eval.correspondence_metrics import align_hemisphere, eef_distance, quat_cosine, rmse
from mimic.eval.report import markdown_table

torch.set_num_threads(1)


def test_metrics_are_the_thesis_formulas():
    rng = np.random.default_rng(0)
    q = rng.normal(size=(50, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    eef = np.concatenate([rng.normal(size=(50, 3)), q], axis=1)
    moved = eef.copy()
    moved[:, :3] += np.array([0.03, 0.0, 0.04])  # 5 cm everywhere
    assert eef_distance(moved, eef) == pytest.approx(0.05)
    flipped = eef.copy()
    flipped[::2, 3:] *= -1  # the same rotations
    assert quat_cosine(flipped, eef) == pytest.approx({c: 1.0 for c in "xyzw"})
    a, b = eef[:, 3:].copy(), eef[:, 3:].copy()
    b[:, 0] = -a[:, 0]
    b /= 1.0
    cos_x = quat_cosine(np.concatenate([eef[:, :3], align_hemisphere(b, a)], 1), eef)["x"]
    expect = float(align_hemisphere(b, a)[:, 0] @ a[:, 0] / (np.linalg.norm(a[:, 0]) ** 2))
    assert cos_x == pytest.approx(expect)
    assert rmse(np.ones((4, 7)), np.zeros((4, 7))) == 1.0


def test_markdown_table_formats_and_checks_rows():
    md = markdown_table(["model", "rmse"], [["linear", 0.123456], ["mlp", float("nan")]])
    assert md.splitlines()[2] == "| linear | 0.1235 |" and "n/a" in md
    with pytest.raises(ValueError, match="has 1 cells"):
        markdown_table(["a", "b"], [["x"]])


@pytest.fixture(scope="module")
def tiny_dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("vb") / "vive"
    rc = main(
        ["record", "vive-baxter", "--root", str(root), "--demonstrators", "4", "--session-seconds", "6"]
    )
    assert rc == 0
    return root


def test_record_train_eval_chain(tiny_dataset, tmp_path):
    from mimic.data.spec import read_episode_meta
    from mimic.policies.correspondence.data import load_correspondence, withheld_demonstrator
    from mimic.policies.correspondence.model import load_model
    from mimic.sources.vive import fk_eef

    data = load_correspondence(tiny_dataset)
    assert len(data.X) == 8 * 240 and data.demonstrators() == [0, 1, 2, 3]  # --episodes defaulted to 8
    assert [m["arm"] for m in read_episode_meta(tiny_dataset)][:2] == ["right", "left"]
    right = data.for_arm("right")
    np.testing.assert_allclose(fk_eef("right", right.Y[::25]), right.eef[::25], atol=2e-5)
    mlp_cfg = tmp_path / "mlp.toml"
    mlp_cfg.write_text('model = "mlp"\n[mlp]\nmax_epochs = 4\nwindow = 3\n')
    for model, extra in (("linear", []), ("mlp", ["--config", str(mlp_cfg)])):
        assert (
            main(
                [
                    "train",
                    "correspondence",
                    "--dataset",
                    str(tiny_dataset),
                    "--model",
                    model,
                    "--out",
                    str(tmp_path / model),
                    *extra,
                ]
            )
            == 0
        )
    out = tmp_path / "report"
    assert (
        main(
            [
                "eval",
                "correspondence",
                "--dataset",
                str(tiny_dataset),
                "--policies",
                str(tmp_path / "linear"),
                str(tmp_path / "mlp"),
                "--out",
                str(out),
            ]
        )
        == 0
    )
    res = json.loads((out / "results.json").read_text())
    held = withheld_demonstrator(data.demonstrators(), 0)
    test = right.select(right.demonstrator == held)
    expect = rmse(load_model(tmp_path / "linear").predict(test.X), test.Y)
    assert res["t1"]["linear"]["right"][0] == pytest.approx(expect)
    assert (out / "figure7_right.png").stat().st_size > 10_000
    assert "Table III" in (out / "report.md").read_text()


def test_cv_protocol_through_the_cli(tiny_dataset, tmp_path):
    out = tmp_path / "cv"
    assert (
        main(
            [
                "eval",
                "correspondence",
                "--dataset",
                str(tiny_dataset),
                "--cv",
                "--models",
                "linear",
                "svr-rbf",
                "--arm",
                "left",
                "--max-folds",
                "2",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    res = json.loads((out / "results.json").read_text())
    assert len(res["t1"]["linear"]["left"]) == 2  # two LOOCV folds
    assert res["withheld"]["left arm"]["demonstrator"] not in res["withheld"]["left arm"]["loocv_on"]
    assert 0 < res["offline"]["svr-rbf"]["left"]["eef_m"] < 1.0


def test_arrays_equal_lerobots_own_rows(tiny_dataset):
    """The Arrow fast path of load_correspondence reads what LeRobotDataset returns frame by frame."""
    from mimic.data.io import load_dataset
    from mimic.policies.correspondence.data import load_correspondence

    d = load_correspondence(tiny_dataset)
    ds = load_dataset(tiny_dataset)
    assert len(d.X) == ds.num_frames
    for i in (0, 1, len(d.X) // 2, len(d.X) - 1):
        row = ds.hf_dataset[i]
        np.testing.assert_array_equal(d.X[i], np.asarray(row["observation.state"], dtype=np.float32))
        np.testing.assert_array_equal(d.Y[i], np.asarray(row["action"], dtype=np.float32))
        assert d.episode[i] == int(row["episode_index"]) and d.demonstrator[i] == int(
            np.ravel(row["demonstrator"])[0]
        )
        assert d.arm[i] == ds.meta.tasks.index[int(row["task_index"])]
