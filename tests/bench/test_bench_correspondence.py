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
