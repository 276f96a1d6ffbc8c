"""Single-camera intrinsics from board views, with outlier corners rejected."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from calib.board import Board
from calib.calibrate import CalibrationOptions, calibrate_board
from calib.camera import DistortionModel
from calib.compare import calibration_errors
from calib.intrinsics import calibrate_intrinsics, usable_view
from jcor.errors import JcorError
from synth_render.fixtures.observations import project_board
from synth_render.fixtures.rigs import ring_cameras


@pytest.fixture(scope="module")
def views():
    cams = ring_cameras()
    board = Board.parse("charuco:9x7:60:45")
    obs, _ = project_board(cams, board.object_points, 80, np.random.default_rng(21))
    return cams[0], board, obs[0]


def test_recovers_focal_and_rejects_a_bad_corner(views):
    cam, board, obs = views
    clean = calibrate_intrinsics(cam.name, board.object_points, obs, cam.size)
    assert abs(clean.camera.K[0, 0] / cam.K[0, 0] - 1) < 0.002
    assert clean.rms_px == pytest.approx(0.1 * np.sqrt(2), rel=0.1)
    bad = obs.copy()
    f = int(np.flatnonzero(np.isfinite(bad).all(-1).sum(-1) > 30)[0])
    k = int(np.flatnonzero(np.isfinite(bad[f]).all(-1))[5])
    bad[f, k] += [4.0, -3.0]
    res = calibrate_intrinsics(cam.name, board.object_points, bad, cam.size)
    assert res.n_rejected >= 1 and not res.inliers[f, k]
    assert abs(res.camera.K[0, 0] / cam.K[0, 0] - 1) < 0.002
    kept = calibrate_intrinsics(cam.name, board.object_points, bad, cam.size, reject_outliers=False)
    assert kept.n_rejected == 0 and kept.rms_px > res.rms_px
    # the bad corner is 5 px off: a floor above that keeps it
    loose = calibrate_intrinsics(cam.name, board.object_points, bad, cam.size, outlier_floor_px=6)
    assert loose.inliers[f, k]


def test_usable_view_and_too_few_views(views):
    cam, board, obs = views
    pts = board.object_points
    row = np.full((board.n_corners, 2), np.nan)
    row[:8] = 1.0
    assert not usable_view(pts, row)  # one row of corners: collinear
    with pytest.raises(JcorError, match="camera cam0: only 0 usable"):
        calibrate_intrinsics(cam.name, pts, np.full_like(obs, np.nan), cam.size)


def test_fisheye_model():
    cams = [
        replace(c, model=DistortionModel.FISHEYE, dist=np.array([0.06, -0.02, 0.004, 0.0]))
        for c in ring_cameras()
    ]
    board = Board.parse("charuco:9x7:60:45")
    obs, _ = project_board(cams, board.object_points, 80, np.random.default_rng(22))
    res = calibrate_intrinsics("fe", board.object_points, obs[0], cams[0].size, model="fisheye")
    assert res.camera.model is DistortionModel.FISHEYE and res.camera.dist.shape == (4,)
    assert abs(res.camera.K[0, 0] / cams[0].K[0, 0] - 1) < 0.002
    assert res.rms_px == pytest.approx(0.1 * np.sqrt(2), rel=0.1)
    # and the whole rig, refined by the bundle adjustment in COLMAP's OPENCV_FISHEYE model
    rig = calibrate_board(
        board,
        obs,
        [c.size for c in cams],
        [c.name for c in cams],
        options=CalibrationOptions(model="fisheye"),
    )
    err = calibration_errors(rig.rig, cams)
    assert max(e.rotation_deg for e in err) < 0.1 and max(e.position_mm for e in err) < 0.5
    assert rig.report.rms_px < 1.05 * 0.1 * np.sqrt(2)
