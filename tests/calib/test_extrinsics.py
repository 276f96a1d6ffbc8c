"""Initial poses: transform averaging, the spanning tree, wand/board starts."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from calib.board import Board
from calib.extrinsics import (
    average_transforms,
    chain_tree,
    initial_from_board,
    initial_from_wand,
    solve_pnp,
    spanning_tree,
)
from calib.transform import RigidTransform, rotation_angle_deg
from calib.wand import builtin_wand_path, read_wand
from jcor.errors import JcorError
from synth_render.fixtures.observations import project_board, project_wand
from synth_render.fixtures.rigs import ring_cameras


def test_average_transforms_and_tree():
    base = RigidTransform.from_rvec(np.array([0.1, 0.2, 0.3]), np.array([1.0, 2.0, 3.0]))
    jitter = [
        RigidTransform.from_rvec(base.rvec + d, base.translation + 10 * d)
        for d in (np.array([0.01, 0, 0]), np.array([-0.01, 0, 0]), np.zeros(3))
    ]
    avg = average_transforms(jitter)
    assert rotation_angle_deg(avg, base) < 1e-3
    np.testing.assert_allclose(avg.translation, base.translation, atol=1e-12)
    w = np.array([[0, 5, 1, 0], [5, 0, 0, 0], [1, 0, 0, 9], [0, 0, 9, 0]], float)
    assert spanning_tree(w, list("abcd")) == [-1, 0, 0, 2]
    rel = {(0, 1): base, (0, 2): base.inverse(), (2, 3): base}
    out = chain_tree([-1, 0, 0, 2], rel)
    np.testing.assert_allclose(out[3].matrix, (base @ base.inverse()).matrix, atol=1e-12)
    w[2, 3] = w[3, 2] = 0
    with pytest.raises(JcorError, match=r"camera\(s\) d never see the target at the same time"):
        spanning_tree(w, list("abcd"))


def test_board_and_wand_starts_are_close(rng):
    cams = ring_cameras()
    ref = cams[0].cam_from_world
    board = Board.parse("charuco:9x7:60:45")
    obs, _ = project_board(cams, board.object_points, 60, rng)
    start = [replace(c, cam_from_world=RigidTransform.identity()) for c in cams]
    cam_from_ref, poses = initial_from_board(start, board.object_points, obs)
    for est, true in zip(cam_from_ref, cams, strict=True):
        rel = true.cam_from_world @ ref.inverse()
        assert rotation_angle_deg(est, rel) < 0.5
        assert np.linalg.norm(est.translation - rel.translation) < 10.0
    assert poses.shape == (60, 4, 4)
    wand = read_wand(builtin_wand_path("linear3"))
    wobs = project_wand(cams, wand.points, 80, rng)
    cam_from_ref, poses = initial_from_wand(start, wand.points, wobs)
    for est, true in zip(cam_from_ref, cams, strict=True):
        rel = true.cam_from_world @ ref.inverse()
        assert rotation_angle_deg(est, rel) < 0.5
        assert np.linalg.norm(est.translation - rel.translation) < 15.0  # scale from the wand


def test_solve_pnp_needs_six_points():
    cam = ring_cameras()[0]
    board = Board.parse("chessboard:4x3:30")
    T = RigidTransform.from_rvec(np.array([0.1, -0.2, 0.05]), np.array([-40.0, -30.0, 800.0]))
    K_cam = replace(cam, cam_from_world=RigidTransform.identity())
    px = K_cam.project(T.apply(board.object_points))
    got = solve_pnp(K_cam, board.object_points, px)
    assert rotation_angle_deg(got, T) < 1e-6
    px[5:] = np.nan
    assert solve_pnp(K_cam, board.object_points, px) is None
