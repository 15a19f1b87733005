"""Typed configs from TOML: unknown and ill-typed keys are named, all at once."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import pytest

from mimic.config import from_dict, load_toml, require, to_dict
from mimic.errors import ConfigError


@dataclass(frozen=True)
class Inner:
    gain: float = 1.0  # a gain


@dataclass(frozen=True)
class Recipe:
    episodes: int = 2  # how many episodes
    fps: float = 20.0  # frames per second
    name: str = "x"  # a name
    arms: tuple[str, ...] = ("right",)  # which arms
    out: Path | None = None  # output folder
    inner: Inner = field(default_factory=Inner)  # a nested table

    def __post_init__(self) -> None:
        require(self.episodes >= 1, f"episodes must be >= 1, got {self.episodes}")


def test_defaults_and_conversion():
    cfg = from_dict(Recipe, {"fps": 40, "arms": ["left", "right"], "out": "a/b", "inner": {"gain": 2}})
    assert cfg.fps == 40.0 and isinstance(cfg.fps, float)
    assert cfg.arms == ("left", "right")
    assert cfg.out == Path("a/b")
    assert cfg.inner == Inner(gain=2.0)
    assert to_dict(cfg)["out"] == "a/b"


def test_every_bad_key_is_named_at_once():
    with pytest.raises(ConfigError) as exc:
        from_dict(Recipe, {"episodez": 3, "fps": "fast", "inner": {"gian": 1}}, source="r.toml")
    msg = str(exc.value)
    assert msg.startswith("r.toml: ")
    assert "unknown key 'episodez'" in msg
    assert "key 'fps' must be float, got 'fast'" in msg
    assert "r.toml [inner]: unknown key 'gian'" in msg


def test_bool_is_not_an_int():
    with pytest.raises(ConfigError, match="key 'episodes' must be int, got True"):
        from_dict(Recipe, {"episodes": True})


def test_range_check_message():
    with pytest.raises(ConfigError, match="episodes must be >= 1, got 0"):
        from_dict(Recipe, {"episodes": 0})


def test_load_toml_errors(tmp_path):
    with pytest.raises(ConfigError, match="does not exist"):
        load_toml(Recipe, tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("episodes = [")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_toml(Recipe, bad)
    good = tmp_path / "good.toml"
    good.write_text("episodes = 5\n[inner]\ngain = 0.5\n")
    assert load_toml(Recipe, good) == Recipe(episodes=5, inner=Inner(0.5))
