"""Correspondence models: toy non-linear maps, numpy vs scikit-learn/torch, save/load, splits."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from mimic.errors import CheckpointError
from mimic.policies.correspondence.config import LEARNED as MODELS
from mimic.policies.correspondence.config import CorrespondenceConfig, MLPConfig
from mimic.policies.correspondence.data import CorrespondenceData, loocv_folds, withheld_demonstrator
from mimic.policies.correspondence.kernels import kernel_matrix
from mimic.policies.correspondence.mlp import converged
from mimic.policies.correspondence.model import load_model, save_model
from mimic.policies.correspondence.train import fit_model, tail_split

torch.set_num_threads(1)


def toy(n: int, seed: int) -> CorrespondenceData:
    """A smooth non-linear 14 → 7 map (squares and sines of projections), 4 'demonstrators'."""
    rng = np.random.default_rng(seed)
    X = rng.uniform(-1, 1, (n, 14))
    g = np.random.default_rng(99)
    P, Q = g.normal(0, 0.3, (14, 7)), g.normal(0, 0.35, (14, 7))
    Y = (X @ Q) ** 2 + 0.5 * np.sin(2 * X @ P)
    demo = np.arange(n) % 4
    return CorrespondenceData(X, Y, np.zeros((n, 7)), demo, np.full(n, "right"), demo, Path("toy"))


def small_cfg(model: str) -> CorrespondenceConfig:
    # a smaller net than the thesis's 5 x 64 (same code path) so the test trains in seconds
    # the regressors on the thesis's layout (14 inputs → 7 joints)
    return CorrespondenceConfig(
        model=model, inputs="both", target="joint", mlp=MLPConfig(depth=2, width=32, lr=1e-2, max_epochs=80)
    )


@pytest.fixture(scope="module")
def fitted():
    train, test = toy(600, 0), toy(300, 1)
    return {m: fit_model(train, small_cfg(m), progress=False) for m in MODELS}, test


def rmse(model, d):
    return float(np.sqrt(np.mean((model.predict(d.X) - d.Y) ** 2)))


def test_every_non_linear_model_beats_linear_on_a_non_linear_map(fitted):
    models, test = fitted
    lin = rmse(models["linear"], test)
    scores = {m: rmse(models[m], test) for m in MODELS}
    assert lin > 0.3  # the map is far from linear
    for m in ("kernel-poly2", "kernel-rbf", "svr-poly2", "svr-poly3", "svr-rbf", "mlp"):
        assert scores[m] < 0.6 * lin, scores


def test_linear_recovers_an_exact_linear_map():
    d = toy(300, 2)
    W, b = np.random.default_rng(3).normal(size=(7, 14)), np.arange(7.0)
    d = CorrespondenceData(d.X, d.X @ W.T + b, d.eef, d.demonstrator, d.arm, d.episode, d.root)
    model = fit_model(d, CorrespondenceConfig(model="linear", inputs="both", target="joint"), progress=False)
    np.testing.assert_allclose(model.regressor.W, W, atol=1e-9)
    np.testing.assert_allclose(model.regressor.b, b, atol=1e-9)


@pytest.mark.parametrize("kind,degree", [("rbf", 0), ("poly", 2), ("poly", 3)])
def test_kernel_matrix_equals_sklearn(kind, degree):
    from sklearn.metrics.pairwise import polynomial_kernel, rbf_kernel

    rng = np.random.default_rng(0)
    Z, S = rng.normal(size=(30, 14)), rng.normal(size=(20, 14))
    ours = kernel_matrix(Z, S, kind, 0.07, degree, 1.0)
    ref = (
        rbf_kernel(Z, S, gamma=0.07)
        if kind == "rbf"
        else polynomial_kernel(Z, S, degree=degree, gamma=0.07, coef0=1.0)
    )
    np.testing.assert_allclose(ours, ref, rtol=1e-10, atol=1e-12)


def test_save_load_round_trip_gives_identical_predictions(fitted, tmp_path):
    models, test = fitted
    for m, model in models.items():
        save_model(model, tmp_path / m, {"model": m}, {"arm": "right"})
        loaded = load_model(tmp_path / m)
        np.testing.assert_array_equal(loaded.predict(test.X), model.predict(test.X))
        assert loaded.predict(test.X[0]).shape == (7,)


def test_mlp_numpy_forward_equals_torch(fitted):
    mlp = fitted[0]["mlp"].regressor
    X = fitted[1].X[:50]
    with torch.inference_mode():
        z = torch.from_numpy(mlp.std.zx(X))
        ref = mlp.std.unzy(mlp.to_torch()(z).numpy())
    np.testing.assert_allclose(mlp.predict(X), ref, atol=1e-10)
    fast = mlp.predict_one_fast()
    np.testing.assert_allclose(fast(X[3]), mlp.predict(X[3]), atol=1e-10)
    np.testing.assert_allclose(mlp.predict_one_fast(np.float32)(X[3]), mlp.predict(X[3]), atol=1e-4)
    assert mlp.depth == 2 and mlp.width == 32 and len(mlp.W) == 4  # ReLU in, 2 sigmoid, linear out


def test_mlp_search_picks_the_lowest_validation_loss():
    from mimic.policies.correspondence.mlp import search_architecture

    d = toy(600, 4)
    cfg = MLPConfig(search_trials=3, search_epochs=3, search_max_depth=4, search_max_width=48)
    depth, width, trials = search_architecture(d.X[:500], d.Y[:500], (d.X[500:], d.Y[500:]), cfg, 0)
    best = min(trials, key=lambda t: t["val_loss"])
    assert (depth, width) == (best["depth"], best["width"]) and len(trials) == 3
    assert all(t["width"] % 16 == 0 and 1 <= t["depth"] <= 5 for t in trials)


def test_convergence_rule_is_the_ten_epoch_window():
    assert not converged([1.0, 0.5], 10, 1e-4)
    assert converged([1.0] + [0.2 + 1e-6 * i for i in range(10)], 10, 1e-4)
    assert not converged([0.2 + 2e-5 * i for i in range(10)], 10, 1e-4)  # range 1.8e-4


def test_missing_tensor_is_reported(fitted, tmp_path):
    from safetensors.numpy import load_file, save_file

    save_model(fitted[0]["svr-rbf"], tmp_path / "m", {}, {})
    t = load_file(str(tmp_path / "m" / "model.safetensors"))
    del t["reg.A"]
    save_file(t, str(tmp_path / "m" / "model.safetensors"))
    with pytest.raises(CheckpointError, match="changed after it was saved"):
        load_model(tmp_path / "m")
    # a format-1 checkpoint (no hash) still gets every tensor checked
    cfg = tmp_path / "m" / "config.json"
    doc = json.loads(cfg.read_text())
    doc.pop("model_sha256")
    doc["kind"] = doc.pop("type")
    cfg.write_text(json.dumps(doc))
    with pytest.raises(CheckpointError, match="missing tensor 'A'"):
        load_model(tmp_path / "m")


def test_loocv_never_leaks_a_demonstrator():
    ids = list(range(11))
    held = withheld_demonstrator(ids, seed=0)
    rest = [i for i in ids if i != held]
    folds = list(loocv_folds(rest))
    assert len(folds) == 10 and sorted(t for _, t in folds) == rest
    for train, test in folds:
        assert test not in train and held not in train and len(train) == 9
    assert len(list(loocv_folds(rest, max_folds=3))) == 3


def test_tail_split_takes_the_end_of_each_episode():
    ep = np.array([0] * 10 + [1] * 20)
    val = tail_split(ep, 0.1)
    assert val.sum() == 3 and val[9] and val[28] and val[29] and not val[8]


@pytest.mark.parametrize("depth", [0, 1, 5])
def test_mlp_fast_single_sample_path_equals_the_forward_pass(depth):
    """The tanh-folded, bias-augmented predictor is the same function as the plain forward pass."""
    from mimic.policies.correspondence.mlp import MLPModel
    from mimic.policies.correspondence.model import Standardiser

    rng = np.random.default_rng(depth)
    dims = [14] + [48] * (depth + 1) + [7]
    W = [rng.normal(0, 1 / np.sqrt(dims[i]), (dims[i + 1], dims[i])) for i in range(depth + 2)]
    b = [rng.normal(0, 0.3, dims[i + 1]) for i in range(depth + 2)]
    std = Standardiser(
        rng.normal(size=14), rng.uniform(0.5, 2, 14), rng.normal(size=7), rng.uniform(0.5, 2, 7)
    )
    m = MLPModel(depth, 48, W, b, std)
    fast = m.predict_one_fast()
    X = rng.normal(size=(20, 14))
    np.testing.assert_allclose(np.array([fast(x) for x in X]), m.predict(X), atol=1e-12)
    assert fast(X[0]) is not fast(X[1])  # a fresh output each call, not a shared buffer


def test_early_stopping_keeps_the_best_validation_epoch():
    """A wide net on few noisy samples overfits; with patience it stops and returns the best-val weights."""
    from mimic.policies.correspondence.mlp import train_net

    rng = np.random.default_rng(0)
    X = rng.normal(size=(140, 14))
    Y = np.tanh(X[:, :7]) + rng.normal(0, 0.5, (140, 7))  # mostly noise: memorising it hurts validation
    Zx, Zy, V = X[:100], Y[:100], (X[100:], Y[100:])
    cfg = MLPConfig(depth=2, width=128, lr=1e-2, batch_size=16, max_epochs=300, patience=5)
    r = train_net(Zx, Zy, V, cfg.depth, cfg.width, cfg, seed=0)
    assert r.best_epoch is not None and not r.converged
    assert len(r.val_loss) == r.best_epoch + 1 + cfg.patience  # stopped exactly `patience` epochs later
    assert r.best_epoch == int(np.argmin(r.val_loss))
    with torch.inference_mode():
        kept = float(
            torch.mean((r.net(torch.as_tensor(V[0], dtype=torch.float32)) - torch.as_tensor(V[1])) ** 2)
        )
    assert kept == pytest.approx(r.val_loss[r.best_epoch], rel=1e-5)  # the best epoch's weights, not the last
    off = train_net(
        Zx,
        Zy,
        V,
        cfg.depth,
        cfg.width,
        MLPConfig(**{**cfg.__dict__, "patience": 0, "max_epochs": 40}),
        seed=0,
    )
    assert off.best_epoch is None and len(off.val_loss) == 40
