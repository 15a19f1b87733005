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
                "--variants",
                "task",
                "2c-joint",
                "--baselines",
                "ik-average",
                "oracle",
                "--control-points",
                "3",
                "--frames",
                "120",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    res = json.loads((out / "results.json").read_text())
    rows = ["linear", "linear-2c-joint", "svr-rbf", "svr-rbf-2c-joint", "ik-average", "oracle"]
    assert list(res["t1"]) == rows and all(len(res["t1"][r]["left"]) == 2 for r in rows)  # two LOOCV folds
    assert res["withheld"]["left arm"]["demonstrator"] not in res["withheld"]["left arm"]["loocv_on"]
    assert 0 < res["offline"]["svr-rbf"]["left"]["eef_m"] < 1.0
    assert len(res["folds"]["linear"]["left"]["eef_m"]) == 2
    ctl = res["control"]
    assert ctl["linear"]["left"]["other_gain_median"] < 1e-9  # the own controller only
    assert ctl["linear-2c-joint"]["left"]["other_gain_median"] > 0.0  # the thesis layout reads the other hand
    assert ctl["linear"]["left"]["jitter_other_m"] < 1e-9  # (IK warm starts differ by rounding only)
    report = (out / "report.md").read_text()
    assert "Controllability" in report and "IK, true body (oracle)" in report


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


def test_paired_differences_equal_scipys_paired_t_interval():
    from scipy.stats import ttest_rel

    from mimic.eval.correspondence_report import paired_differences

    rng = np.random.default_rng(0)
    a = rng.uniform(0.3, 0.5, 6)
    t1 = {"linear": {"right": list(a)}, "mlp": {"right": list(a - 0.05 + 0.01 * rng.standard_normal(6))}}
    t1["svr-rbf"] = {"right": list(a + 0.02 * rng.standard_normal(6))}
    rows = {(r["a"], r["b"]): r for r in paired_differences(t1, "right")}
    ci = ttest_rel(t1["linear"]["right"], t1["mlp"]["right"]).confidence_interval(0.95)
    r = rows[("linear", "mlp")]
    assert (r["lo"], r["hi"]) == pytest.approx((ci.low, ci.high))
    assert r["verdict"] == "mlp lower"
    assert rows[("linear", "svr-rbf")]["verdict"] in ("within noise", "linear lower", "svr-rbf lower")


def test_calibrated_and_lag_aligned_models_through_the_cli(tiny_dataset, tmp_path):
    from mimic.policies.correspondence.config import CorrespondenceConfig
    from mimic.policies.correspondence.data import load_correspondence, prepare
    from mimic.policies.correspondence.model import checkpoint_info, load_model

    out = tmp_path / "lin-cal-lag"
    argv = ["train", "correspondence", "--dataset", str(tiny_dataset), "--model", "linear"]
    assert main([*argv, "--calibrated", "--align-lag", "--out", str(out)]) == 0
    doc = checkpoint_info(out)
    assert doc["config"]["train"]["calibrated"] and doc["config"]["train"]["align_lag"]
    assert len(doc["extra"]["estimated_lag_s"]) == 4  # the right-arm sessions
    rep = tmp_path / "rep"
    assert (
        main(
            [
                "eval",
                "correspondence",
                "--dataset",
                str(tiny_dataset),
                "--policies",
                str(out),
                "--out",
                str(rep),
            ]
        )
        == 0
    )
    res = json.loads((rep / "results.json").read_text())
    cfg = CorrespondenceConfig(model="linear", calibrated=True, align_lag=True)
    data, _ = prepare(load_correspondence(tiny_dataset).for_arm("right"), cfg)
    held = doc["extra"]["withheld_demonstrator"]
    test = data.select(data.demonstrator == held)
    assert res["t1"]["linear-cal-lag"]["right"][0] == pytest.approx(
        rmse(load_model(out).predict(test.X), test.Y)
    )
    assert (
        len(test.X) < int((load_correspondence(tiny_dataset).demonstrator == held).sum()) / 2
    )  # tails dropped


def test_missing_calibration_or_vive_columns_are_clear_errors_and_nothing_is_written(
    tiny_dataset, tmp_path, monkeypatch
):
    import dataclasses

    import mimic.eval.correspondence as ev
    import mimic.policies.correspondence.train as tr
    from mimic.policies.correspondence.data import load_correspondence

    old = dataclasses.replace(load_correspondence(tiny_dataset), calibration=None, hand_pos=None)
    monkeypatch.setattr(tr, "load_correspondence", lambda root: old)
    out = tmp_path / "never"
    argv = ["train", "correspondence", "--dataset", str(tiny_dataset), "--model", "linear", "--out", str(out)]
    from mimic.errors import DatasetError
    from mimic.policies.correspondence.config import CorrespondenceConfig
    from mimic.policies.correspondence.data import prepare

    assert main([*argv, "--calibrated"]) != 0 and not out.exists()
    assert main([*argv, "--align-lag"]) != 0 and not out.exists()
    with pytest.raises(DatasetError, match=r"--calibrated.*observation\.calibration.*record it again"):
        prepare(old, CorrespondenceConfig(calibrated=True))
    with pytest.raises(DatasetError, match=r"--align-lag.*observation\.vive\.left, observation\.vive\.right"):
        prepare(old, CorrespondenceConfig(align_lag=True))
    # a checkpoint trained --calibrated, evaluated on a dataset without the columns
    ckpt = tmp_path / "cal"
    monkeypatch.undo()
    assert (
        main(
            [
                "train",
                "correspondence",
                "--dataset",
                str(tiny_dataset),
                "--model",
                "linear",
                "--calibrated",
                "--out",
                str(ckpt),
            ]
        )
        == 0
    )
    monkeypatch.setattr("mimic.policies.correspondence.data.load_correspondence", lambda root: old)
    monkeypatch.setattr(ev, "load_correspondence", lambda root: old)
    rep = tmp_path / "rep"
    assert (
        main(
            [
                "eval",
                "correspondence",
                "--dataset",
                str(tiny_dataset),
                "--policies",
                str(ckpt),
                "--out",
                str(rep),
            ]
        )
        != 0
    )
    assert not rep.exists()
