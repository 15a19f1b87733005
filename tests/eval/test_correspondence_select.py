"""The MLP selection rule's candidate names and choice (mimic.eval.correspondence_select)."""

from __future__ import annotations

import pytest

from mimic.errors import ConfigError
from mimic.eval.correspondence_select import parse_candidate
from mimic.policies.correspondence.config import MLPConfig, SelectConfig


def test_a_candidate_name_sets_depth_width_activation_penalty_and_ensemble():
    base = MLPConfig(batch_size=256, patience=10)
    c = parse_candidate("1x128-tanh-s0.1-e3", base)
    assert (c.depth, c.width, c.activation, c.smoothness, c.ensemble) == (1, 128, "tanh", 0.1, 3)
    assert c.batch_size == 256 and c.patience == 10  # the rest from the recipe
    thesis = parse_candidate("5x64-sigmoid", base)
    assert (thesis.depth, thesis.width, thesis.smoothness, thesis.ensemble) == (5, 64, 0.0, 1)
    with pytest.raises(ConfigError, match=r"select candidate '5by64': expected DEPTHxWIDTH-ACTIVATION"):
        parse_candidate("5by64", base)
    with pytest.raises(ConfigError, match="mlp activation must be sigmoid or tanh, got 'relu'"):
        parse_candidate("2x64-relu", base)


def test_the_shipped_recipe_states_the_rule_and_holds_the_chosen_network():
    from mimic.policies.correspondence.config import CorrespondenceConfig
    from mimic.policies.runtime import load_recipe

    cfg = load_recipe(CorrespondenceConfig, None, {}, default="policies/correspondence-mlp.toml")
    assert isinstance(cfg.select, SelectConfig) and "5x64-sigmoid" in cfg.select.candidates
    assert (cfg.select.sigma_floor, cfg.select.max_nonpositive) == (0.2, 0.1)
    assert (cfg.mlp.depth, cfg.mlp.width, cfg.mlp.activation) == (1, 128, "sigmoid")
    assert (cfg.inputs, cfg.target, cfg.posture) == ("per-arm", "task", "comfortable")
