"""Reading and writing mp4 files with OpenCV (FFmpeg backend of the headless wheel).

Frames are RGB ``uint8 (H, W, 3)`` everywhere in mimic; OpenCV's BGR stays inside this module.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np

from mimic.errors import DatasetError


class Mp4Writer:
    """An mp4 (MPEG-4 part 2, ``mp4v``) file written frame by frame, like a camera does."""

    def __init__(self, path: str | Path, fps: float, width: int, height: int) -> None:
        self.path = Path(path)
        self.size = (width, height)
        self._w = cv2.VideoWriter(str(self.path), cv2.VideoWriter.fourcc(*"mp4v"), float(fps), self.size)
        if not self._w.isOpened():
            raise DatasetError(f"cannot open {self.path} for writing (OpenCV's FFmpeg backend missing?)")
        self.frames = 0

    def write(self, rgb: np.ndarray) -> None:
        if rgb.shape[:2] != (self.size[1], self.size[0]):
            raise DatasetError(
                f"{self.path}: frame {rgb.shape[:2]} does not match the video size {self.size[::-1]}"
            )
        self._w.write(cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
        self.frames += 1

    def close(self) -> None:
        self._w.release()

    def __enter__(self) -> Mp4Writer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def video_info(path: str | Path) -> tuple[float, int, int, int]:
    """``(fps, n_frames, width, height)`` of a video file (frame count as the container states it)."""
    cap = _open(path)
    try:
        return (
            float(cap.get(cv2.CAP_PROP_FPS)),
            int(cap.get(cv2.CAP_PROP_FRAME_COUNT)),
            int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)),
            int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT)),
        )
    finally:
        cap.release()


def read_frames(path: str | Path, start: int = 0, stop: int | None = None) -> Iterator[np.ndarray]:
    """RGB frames ``start .. stop - 1`` of a video, decoded in order."""
    cap = _open(path)
    try:
        i = 0
        while stop is None or i < stop:
            ok, bgr = cap.read()
            if not ok:
                break
            if i >= start:
                yield cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
            i += 1
    finally:
        cap.release()


def _open(path: str | Path) -> cv2.VideoCapture:
    p = Path(path)
    if not p.is_file():
        raise DatasetError(f"video {p} does not exist")
    cap = cv2.VideoCapture(str(p))
    if not cap.isOpened():
        raise DatasetError(f"{p}: OpenCV cannot decode this file (expected an mp4/avi video)")
    return cap
