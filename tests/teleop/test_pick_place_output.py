"""Table IV's files and several runs combined into one table (paired, no repeated trial)."""

from __future__ import annotations

import json

import pytest

from mimic.errors import ConfigError
from mimic.teleop.pick_place_output import Table4Doc, combine, load_table4, write_table4
from mimic.teleop.pick_place_report import TrialResult

CONTEXT = {
    "seed": 4,
    "population": {"stature_mean_m": 1.7},
    "operators": [{"id": 100}],
    "population_source": "x",
}


def _doc(policy: str, ok: int, n: int = 3, **context) -> Table4Doc:
    rs = [
        TrialResult(policy, 0, t, t < ok, 9.0 if t < ok else 60.0, "retreat" if t < ok else "reach", 0.01)
        for t in range(n)
    ]
    jitter = {policy: [{"raw_m": 0.02, "filtered_m": 0.015}]}
    return Table4Doc(rs, jitter, {policy: {"jitter_m": 0.015}}, {**CONTEXT, **context})


def test_a_run_written_and_read_back_is_the_same_table(tmp_path):
    doc = _doc("linear", 2)
    files = write_table4(tmp_path, doc)
    assert [f.name for f in files] == ["table4.md", "results.json", "control_vs_success.png"]
    back = load_table4(tmp_path)
    assert back.results == doc.results and back.jitter == doc.jitter and back.control == doc.control
    assert back.context == doc.context and back.markdown() == doc.markdown()
    assert "| linear | 67 (2/3) |" in (tmp_path / "table4.md").read_text()
    assert json.loads((tmp_path / "results.json").read_text())["table4"][0]["successes"] == 2


def test_combined_runs_give_one_table_and_refuse_unpaired_or_repeated_trials(tmp_path):
    both = combine([_doc("linear", 2), _doc("mlp", 3)], ["a", "b"])
    assert [r.policy for r in both.results] == ["linear"] * 3 + ["mlp"] * 3
    assert set(both.control) == {"linear", "mlp"} and both.context["combined_from"] == ["a", "b"]
    md = both.markdown()
    assert "| linear | 67 (2/3) |" in md and "| mlp | 100 (3/3) |" in md
    with pytest.raises(ConfigError, match="b and a differ in 'seed'; their trials are not paired"):
        combine([_doc("linear", 2), _doc("mlp", 3, seed=5)], ["a", "b"])
    with pytest.raises(ConfigError, match="linear operator 0 trial 0 is in both a and b"):
        combine([_doc("linear", 2), _doc("linear", 1)], ["a", "b"])
    with pytest.raises(ConfigError, match=r"no results\.json"):
        load_table4(tmp_path / "missing")
