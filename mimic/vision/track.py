"""Mop-head tracking in the orthographic box view with OpenCV's MIL tracker (thesis §4.2.1).

The thesis used OpenCV's Boosting tracker (online AdaBoost); the headless OpenCV build ships MIL
(Babenko et al., multiple-instance online boosting), the closest relative available. The tracker
is started from an initial box — given, or found as the largest mop-head-coloured blob (the
Swiffer head's green) in the first warped frame — and updated every frame; the mop position is the
centre of its box, mapped to box coordinates through the known corners.
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

from mimic.errors import DatasetError

MOP_GREEN_LO = np.array([45, 90, 60], dtype=np.uint8)  # HSV (OpenCV scale) of the mop head
MOP_GREEN_HI = np.array([85, 255, 255], dtype=np.uint8)


def find_mop_box(rgb: np.ndarray, pad_px: int = 3) -> tuple[int, int, int, int]:
    """``(x, y, w, h)`` around the largest mop-head-coloured blob (padded), for the tracker's start."""
    mask = cv2.inRange(cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV), MOP_GREEN_LO, MOP_GREEN_HI)
    n, _, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    if n <= 1:
        raise DatasetError("no mop head (green blob) found in the first frame; give --init-box x,y,w,h")
    k = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    x, y, w, h = (int(v) for v in stats[k, :4])
    H, W = mask.shape
    x0, y0 = max(0, x - pad_px), max(0, y - pad_px)
    return x0, y0, min(W - x0, w + 2 * pad_px), min(H - y0, h + 2 * pad_px)


def track_mil(
    frames: Sequence[np.ndarray], init_box: tuple[int, int, int, int]
) -> tuple[np.ndarray, np.ndarray]:
    """Box centres ``(N, 2)`` px and a per-frame ``ok`` flag ``(N,)`` from ``cv2.TrackerMIL``.

    Where the tracker reports a loss, the last good centre is held (and ``ok`` is False).
    """
    if len(frames) == 0:
        raise DatasetError("no frames to track")
    x, y, w, h = (int(v) for v in init_box)
    tracker = cv2.TrackerMIL.create()
    tracker.init(cv2.cvtColor(frames[0], cv2.COLOR_RGB2BGR), (x, y, w, h))
    centres, ok = [np.array([x + w / 2, y + h / 2])], [True]
    for f in frames[1:]:
        found, box = tracker.update(cv2.cvtColor(f, cv2.COLOR_RGB2BGR))
        if found:
            bx, by, bw, bh = box
            centres.append(np.array([bx + bw / 2, by + bh / 2]))
        else:
            centres.append(centres[-1].copy())
        ok.append(bool(found))
    return np.array(centres), np.array(ok)
