"""Table IV's files: ``table4.md``, ``results.json`` and ``control_vs_success.png``; several runs combined.

One run of ``mimic teleop pick-place`` writes them to its run log. Long measurements run in chunks
(one command per policy group, each stoppable: ``trials.json`` is rewritten after every trial);
``--combine RUN_DIR...`` reads the chunks' ``results.json`` and writes the one table of all of them,
after checking that they are pairable (same seed, operators and population) and do not repeat a trial.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from mimic.errors import ConfigError
from mimic.teleop.pick_place_control import controllability_table, plot_control_vs_success
from mimic.teleop.pick_place_report import TrialResult, jitter_table, phase_table, table4, table4_rows

RESULTS = "results.json"
PAIRED_KEYS = ("seed", "population", "operators")  # what two runs must share for their rows to be paired


@dataclass
class Table4Doc:
    """Everything Table IV prints: the trials, per-policy measurements, and the run's context."""

    results: list[TrialResult]
    jitter: dict[str, list[dict[str, float]]] = field(default_factory=dict)
    control: dict[str, dict[str, float]] = field(default_factory=dict)  # controllability per policy
    context: dict[str, Any] = field(default_factory=dict)  # seed, population, operators, task range, ...

    def markdown(self) -> str:
        parts = [table4(self.results), phase_table(self.results)]
        if self.jitter:
            parts.append(jitter_table(self.jitter))
        if self.control:
            parts.append(
                "Controllability over the operator's hand range (see the plot control_vs_success.png):\n\n"
                + controllability_table(self.control, table4_rows(self.results))
            )
        if self.context.get("task_in_range_md"):
            parts.append(self.context["task_in_range_md"])
        if self.context.get("population_source"):
            n = len(self.context.get("operators", []))
            parts.append(f"Operators: {n} drawn from the {self.context['population_source']}.")
        return "\n\n".join(parts)


def write_table4(out_dir: Path, doc: Table4Doc) -> list[Path]:
    """The files of ``doc`` in ``out_dir``: table4.md, results.json and (with controllability) the plot."""
    rows = table4_rows(doc.results)
    md = out_dir / "table4.md"
    md.write_text(doc.markdown() + "\n")
    data = {
        "table4": rows,
        "jitter": doc.jitter,
        "control": doc.control,
        **doc.context,
        "trials": [asdict(r) for r in doc.results],
    }
    (out_dir / RESULTS).write_text(json.dumps(data, indent=2))
    out = [md, out_dir / RESULTS]
    png = (
        plot_control_vs_success(doc.control, rows, out_dir / "control_vs_success.png")
        if doc.control
        else None
    )
    return out + ([png] if png is not None else [])


def load_table4(path: Path) -> Table4Doc:
    """A run's Table IV from its ``results.json`` (``path``: the file or the run folder)."""
    f = path / RESULTS if path.is_dir() else path
    if not f.is_file():
        raise ConfigError(f"{path}: no {RESULTS} (give a teleop pick-place run folder or its {RESULTS})")
    try:
        data = json.loads(f.read_text())
        results = [TrialResult(**t) for t in data["trials"]]
    except (json.JSONDecodeError, KeyError, TypeError) as e:
        raise ConfigError(f"{f}: not a teleop pick-place {RESULTS} ({e})") from e
    skip = {"table4", "jitter", "control", "trials"}
    context = {k: v for k, v in data.items() if k not in skip}
    return Table4Doc(results, data.get("jitter") or {}, data.get("control") or {}, context)


def combine(docs: list[Table4Doc], names: list[str]) -> Table4Doc:
    """One Table IV of several runs; runs that are not pairable, or repeat a trial, are an error."""
    if not docs:
        raise ConfigError("--combine: give at least one run folder")
    first = docs[0].context
    for doc, name in zip(docs[1:], names[1:], strict=True):
        for k in PAIRED_KEYS:
            if doc.context.get(k) != first.get(k):
                raise ConfigError(
                    f"--combine: {name} and {names[0]} differ in {k!r}; their trials are not paired "
                    "(run every chunk with the same --seed, --operators and dataset population)"
                )
    seen: dict[tuple[str, int, int], str] = {}
    out = Table4Doc([], {}, {}, dict(first))
    for doc, name in zip(docs, names, strict=True):
        for r in doc.results:
            key = (r.policy, r.operator, r.trial)
            if key in seen:
                raise ConfigError(
                    f"--combine: {r.policy} operator {r.operator} trial {r.trial} is in both {seen[key]} and {name}"
                )
            seen[key] = name
            out.results.append(r)
        out.jitter.update(doc.jitter)
        out.control.update(doc.control)
    out.context["combined_from"] = names
    return out
