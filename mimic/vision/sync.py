"""Blue-sheet synchronisation of multi-view videos (thesis §4.3.3, Fig. 15).

Every take starts with a helper bringing a blue sheet into view and taking it back out. Per video:
segment the sheet by colour (HSV thresholds on OpenCV's 0-180 hue scale), take its centre per
frame (the centroid of the largest blue blob), and find the frame where its motion reverses:
while the sheet comes in, its centre's coordinate along the direction of motion is strictly
increasing (or decreasing); "we keep on discarding the frames till this trend breaks". Frames
before that moment are dropped in every view, which aligns the views.

To be robust to pixel noise the reversal is found from the sheet's whole in-and-out stroke, not
from one frame: the extremum of the centre's coordinate (along the axis of its largest excursion)
over the first visible stretch brackets it — the last frame of the monotonic trend, the frame the
thesis's rule stops at — and the reversal instant is the symmetry centre of the stroke: for every
level the coordinate passes on the way in and again on the way out (linear interpolation between
frames), the midpoint of the two crossing times; their median is the reversal in fractional
frames, and the clapper frame is the frame nearest to it. The sheet is brought in and taken out
the same way, so this holds under any perspective (a monotone image of a symmetric path is
symmetric); the extremum alone is off by a frame when noise or a camera's sub-frame phase puts
two samples near the top level.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import cv2
import numpy as np

from mimic.errors import DatasetError

# HSV range of the blue sheet (OpenCV: H 0..180, S, V 0..255): saturated blue, not too dark.
BLUE_LO = np.array([100, 120, 50], dtype=np.uint8)
BLUE_HI = np.array([130, 255, 255], dtype=np.uint8)


@dataclass(frozen=True)
class ClapperTrack:
    centres_px: np.ndarray  # (N, 2) sheet centre per frame (x, y pixels), NaN where not visible
    areas_px: np.ndarray  # (N,) blob area per frame
    clapper_frame: int  # index of the reversal frame
    axis: int  # 0 = x, 1 = y: the axis of the sheet's motion


def blue_mask(rgb: np.ndarray) -> np.ndarray:
    """Binary mask (H, W) uint8 of the blue-sheet colour, opened to remove speckle noise."""
    hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
    mask = cv2.inRange(hsv, BLUE_LO, BLUE_HI)
    return cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))


def sheet_centre(rgb: np.ndarray, min_area_frac: float = 2e-4) -> tuple[np.ndarray, float]:
    """Centre ``(x, y)`` px and area of the largest blue blob, or NaNs when it is too small."""
    mask = blue_mask(rgb)
    n, _, stats, cents = cv2.connectedComponentsWithStats(mask, connectivity=8)
    if n <= 1:
        return np.full(2, np.nan), 0.0
    k = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    area = float(stats[k, cv2.CC_STAT_AREA])
    if area < min_area_frac * mask.size:
        return np.full(2, np.nan), area
    return cents[k].astype(float), area


def track_sheet(frames: Iterable[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Sheet centre (N, 2) and area (N,) for every frame."""
    cs, areas = [], []
    for f in frames:
        c, a = sheet_centre(f)
        cs.append(c)
        areas.append(a)
    if not cs:
        raise DatasetError("no frames to track the blue sheet in")
    return np.array(cs), np.array(areas)


def first_visible_run(visible: np.ndarray, max_gap: int = 2, min_len: int = 5) -> tuple[int, int]:
    """``[start, stop)`` of the first stretch of visible frames (gaps ≤ ``max_gap`` bridged)."""
    idx = np.flatnonzero(visible)
    if len(idx) == 0:
        return -1, -1
    start = prev = int(idx[0])
    for i in idx[1:]:
        if i - prev > max_gap + 1:
            if prev + 1 - start >= min_len:
                return start, prev + 1
            start = int(i)
        prev = int(i)
    return (start, prev + 1) if prev + 1 - start >= min_len else (-1, -1)


def clapper_frame(centres_px: np.ndarray, source: str = "video") -> tuple[int, int]:
    """``(frame, axis)`` of the sheet's reversal in its first visible stretch."""
    visible = np.all(np.isfinite(centres_px), axis=1)
    a, b = first_visible_run(visible)
    if a < 0:
        raise DatasetError(
            f"{source}: no blue sheet (clapper) found; expected a blue sheet brought into view and out at the start"
        )
    run = centres_px[a:b]
    ok = np.all(np.isfinite(run), axis=1)
    span = np.nanmax(run, axis=0) - np.nanmin(run, axis=0)
    axis = int(np.argmax(span))
    s = run[:, axis]
    first = s[ok][0]
    dev = np.where(ok, np.abs(s - first), -np.inf)
    peak = int(np.argmax(dev))
    return a + round(symmetry_centre(np.where(ok, dev, np.nan), peak)), axis


def symmetry_centre(dev: np.ndarray, peak: int, n_levels: int = 15) -> float:
    """Fractional frame about which the stroke ``dev`` (N,) rises to ``dev[peak]`` and falls back.

    Levels between the lower of the two ends' values and the peak (their upper 80 %, away from
    the flat top): each is crossed once on the way in and once on the way out; the median of the
    crossing midpoints. Falls back to ``peak`` where either side has too few frames.
    """
    up, down = dev[: peak + 1], dev[peak:]
    up_ok, down_ok = np.isfinite(up), np.isfinite(down)
    if up_ok.sum() < 3 or down_ok.sum() < 3:
        return float(peak)
    lo = max(np.nanmin(up), np.nanmin(down))
    top = dev[peak]
    if not top > lo:
        return float(peak)
    mids = []
    for level in lo + (top - lo) * np.linspace(0.2, 0.8, n_levels):
        t_in = _crossing(np.flatnonzero(up_ok), up[up_ok], level)
        t_out = _crossing(np.flatnonzero(down_ok), down[down_ok], level, falling=True)
        if t_in is not None and t_out is not None:
            mids.append(0.5 * (t_in + peak + t_out))
    return float(np.median(mids)) if mids else float(peak)


def _crossing(t: np.ndarray, y: np.ndarray, level: float, falling: bool = False) -> float | None:
    """Interpolated time where ``y`` (sampled at ``t``) last rises through / first falls through ``level``."""
    pairs = range(len(y) - 1) if falling else range(len(y) - 2, -1, -1)
    for i in pairs:
        y0, y1 = y[i], y[i + 1]
        if (y0 >= level > y1) if falling else (y0 < level <= y1):
            return float(t[i] + (level - y0) / (y1 - y0) * (t[i + 1] - t[i]))
    return None


def find_clapper(frames: Iterable[np.ndarray], source: str = "video") -> ClapperTrack:
    """Track the sheet in ``frames`` and locate the clapper frame (the motion reversal)."""
    cs, areas = track_sheet(frames)
    frame, axis = clapper_frame(cs, source)
    return ClapperTrack(cs, areas, frame, axis)
