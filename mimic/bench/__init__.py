"""Benchmarks: every figure is a ratio against a baseline measured in the same run, same machine."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class BenchRow:
    """One benchmark line: ``value`` against ``baseline`` measured in the same run."""

    suite: str  # bench suite name ("foundation", "correspondence", ...)
    name: str  # what was measured, e.g. "kinematic replay"
    value: float  # the measurement
    unit: str  # e.g. "frames/s", "µs", "s", "%"
    baseline_name: str = ""  # what it is compared with, e.g. "bare mj_forward loop"
    baseline: float | None = None  # the baseline's measurement, same unit
    target: str = ""  # the target as text, e.g. ">= 5000 frames/s"
    met: bool | None = None  # whether the target is met (None: no target)
    note: str = ""  # why a target is missed, or how it was measured

    @property
    def ratio(self) -> float | None:
        if self.baseline in (None, 0):
            return None
        return self.value / self.baseline
