"""The One Euro filter (Casiez, Roussel & Vogel, CHI 2012) on the correspondence model's joint output.

VR and gesture interfaces smooth tracked signals with it: a first-order low-pass whose cutoff rises
with the signal's speed, so jitter is removed when the hand is (nearly) still and lag stays small
when it moves. Per dimension, at sampling period ``T_e``:

    α(f_c) = 1 / (1 + τ / T_e),  τ = 1 / (2π f_c)
    ẋ̂_i = α(d_cutoff) · (x_i − x̂_{i−1}) / T_e + (1 − α(d_cutoff)) · ẋ̂_{i−1}
    f_c = min_cutoff + β · |ẋ̂_i|
    x̂_i = α(f_c) · x_i + (1 − α(f_c)) · x̂_{i−1}

Parameters (:class:`OneEuroConfig`, set once from the paper and the task, never per model):
``min_cutoff_hz`` = 1 Hz and ``d_cutoff_hz`` = 1 Hz are the paper's recommended starting values; a
teleoperator's deliberate motion in this task is below ~1 Hz (the operator's visual servo crosses
over near 0.4 Hz) while model jitter from sway and tracking noise extends above it. ``beta`` =
0.5 s/rad raises the cutoff to 1.5 Hz at 1 rad/s of joint speed (Baxter's joints are limited to
2–4 rad/s), the paper's procedure of increasing β until fast motion no longer lags visibly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mimic.config import require


@dataclass(frozen=True)
class OneEuroConfig:
    """The filter's parameters (module docstring); ``enabled = False`` passes the signal through."""

    enabled: bool = True  # default on in teleoperation
    min_cutoff_hz: float = 1.0  # cutoff at rest (Hz); > 0
    beta: float = 0.5  # cutoff slope with speed (Hz per rad/s); >= 0
    d_cutoff_hz: float = 1.0  # cutoff of the speed estimate (Hz); > 0

    def __post_init__(self) -> None:
        require(
            self.min_cutoff_hz > 0 and self.d_cutoff_hz > 0 and self.beta >= 0,
            f"one-euro filter: min_cutoff_hz and d_cutoff_hz must be > 0 and beta >= 0, got "
            f"{self.min_cutoff_hz}, {self.d_cutoff_hz}, {self.beta}",
        )


def _alpha(cutoff_hz: np.ndarray | float, dt_s: float) -> np.ndarray | float:
    tau = 1.0 / (2.0 * np.pi * cutoff_hz)
    return 1.0 / (1.0 + tau / dt_s)


class OneEuroFilter:
    """Filters a vector signal sampled every ``dt_s`` seconds (module docstring)."""

    def __init__(self, config: OneEuroConfig, dt_s: float) -> None:
        self.config, self.dt_s = config, dt_s
        self._a_d = float(_alpha(config.d_cutoff_hz, dt_s))
        self._x: np.ndarray | None = None
        self._dx: np.ndarray | None = None

    def reset(self, x0: np.ndarray | None = None) -> None:
        """Forget the past; with ``x0`` the filter starts at rest there."""
        self._x = None if x0 is None else np.array(x0, dtype=float)
        self._dx = None if x0 is None else np.zeros_like(self._x)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if not self.config.enabled:
            return x
        if self._x is None or self._dx is None:
            self._x, self._dx = x.copy(), np.zeros_like(x)
            return x.copy()
        c = self.config
        self._dx = self._a_d * (x - self._x) / self.dt_s + (1.0 - self._a_d) * self._dx
        a = _alpha(c.min_cutoff_hz + c.beta * np.abs(self._dx), self.dt_s)
        self._x = a * x + (1.0 - a) * self._x
        return self._x.copy()
