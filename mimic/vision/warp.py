"""The yellow box: corner detection and the perspective warp to an orthographic view (thesis §4.2.1).

Box frame (m, on the floor): ``u`` forward from the near tape edge (0 .. ``depth``), ``v`` to the left
(−width/2 .. width/2). The orthographic view has ``px_per_m`` pixels per metre with ``u`` to the
right and ``v`` up: ortho pixel ``(col, row) = (u · s, (width/2 − v) · s)``. The homography ``H``
maps image pixels to ortho pixels; it is computed from the four box corners,
``cv2.getPerspectiveTransform(corners_px, corners_ortho)``, and maps points with
``x' ∝ H [x y 1]ᵀ`` (a test round-trips the corners).

Corners are found by colour: the yellow tape in the temporal median of a video's frames (the
median removes the moving person and mop), the inner contour of the tape ring (the box's inside
edge), simplified to a quadrilateral. The image corners come back in the order bottom-left,
bottom-right, top-right, top-left; which box corner each one is depends on where the camera stands,
given as ``corner_uv`` (box coordinates of those four image corners).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import cv2
import numpy as np
import numpy.typing as npt

from mimic.errors import DatasetError

if TYPE_CHECKING:
    import mujoco  # imported at run time only after the rendering backend is set (render_env)

BOX_DEPTH_M, BOX_WIDTH_M = 0.9144, 1.2192
YELLOW_LO = np.array([18, 70, 90], dtype=np.uint8)  # blurred, compressed tape loses saturation
YELLOW_HI = np.array([38, 255, 255], dtype=np.uint8)
# Box coordinates (u, v) of the image corners [bottom-left, bottom-right, top-right, top-left] for a
# camera standing to the box's right (−v side) looking across it, u to the image right (the
# simulated demonstration room's third-person camera).
CORNER_UV_RIGHT_SIDE_CAMERA = (
    (0.0, -BOX_WIDTH_M / 2),
    (BOX_DEPTH_M, -BOX_WIDTH_M / 2),
    (BOX_DEPTH_M, BOX_WIDTH_M / 2),
    (0.0, BOX_WIDTH_M / 2),
)


@dataclass(frozen=True)
class BoxWarp:
    """Image ↔ box-frame mapping of one static camera."""

    H: np.ndarray  # (3, 3) homography image px -> ortho px
    corners_px: np.ndarray  # (4, 2) image corners used
    corner_uv: np.ndarray  # (4, 2) their box coordinates (m)
    px_per_m: float

    @property
    def ortho_size(self) -> tuple[int, int]:
        """``(width, height)`` of the orthographic view in pixels."""
        return round(BOX_DEPTH_M * self.px_per_m), round(BOX_WIDTH_M * self.px_per_m)

    def warp(self, rgb: np.ndarray) -> np.ndarray:
        """The orthographic view of the box (everything outside it cropped away)."""
        return cv2.warpPerspective(rgb, self.H, self.ortho_size, flags=cv2.INTER_LINEAR)

    def ortho_to_uv(self, px: np.ndarray) -> np.ndarray:
        """Ortho pixels ``(..., 2)`` (col, row) → box coordinates ``(..., 2)`` (u, v) in m."""
        px = np.asarray(px, dtype=float)
        return np.stack([px[..., 0] / self.px_per_m, BOX_WIDTH_M / 2 - px[..., 1] / self.px_per_m], axis=-1)

    def uv_to_ortho(self, uv: np.ndarray) -> np.ndarray:
        uv = np.asarray(uv, dtype=float)
        return np.stack([uv[..., 0] * self.px_per_m, (BOX_WIDTH_M / 2 - uv[..., 1]) * self.px_per_m], axis=-1)

    def image_to_uv(self, px: np.ndarray) -> np.ndarray:
        """Image pixels ``(N, 2)`` → box coordinates ``(N, 2)`` through ``H`` (floor points)."""
        pts = cv2.perspectiveTransform(np.asarray(px, dtype=np.float64).reshape(-1, 1, 2), self.H).reshape(
            -1, 2
        )
        return self.ortho_to_uv(pts)


def make_warp(corners_px: npt.ArrayLike, corner_uv: npt.ArrayLike, px_per_m: float = 100.0) -> BoxWarp:
    """The warp from four image corners ``(4, 2)`` px and their box coordinates ``(u, v)`` ``(4, 2)`` m."""
    px = np.asarray(corners_px, dtype=np.float64).reshape(4, 2)
    uv = np.asarray(corner_uv, dtype=np.float64).reshape(4, 2)
    stub = BoxWarp(np.eye(3), px, uv, px_per_m)
    dst = stub.uv_to_ortho(uv).astype(np.float32)
    H = cv2.getPerspectiveTransform(px.astype(np.float32), dst)
    return BoxWarp(H, px, uv, px_per_m)


def order_corners(pts: np.ndarray) -> np.ndarray:
    """Four points ordered bottom-left, bottom-right, top-right, top-left (image y down)."""
    pts = np.asarray(pts, dtype=float).reshape(4, 2)
    c = pts.mean(axis=0)
    ang = np.arctan2(-(pts[:, 1] - c[1]), pts[:, 0] - c[0])  # counter-clockwise as seen, y up
    order = np.argsort(ang)  # from −π: bottom-left first, then bottom-right, top-right, top-left
    return pts[order]


def detect_box_corners(frames: Sequence[np.ndarray], source: str = "video") -> np.ndarray:
    """Inner corners (4, 2) px of the yellow tape rectangle, ordered as :func:`order_corners`."""
    if len(frames) == 0:
        raise DatasetError(f"{source}: no frames to find the yellow box in")
    step = max(1, len(frames) // 30)
    median = np.median(np.stack(frames[::step]), axis=0).astype(np.uint8)
    hsv = cv2.cvtColor(median, cv2.COLOR_RGB2HSV)
    mask = cv2.inRange(hsv, YELLOW_LO, YELLOW_HI)
    k = 5 if min(mask.shape) < 160 else 3  # thin tape in small frames: bridge wider gaps
    mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, np.ones((k, k), np.uint8))
    contours, hierarchy = cv2.findContours(mask, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_SIMPLE)
    holes = [
        c for c, h in zip(contours, hierarchy[0] if hierarchy is not None else [], strict=False) if h[3] >= 0
    ]
    if not holes:
        raise DatasetError(
            f"{source}: no closed yellow box outline found (is the 3 ft x 4 ft tape rectangle in view?)"
        )
    hole = max(holes, key=cv2.contourArea)
    if cv2.contourArea(hole) < 0.01 * mask.size:
        raise DatasetError(
            f"{source}: the yellow outline found is too small ({cv2.contourArea(hole):.0f} px²)"
        )
    hull = cv2.convexHull(hole)
    peri = cv2.arcLength(hull, True)
    for eps in (0.02, 0.04, 0.06, 0.08):
        quad = cv2.approxPolyDP(hull, eps * peri, True)
        if len(quad) == 4:
            return order_corners(quad.reshape(4, 2).astype(float))
    raise DatasetError(f"{source}: the yellow outline is not a quadrilateral (give the corners instead)")


def project_points(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    camera: str,
    points_world: np.ndarray,
    width: int,
    height: int,
) -> np.ndarray:
    """Pixel coordinates ``(N, 2)`` of world points in a MuJoCo camera (pinhole, fovy; OpenCV convention)."""
    cam = model.camera(camera)
    cid = cam.id
    pos = data.cam_xpos[cid]
    R = data.cam_xmat[cid].reshape(3, 3)  # columns: camera x (right), y (up), z (backwards)
    fovy = float(model.cam_fovy[cid])
    f = 0.5 * height / np.tan(np.deg2rad(fovy) / 2)
    p_cam = (np.asarray(points_world, dtype=float) - pos) @ R
    x = width / 2 + f * p_cam[:, 0] / -p_cam[:, 2]
    y = height / 2 - f * p_cam[:, 1] / -p_cam[:, 2]
    return np.stack([x, y], axis=1)
