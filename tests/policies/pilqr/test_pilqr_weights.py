"""``mimic train pilqr --select-weights``: the grid, the criterion, the perturbations and their errors."""

from __future__ import annotations

import dataclasses
import tomllib
from types import SimpleNamespace

import numpy as np
import pytest

from mimic.config import from_dict
from mimic.errors import ConfigError, DatasetError
from mimic.policies.pilqr import weights
from mimic.policies.pilqr.config import PilqrConfig, SelectConfig
from mimic.policies.pilqr.mop import LAYOUT
from mimic.policies.pilqr.perturb import declared_perturbations, human_uv_at_steps

T = 6


def _run(dist: float, z: float) -> tuple[np.ndarray, np.ndarray]:
    """States whose embedding is ``dist`` from v = 0 and whose pad is at height ``z``; zero actions."""
    X = np.zeros((T, LAYOUT.dim))
    X[:, LAYOUT.w.start] = dist
    X[:, LAYOUT.z] = z
    return X, np.zeros((T, 6))


def _cfg(**select) -> PilqrConfig:
    return dataclasses.replace(PilqrConfig(horizon=T), select=SelectConfig(**select))


def test_imitation_auc_counts_costlier_perturbations_and_half_ties():
    assert weights.imitation_auc({"imitation": 1.0, "a": 2.0, "b": 0.5, "c": 1.0, "d": 3.0}) == pytest.approx(
        2.5 / 4
    )


def test_grid_keeps_the_written_order_and_drops_settings_that_cannot_be_costs():
    g = weights.grid(SelectConfig(alpha=[0.0, 1.0], beta=[0.0], a1=[100.0, 1000.0], a2=[500.0], z_offset=[0.0],
                                  burn_in_steps=[0]))  # fmt: skip
    assert [(w["alpha"], w["a1"]) for w in g] == [(1.0, 100.0)]  # α = β = 0 and a2 < a1 are left out


def test_selection_maximises_the_training_auc_and_breaks_ties_by_grid_order():
    """Take: the imitation is on the path but 4 cm up; a perturbation is on the floor 0.3 off the path.
    With a1 = 1000 the height term (1000 · 0.04² = 1.6/step) outweighs the TCN term (0.3² = 0.09): the
    perturbation wins; with a1 = 0 the imitation wins. Both a1 = 0 and 10 reach AUC 1: the first is chosen."""
    v = np.zeros((T, LAYOUT.embed_dim))
    runs = {"imitation": _run(0.0, 0.04), "off": _run(0.3, 0.0), "far": _run(0.5, 0.04)}
    cfg = _cfg(beta=[0.0], a1=[1000.0, 0.0, 10.0], a2=[10000.0], z_offset=[0.0], burn_in_steps=[0])
    best = weights.select(cfg, {0: (v, runs), 1: (v, runs)})
    assert best["weights"]["a1"] == 0.0 and best["criterion"] == 1.0
    costs = weights.total_costs(weights.with_weights(cfg, {"a1": 1000.0, "beta": 0.0}), v, runs)
    assert costs["imitation"] == pytest.approx(T * 1000 * 0.04**2) and costs["off"] == pytest.approx(T * 0.09)


def test_burn_in_removes_the_first_steps_from_the_state_cost():
    v = np.zeros((T, LAYOUT.embed_dim))
    cfg = weights.with_weights(_cfg(), {"alpha": 1.0, "beta": 0.0, "a1": 0.0, "burn_in_steps": 2})
    assert weights.total_costs(cfg, v, {"x": _run(0.5, 0.0)})["x"] == pytest.approx((T - 2) * 0.25)


def test_the_declared_perturbations_are_the_ones_the_recipe_states():
    uv = np.stack([np.linspace(0.2, 0.5, T + 1), np.zeros(T + 1)], axis=1)
    c = {x.name: x for x in declared_perturbations(uv)}
    assert len(c) == 1 + 4 + 16 + 6 and next(iter(c)) == "imitation"
    np.testing.assert_allclose(c["u+20cm"].uv - uv, [[0.2, 0.0]] * (T + 1))
    np.testing.assert_allclose(c["shift-1"].uv[:-1], uv[1:])  # early: the path one step ahead
    np.testing.assert_allclose(c["half"].uv - uv.mean(0), 0.5 * (uv - uv.mean(0)), atol=1e-12)
    assert c["raised"].dz_m == 0.03 and c["home"].uv is None


def test_a_take_with_no_tracked_frames_is_named():
    with pytest.raises(DatasetError, match="D episode 4: no tracked frames"):
        human_uv_at_steps(np.zeros((30, 2)), np.zeros(30, bool), np.arange(0, 12, 3), "D episode 4")


def test_select_weights_needs_two_training_takes(monkeypatch, tmp_path):
    monkeypatch.setattr(weights, "training_episodes", lambda root, held: [3])
    args = SimpleNamespace(dataset=tmp_path, tcn=tmp_path)
    with pytest.raises(DatasetError, match=r"needs at least two training takes .* found 1 \(held out: d02\)"):
        weights.collect(args, PilqrConfig(), None, ["d02"])


def test_the_written_recipe_loads_back_to_the_chosen_config(tmp_path):
    cfg = _cfg()
    result = {"weights": {"alpha": 1.0, "beta": 0.0, "gamma": 1e-3, "a1": 100.0, "a2": 1000.0, "z_offset": 0.01,
                          "burn_in_steps": 5}, "criterion": 0.9, "auc_per_take": {0: 0.9}}  # fmt: skip
    chosen = weights.write_selection(tmp_path, cfg, result, 96)
    back = from_dict(PilqrConfig, tomllib.loads((tmp_path / "pilqr.toml").read_text()), source="pilqr.toml")
    assert back == chosen and back.cost.a1 == 100.0 and back.cost.burn_in_steps == 5
    assert (tmp_path / "weights.json").is_file()


@pytest.mark.parametrize(
    ("key", "value", "expected"),
    [("a1", [-1.0], "select.a1 must hold finite numbers >= 0, got -1.0"), ("beta", [], "select.beta must list"),
     ("gamma", [0.0], "select.gamma must be > 0")],
)  # fmt: skip
def test_bad_select_grids_are_named(key, value, expected):
    with pytest.raises(ConfigError, match=expected):
        from_dict(PilqrConfig, {"select": {key: value}}, source="pilqr.toml")
