"""synth_render.fixtures: synthetic truth without rendering, checked against its own promises."""

import itertools

import numpy as np
import pytest

from calib.board import Board
from calib.wand import builtin_wand_path, read_wand
from recon.frames import open_capture
from recon.markerset import default_markerset
from synth_render.fixtures.hands import hand_motion, posed_hand
from synth_render.fixtures.images import disc_frames, disc_image, write_capture
from synth_render.fixtures.observations import (
    project_all,
    project_board,
    project_floor_board,
    project_wand,
)
from synth_render.fixtures.rigs import camera_looking_at, four_camera_rig, ring_cameras
from synth_render.fixtures.rotations import random_rotation
from synth_render.fixtures.trials import MARKERS, flexion_angles, synthetic_trial


def test_rigs_look_at_the_origin():
    cams = ring_cameras(5)
    assert [c.name for c in cams] == [f"cam{i}" for i in range(5)]
    assert len({c.K[0, 0] for c in cams}) == 5  # every camera has its own intrinsics
    for cam in [*cams, *four_camera_rig().cameras]:
        np.testing.assert_allclose(cam.project(np.zeros((1, 3)))[0], cam.K[:2, 2], atol=1e-9)
    np.testing.assert_allclose(cams[0].center_world[2], 700.0)
    # a view from straight above takes world y as up instead of failing
    top = camera_looking_at("top", (0.0, 0.0, 1000.0), (0.0, 0.0, 0.0))
    np.testing.assert_allclose(top.project(np.zeros((1, 3)))[0], top.K[:2, 2], atol=1e-9)


def test_board_and_wand_observations_are_noisy_projections(rng):
    cams = ring_cameras()
    board = Board.parse("charuco:9x7:60:45")
    obs, poses = project_board(cams, board.object_points, 20, rng, noise_px=0.0)
    assert obs.shape == (4, 20, board.n_corners, 2) and len(poses) == 20
    seen = np.isfinite(obs[..., 0])
    assert np.array_equal(seen, np.isfinite(obs[..., 1])) and seen.any()
    for c, cam in enumerate(cams):
        for f, pose in enumerate(poses):
            px = cam.project(pose.apply(board.object_points))
            np.testing.assert_allclose(obs[c, f][seen[c, f]], px[seen[c, f]], atol=1e-9)
    floor = project_floor_board(cams, board.object_points, (-200.0, 150.0, 0.0), rng, 0.0)
    assert floor.shape == (4, 1, board.n_corners, 2) and np.isfinite(floor).all()
    wand = read_wand(builtin_wand_path("linear3"))
    wobs = project_wand(cams, wand.points, 30, rng)
    whole = np.isfinite(wobs).all(axis=(-1, -2))
    assert wobs.shape == (4, 30, 3, 2) and np.array_equal(whole, np.isfinite(wobs).any((-1, -2)))
    rig = four_camera_rig()
    X = rng.normal(scale=100, size=(6, 3))
    assert project_all(rig, X).shape == (4, 6, 2)


def test_disc_coverage_and_capture_layout(tmp_path):
    img = disc_image((40, 30), [[19.3, 14.6]], 5.0, dtype=np.float64, value=1.0)
    assert img.shape == (30, 40)
    assert img.sum() == pytest.approx(np.pi * 25.0, rel=1e-3)
    ys, xs = np.mgrid[:30, :40]
    centroid = [(img * xs).sum() / img.sum(), (img * ys).sum() / img.sum()]
    np.testing.assert_allclose(centroid, [19.3, 14.6], atol=0.01)  # 16 × 16 supersamples
    rig = four_camera_rig()
    ms = default_markerset()
    frames = disc_frames(rig, hand_motion(ms, 3), ms.diameters_mm)
    assert set(frames) == set(rig.names) and all(len(v) == 3 for v in frames.values())
    assert frames["cam0"][0].dtype == np.uint8 and frames["cam0"][0].shape == (480, 640)
    cap = open_capture(write_capture(tmp_path / "cap", frames), rig.names)
    assert cap.n_frames == 3 and cap.names == rig.names


def test_hands_and_rotations(rng):
    ms = default_markerset()
    np.testing.assert_array_equal(posed_hand(ms), ms.positions_mm)
    flexed = posed_hand(ms, flex_deg=(30.0, 40.0, 20.0))
    for chain in ms.chain_indices.values():  # bending about the markers keeps link lengths
        for a, b in itertools.pairwise(chain):
            d0 = np.linalg.norm(ms.positions_mm[a] - ms.positions_mm[b])
            assert np.linalg.norm(flexed[a] - flexed[b]) == pytest.approx(d0)
    X = hand_motion(ms, 5)
    assert X.shape == (5, len(ms.markers), 3)
    np.testing.assert_allclose(X[0].mean(axis=0), 0.0, atol=1e-9)
    R = random_rotation(rng)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)


def test_trials():
    angles = flexion_angles(11)
    np.testing.assert_allclose(angles[[0, -1]], [[0, 0, 0], [70, 100, 80]])
    traj, model, ang, (R, t) = synthetic_trial(n_frames=11, moving=False)
    assert traj.markers == MARKERS and traj.positions.shape == (11, 7, 3)
    np.testing.assert_array_equal(ang, angles)
    np.testing.assert_array_equal(R, np.tile(np.eye(3), (11, 1, 1)))
    np.testing.assert_array_equal(t, np.zeros((11, 3)))
    np.testing.assert_allclose(
        traj.positions, np.stack([model.markers_wrist(angles)[n] for n in MARKERS], axis=1)
    )
    a, *_ = synthetic_trial(n_frames=11)
    b, *_ = synthetic_trial(n_frames=11, rng=np.random.default_rng(0))
    np.testing.assert_array_equal(a.positions, b.positions)
