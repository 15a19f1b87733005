"""The correspondence bench suite runs and reports every row it promises (slow: simulates data)."""

from __future__ import annotations

import pytest


@pytest.mark.slow
def test_correspondence_suite_quick_reports_inference_and_training_rows():
    from mimic.bench import correspondence

    rows = correspondence.run(quick=True)
    names = [r.name for r in rows]
    for impl in ("numpy", "numpy float32", "torch, 1 thread"):
        for pct in ("p50", "p99"):
            assert f"MLP 1-sample {pct} ({impl})" in names
    lat = {r.name: r for r in rows}
    assert all(r.baseline is not None and r.baseline > 0 for r in rows if "1-sample" in r.name)
    assert lat["MLP 1-sample p50 (numpy)"].value <= lat["MLP 1-sample p99 (numpy)"].value
    train = [r for r in rows if r.name.startswith("MLP training")]
    assert len(train) == 2 and all(r.value > 0 and "epochs" in r.note for r in train)


def test_select_action_rows_compare_the_lerobot_wrapper_with_the_numpy_path():
    import numpy as np

    from mimic.bench.correspondence import select_action_rows
    from mimic.policies.correspondence.mlp import MLPModel, build_torch
    from mimic.policies.correspondence.model import Standardiser

    rng = np.random.default_rng(0)
    std = Standardiser(np.zeros(14), np.ones(14), np.zeros(7), np.ones(7))
    mlp = MLPModel.from_torch(build_torch(5, 64), 5, 64, std, {})
    rows = {r.name: r for r in select_action_rows(mlp, rng.normal(size=(300, 14)), 300)}
    for label in ("LeRobot policy + processors", "LeRobot policy alone", "mimic CorrespondencePolicy"):
        p50, p99 = rows[f"MLP select_action p50 ({label})"], rows[f"MLP select_action p99 ({label})"]
        assert 0 < p50.value <= p99.value
        assert p50.baseline_name == "MLP 1-sample p50 (mimic numpy path)" and p50.baseline > 0
