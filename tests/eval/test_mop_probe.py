"""The supervised localisation probe (mimic.eval.mop_probe): its error arithmetic, that it learns a
position the frames show and generalises to a person it never saw, and that it cannot learn one
they do not show."""

from __future__ import annotations

import numpy as np
import pytest

from mimic.errors import DatasetError
from mimic.eval.mop_probe import LabelledFrames, run_probe, summarise, take_errors

SIZE = 24
SPAN_M = 0.8  # the frame spans 0.8 m: 3.3 cm per pixel


def blob_take(
    rng: np.random.Generator, person: str, background: tuple[int, int, int], n: int = 120
) -> LabelledFrames:
    """Frames of a 3x3 white square at the pixel of a random box position on a person's background."""
    uv = rng.uniform(0.1, SPAN_M - 0.1, size=(n, 2))
    frames = np.empty((n, SIZE, SIZE, 3), np.uint8)
    frames[:] = background
    px = np.clip(np.round(uv / SPAN_M * (SIZE - 1)).astype(int), 1, SIZE - 2)
    for f, (r, c) in zip(frames, px, strict=True):
        f[r - 1 : r + 2, c - 1 : c + 2] = 255
    return LabelledFrames(frames, uv, person)


def test_take_errors_are_per_axis_rms_median_and_bias_in_cm():
    uv = np.array([[0.0, 0.0], [0.1, 0.2], [0.3, 0.1]])
    pred = uv + np.array([[0.01, -0.02], [0.03, -0.02], [0.02, -0.02]])
    e = take_errors(pred, uv)
    np.testing.assert_allclose(e["bias_cm"], [2.0, -2.0], atol=1e-9)
    np.testing.assert_allclose(e["rms_cm"], [np.sqrt((1 + 9 + 4) / 3), 2.0], atol=1e-3)
    np.testing.assert_allclose(e["median_abs_cm"], [2.0, 2.0], atol=1e-9)
    s = summarise(
        {"a": {"bias_cm": [0.5, -0.5], "rms_cm": [1, 1]}, "b": {"bias_cm": [0.5, -3.0], "rms_cm": [3, 5]}}
    )
    np.testing.assert_allclose(s["bias_rms_cm"], [0.5, np.sqrt((0.25 + 9) / 2)], atol=1e-3)
    assert s["frame_rms_median_cm"] == [2.0, 3.0]
    assert s["bias_below"] == {"1 cm": 0.5, "2 cm": 0.5, "5 cm": 1.0}


def test_the_probe_locates_what_the_frames_show_on_a_person_it_never_saw():
    rng = np.random.default_rng(0)
    train = {"a": blob_take(rng, "0", (40, 40, 40)), "b": blob_take(rng, "1", (90, 60, 30))}
    test = {"c": blob_take(rng, "2", (30, 70, 90))}
    out = run_probe(train, test, SIZE, steps=200, seed=0)
    spread_cm = 100 * np.std(test["c"].uv_m, axis=0)  # about 17 cm: what a constant guess would miss by
    rms = np.array(out["test"]["takes"]["c"]["rms_cm"])
    assert np.all(rms < 0.25 * spread_cm), (rms, spread_cm)
    assert out["train_frames"] == 240 and set(out["train"]["takes"]) == {"a", "b"}
    # colour jitter changes only the training frames' colours: it still locates the blob
    jittered = run_probe(train, test, SIZE, steps=200, seed=0, colour_jitter=0.3)
    assert jittered["test"]["takes"]["c"] != out["test"]["takes"]["c"]
    assert np.all(np.array(jittered["test"]["takes"]["c"]["rms_cm"]) < 0.25 * spread_cm)

    # the same frames with positions they do not show: no better than the spread
    shuffled = {
        k: LabelledFrames(t.frames, rng.permutation(t.uv_m), t.person) for k, t in {**train, **test}.items()
    }
    blind = run_probe({k: shuffled[k] for k in train}, {"c": shuffled["c"]}, SIZE, steps=200, seed=0)
    assert np.all(np.array(blind["test"]["takes"]["c"]["rms_cm"]) > 0.8 * spread_cm)


def test_bad_probe_input_is_named():
    rng = np.random.default_rng(1)
    t = blob_take(rng, "0", (0, 0, 0), n=8)
    with pytest.raises(DatasetError, match=r"people \['0'\] are in both"):
        run_probe({"a": t}, {"b": t}, SIZE, steps=1)
    with pytest.raises(DatasetError, match="x: frames must be"):
        run_probe(
            {"x": LabelledFrames(t.frames[:, :8], t.uv_m, "0")},
            {"b": blob_take(rng, "1", (0, 0, 0), n=8)},
            SIZE,
            steps=1,
        )
    with pytest.raises(DatasetError, match="y: uv_m must be finite"):
        bad = t.uv_m.copy()
        bad[0, 0] = np.nan
        run_probe(
            {"y": LabelledFrames(t.frames, bad, "0")},
            {"b": blob_take(rng, "1", (0, 0, 0), n=8)},
            SIZE,
            steps=1,
        )
    with pytest.raises(DatasetError, match="colour_jitter must be in"):
        run_probe({"a": t}, {"b": blob_take(rng, "1", (0, 0, 0), n=8)}, SIZE, steps=1, colour_jitter=1.5)
    with pytest.raises(DatasetError, match="at least one test take"):
        run_probe({"a": t}, {}, SIZE, steps=1)
