"""Blue-sheet sync, perspective warp, MIL tracking and flow similarity on frames with known answers."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from mimic.errors import DatasetError
from mimic.vision.flow import cosine_similarity, mean_flow
from mimic.vision.sync import clapper_frame, find_clapper
from mimic.vision.track import find_mop_box, track_mil
from mimic.vision.warp import BOX_DEPTH_M, BOX_WIDTH_M, detect_box_corners, make_warp, order_corners


def sheet_frames(reversal: int, n: int = 60, size: tuple[int, int] = (96, 128)) -> list[np.ndarray]:
    """A blue rectangle sliding in from the left, reversing at frame ``reversal``, going out."""
    out = []
    for k in range(n):
        img = np.full((*size, 3), 150, np.uint8)
        x = 140 - 9 * abs(k - reversal)  # px: in at 9 px/frame, out at 9 px/frame
        if -20 < x < size[1] + 20:
            cv2.rectangle(img, (x - 15, 30), (x + 15, 55), (20, 60, 220), -1)
        out.append(img)
    return out


@pytest.mark.parametrize("reversal", [17, 23, 30])
def test_clapper_is_the_motion_reversal(reversal: int) -> None:
    track = find_clapper(sheet_frames(reversal), "synthetic")
    assert track.clapper_frame == reversal
    assert track.axis == 0


def test_clapper_missing_names_the_video() -> None:
    blank = [np.full((48, 64, 3), 120, np.uint8)] * 10
    with pytest.raises(DatasetError, match=r"cam7\.mp4: no blue sheet"):
        find_clapper(blank, "cam7.mp4")
    with pytest.raises(DatasetError):
        clapper_frame(np.full((5, 2), np.nan), "x")


def box_image(corners: np.ndarray, size: tuple[int, int] = (240, 320)) -> np.ndarray:
    img = np.full((*size, 3), 110, np.uint8)
    poly = [corners.astype(np.int32).reshape(-1, 1, 2)]
    cv2.polylines(img, poly, True, (240, 215, 20), 12)
    cv2.fillPoly(img, poly, (110, 110, 110))  # the tape lies outside the box: its inner edge is the corners
    return img


def test_warp_round_trip_on_the_yellow_corners() -> None:
    corners = np.array([[60.0, 200.0], [270.0, 210.0], [230.0, 80.0], [95.0, 75.0]])  # BL, BR, TR, TL
    uv = [
        (0.0, -BOX_WIDTH_M / 2),
        (BOX_DEPTH_M, -BOX_WIDTH_M / 2),
        (BOX_DEPTH_M, BOX_WIDTH_M / 2),
        (0.0, BOX_WIDTH_M / 2),
    ]
    w = make_warp(corners, uv, px_per_m=200.0)
    np.testing.assert_allclose(w.image_to_uv(corners), np.array(uv), atol=1e-9)
    # detection by colour finds the tape's inner corners to within pixel rounding
    found = detect_box_corners([box_image(corners)] * 3)
    assert np.max(np.linalg.norm(found - corners, axis=1)) < 2.0
    # a point's image through the inverse homography maps back to itself
    p_uv = np.array([[0.3, 0.1]])
    p_img = cv2.perspectiveTransform(w.uv_to_ortho(p_uv).reshape(-1, 1, 2), np.linalg.inv(w.H)).reshape(-1, 2)
    np.testing.assert_allclose(w.image_to_uv(p_img), p_uv, atol=1e-9)


def test_order_corners_is_bl_br_tr_tl() -> None:
    pts = np.array([[10, 10], [100, 90], [12, 95], [95, 8]], float)  # TL, BR, BL, TR (image y down)
    np.testing.assert_array_equal(order_corners(pts), [[12, 95], [100, 90], [95, 8], [10, 10]])


def test_mil_tracks_a_moving_mop_head() -> None:
    frames, truth = [], []
    rng = np.random.default_rng(0)
    for k in range(40):
        img = rng.integers(90, 140, (120, 100, 3)).astype(np.uint8)
        cx, cy = 30 + k, 40 + 0.5 * k
        cv2.rectangle(img, (int(cx - 6), int(cy - 12)), (int(cx + 6), int(cy + 12)), (40, 170, 60), -1)
        frames.append(img)
        truth.append((cx, cy))
    box = find_mop_box(frames[0])
    centres, ok = track_mil(frames, box)
    assert ok.mean() > 0.9
    assert np.mean(np.linalg.norm(centres - np.array(truth), axis=1)) < 3.0


def test_flow_cosine_knows_directions() -> None:
    rng = np.random.default_rng(1)
    tex = cv2.GaussianBlur(rng.integers(0, 255, (140, 140)).astype(np.uint8), (5, 5), 1.5)

    def video(dx: int, dy: int) -> list[np.ndarray]:
        return [
            cv2.cvtColor(np.roll(tex, (k * dy, k * dx), axis=(0, 1))[20:120, 20:120], cv2.COLOR_GRAY2RGB)
            for k in range(6)
        ]

    right, left, down = mean_flow(video(2, 0)), mean_flow(video(-2, 0)), mean_flow(video(0, 2))
    np.testing.assert_allclose(right.mean(axis=0), [2.0, 0.0], atol=0.3)
    assert cosine_similarity(right, right)[0] == pytest.approx(1.0, abs=1e-6)
    assert cosine_similarity(right, left)[0] == pytest.approx(-1.0, abs=0.05)
    assert abs(cosine_similarity(right, down)[0]) < 0.1
    still = np.zeros_like(right)
    c, per = cosine_similarity(right, still)
    assert np.isnan(c) and np.isnan(per).all()


def test_clapper_is_the_symmetry_centre_of_the_stroke_not_a_noisy_top_sample() -> None:
    from mimic.vision.sync import symmetry_centre

    t = np.arange(45, dtype=float)
    t_rev = 20.45  # between frames 20 and 21, nearer 20
    tau = np.abs(t - t_rev)
    s = 100.0 - 9.0 * np.where(tau > 1.5, tau, (tau**2 + 1.5**2) / 3.0)  # in and out at 9 px/frame
    s[21] += 1.2  # pixel noise on one sample near the top: the extremum is now frame 21
    cs = np.stack([s, np.full_like(s, 40.0)], axis=1)
    cs[:4] = cs[41:] = np.nan  # the sheet is out of view at both ends
    assert int(np.argmax(np.nan_to_num(s - s[4], nan=-1.0))) == 21
    assert clapper_frame(cs, "x") == (20, 0)
    dev = np.abs(s - s[4])
    dev[:4] = dev[41:] = np.nan
    assert symmetry_centre(dev, 21) == pytest.approx(t_rev, abs=0.1)
