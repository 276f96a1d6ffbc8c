"""OpenCV's stereo samples (``opencv-stereo`` of the real test data): 13 pairs, 9x6 chessboard.

Reference figures (OpenCV 5.1, README of the data): per-camera RMS 0.409 px (left), 0.459 px
(right); stereoCalibrate RMS 0.448 px (0.445 refined jointly); baseline 3.34 squares.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from calib.board import Board
from calib.bundle import BundleOptions
from calib.calibrate import CalibrationOptions, calibrate_board

pytestmark = pytest.mark.realdata


def test_opencv_stereo_pairs(shared_data):
    folder = shared_data / "opencv-stereo"
    if not folder.is_dir():
        pytest.skip(f"{folder} not found")
    board = Board.parse("chessboard:9x6:1")  # square size unknown: work in squares
    left = sorted(folder.glob("left*.jpg"))
    right = sorted(folder.glob("right*.jpg"))
    assert len(left) == len(right) == 13
    obs = np.stack(
        [
            [board.detect(cv2.imread(str(p), cv2.IMREAD_GRAYSCALE)) for p in side]
            for side in (left, right)
        ]
    )
    assert np.isfinite(obs).all()  # the board is found in all 13 pairs
    # like for like with OpenCV's figures: every corner counts, no outlier rejection
    res = calibrate_board(
        board,
        obs,
        [(640, 480)] * 2,
        ["left", "right"],
        options=CalibrationOptions(reject_outliers=False),
    )
    assert all(r.n_rejected == 0 for r in res.intrinsics) and res.n_rejected == 0
    left_rms, right_rms = (r.rms_px for r in res.intrinsics)
    assert left_rms <= 0.409
    assert right_rms <= 0.459
    assert res.report.rms_px <= 0.448  # the joint (stereo) RMS
    for q in res.report.cameras:
        assert q.rms_px <= 0.448
    baseline = np.linalg.norm(
        res.rig.camera("right").center_world - res.rig.camera("left").center_world
    )
    assert baseline == pytest.approx(3.34, abs=0.05)
    # with the default outlier rejection the rig stays the same
    robust = calibrate_board(board, obs, [(640, 480)] * 2, ["left", "right"])
    b2 = np.linalg.norm(
        robust.rig.camera("right").center_world - robust.rig.camera("left").center_world
    )
    assert b2 == pytest.approx(baseline, abs=0.02)
    assert robust.report.rms_px <= res.report.rms_px


def test_opencv_stereo_like_for_like(shared_data):
    """With OpenCV's own corner window (winSize 11, i.e. 23×23 px) and a plain least-squares
    loss, jcor reproduces the reference figures: it solves the same problem."""
    folder = shared_data / "opencv-stereo"
    if not folder.is_dir():
        pytest.skip(f"{folder} not found")
    board = Board.parse("chessboard:9x6:1")
    obs = np.stack(
        [
            [
                board.detect(cv2.imread(str(p), cv2.IMREAD_GRAYSCALE), subpix_window=23)
                for p in sorted(folder.glob(f"{side}*.jpg"))
            ]
            for side in ("left", "right")
        ]
    )
    opts = CalibrationOptions(reject_outliers=False, bundle=BundleOptions(loss="trivial"))
    res = calibrate_board(board, obs, [(640, 480)] * 2, ["left", "right"], options=opts)
    left_rms, right_rms = (r.rms_px for r in res.intrinsics)
    assert left_rms == pytest.approx(0.409, abs=0.002) and left_rms <= 0.409
    assert right_rms == pytest.approx(0.459, abs=0.002) and right_rms <= 0.459
    assert res.report.rms_px <= 0.445  # stereoCalibrate refining intrinsics jointly: 0.445
    baseline = np.linalg.norm(
        res.rig.camera("right").center_world - res.rig.camera("left").center_world
    )
    assert baseline == pytest.approx(3.34, abs=0.01)
