"""pycolmap bundle adjustment: exact data are recovered exactly from a perturbed start."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from calib.board import Board
from calib.bundle import BundleOptions, bundle_adjust, project_target
from calib.transform import RigidTransform, rotation_angle_deg
from synth_render.fixtures.observations import project_board
from synth_render.fixtures.rigs import ring_cameras


def test_exact_observations_recovered_exactly(rng):
    cams = ring_cameras()
    ref_from_world = cams[0].cam_from_world.inverse()
    true = [replace(c, cam_from_world=c.cam_from_world @ ref_from_world) for c in cams]
    board = Board.parse("charuco:9x7:60:45")
    obs, world_from_board = project_board(cams, board.object_points, 40, rng, noise_px=0.0)
    poses = np.stack([(cams[0].cam_from_world @ T).matrix for T in world_from_board])
    start = [true[0]] + [
        replace(
            c,
            K=c.K * [[1.01, 1, 1], [1, 1.01, 1], [1, 1, 1]],
            cam_from_world=RigidTransform.from_rvec(
                c.cam_from_world.rvec + 0.01, c.cam_from_world.translation + 5.0
            ),
        )
        for c in true[1:]
    ]
    start[0] = replace(start[0], K=start[0].K * [[0.99, 1, 1], [1, 0.99, 1], [1, 1, 1]])
    noisy_poses = poses.copy()
    noisy_poses[:, :3, 3] += rng.normal(scale=5.0, size=(40, 3))
    res = bundle_adjust(
        start,
        board.object_points,
        obs,
        noisy_poses,
        BundleOptions(refine_distortion=False, loss="trivial"),
    )
    assert res.converged and res.final_cost < 1e-8 < res.initial_cost
    assert res.rms_px < 1e-5
    for est, t in zip(res.cameras, true, strict=True):
        np.testing.assert_allclose(est.K, t.K, rtol=1e-7)
        assert rotation_angle_deg(est.cam_from_world, t.cam_from_world) < 1e-6
        np.testing.assert_allclose(
            est.cam_from_world.translation, t.cam_from_world.translation, atol=1e-5
        )
    seen = np.isfinite(obs).all(-1).any(axis=(0, 2))
    np.testing.assert_allclose(res.ref_from_target[seen], poses[seen], atol=1e-5)
    proj = project_target(res.cameras, board.object_points, res.ref_from_target)
    assert proj.shape == obs.shape


def test_reference_must_be_identity_and_options_validated():
    cams = ring_cameras()
    board = Board.parse("chessboard:4x3:10")
    obs = np.full((4, 1, 12, 2), np.nan)
    with pytest.raises(ValueError, match="reference"):
        bundle_adjust(cams, board.object_points, obs, np.full((1, 4, 4), np.nan))
    with pytest.raises(ValueError, match="observations"):
        bundle_adjust(cams, board.object_points, obs[:, :, :5], np.full((1, 4, 4), np.nan))
    with pytest.raises(ValueError, match="loss_scale_px"):
        BundleOptions(loss_scale_px=0)
    with pytest.raises(ValueError):
        BundleOptions(loss="tukey")
