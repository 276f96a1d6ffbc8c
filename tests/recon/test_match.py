"""Multi-view correspondence: exact recovery, occlusion, ghost rejection with crossing rays."""

from __future__ import annotations

import numpy as np
import pytest

from calib.triangulate import ViewGeometry
from recon.match import MatchOptions, epipolar_distance_px, match_frames, match_points
from synth_render.fixtures.observations import project_all
from synth_render.fixtures.rigs import four_camera_rig


def _blobs(rig, X, rng, hide=()):
    """Per-camera normalised blob lists (shuffled) and the permutation used."""
    px = project_all(rig, X)
    out, perms = [], []
    for c, cam in enumerate(rig.cameras):
        vis = np.array([(c, n) not in hide for n in range(len(X))])
        idx = np.nonzero(vis)[0]
        perm = rng.permutation(idx)
        out.append(cam.undistort(px[c, perm]))
        perms.append(perm)
    return out, perms


def _assign(found, X):
    d = np.linalg.norm(found[:, None] - X[None], axis=-1)
    return d.min(axis=1), d.argmin(axis=1)


def test_epipolar_distance_zero_for_true_matches(rng):
    rig = four_camera_rig()
    geo = ViewGeometry.from_cameras(rig)
    X = rng.uniform(-50, 50, (5, 3))
    xy = [cam.undistort(p) for cam, p in zip(rig.cameras, project_all(rig, X), strict=True)]
    d = epipolar_distance_px(geo, 0, 2, xy[0], xy[2])
    assert d.shape == (5, 5)
    assert np.abs(np.diag(d)).max() < 1e-6
    assert np.min(d + np.eye(5) * 1e9) > 0.1


def test_hand_sized_cloud_with_occlusion(rng):
    rig = four_camera_rig()
    geo = ViewGeometry.from_cameras(rig)
    X = rng.uniform(-60, 60, (7, 3))
    hide = {(0, 1), (1, 1), (2, 3)}  # marker 1 in two views only, marker 3 in three
    xy, _ = _blobs(rig, X, rng, hide)
    fp = match_points(geo, xy)
    assert len(fp) == 7 and fp.points.shape == (7, 3) and fp.blob_index.shape == (7, 4)
    err, which = _assign(fp.points, X)
    assert err.max() < 1e-6 and sorted(which) == list(range(7))
    views = dict(zip(which, fp.n_views, strict=True))
    assert views[1] == 2 and views[3] == 3 and views[0] == 4
    assert fp.residual_px.max() < 1e-6
    assert fp.residual_mm.shape == (7,) and fp.residual_mm.max() < 1e-6


def test_ghost_from_deliberately_crossing_rays_is_rejected(rng):
    rig = four_camera_rig()
    geo = ViewGeometry.from_cameras(rig)
    c0, c1 = rig.cameras[0].center_world, rig.cameras[1].center_world
    G = np.array([5.0, -3.0, 10.0])
    A = G + 40.0 * (G - c0) / np.linalg.norm(G - c0)  # on cam0's ray through G
    B = G + 40.0 * (G - c1) / np.linalg.norm(G - c1)  # on cam1's ray through G
    X = np.stack([A, B])
    xy, _ = _blobs(rig, X, rng)
    # The crossing really exists: cam0's A and cam1's B meet at G.
    a0 = np.argmin(
        np.linalg.norm(xy[0] - rig.cameras[0].undistort(rig.cameras[0].project(A[None])), axis=1)
    )
    b1 = np.argmin(
        np.linalg.norm(xy[1] - rig.cameras[1].undistort(rig.cameras[1].project(B[None])), axis=1)
    )
    assert epipolar_distance_px(geo, 0, 1, xy[0], xy[1])[a0, b1] < 1e-6
    for hide in [set(), {(2, 1), (3, 0)}]:  # all views; then A in 0,1,2 and B in 0,1,3
        xy, _ = _blobs(rig, X, rng, hide)
        fp = match_points(geo, xy)
        assert len(fp) == 2
        err, which = _assign(fp.points, X)
        assert err.max() < 1e-6 and set(which) == {0, 1}
        assert np.linalg.norm(fp.points - G, axis=1).min() > 30


def test_noise_and_diameter(rng):
    rig = four_camera_rig()
    geo = ViewGeometry.from_cameras(rig)
    X = rng.uniform(-60, 60, (7, 3))
    px = project_all(rig, X) + rng.normal(0, 0.2, (4, 7, 2))
    xy = [cam.undistort(p) for cam, p in zip(rig.cameras, px, strict=True)]
    radius = []
    for cam in rig.cameras:
        depth = cam.cam_from_world.apply(X)[:, 2]
        radius.append(5.0 * cam.K[0, 0] / depth)  # 10 mm markers
    fp = match_points(geo, xy, radius_px=radius)
    assert len(fp) == 7
    err, _ = _assign(fp.points, X)
    assert err.max() < 0.5
    np.testing.assert_allclose(fp.diameter_mm, 10.0, rtol=0.01)
    assert np.all(fp.residual_px < 0.6)


def test_empty_views_and_options():
    rig = four_camera_rig()
    geo = ViewGeometry.from_cameras(rig)
    fp = match_points(geo, [np.zeros((0, 2))] * 4)
    assert len(fp) == 0 and fp.blob_index.shape == (0, 4)
    with pytest.raises(ValueError, match="expected 4 cameras"):
        match_points(geo, [np.zeros((0, 2))] * 3)
    with pytest.raises(ValueError, match="min_views"):
        MatchOptions(min_views=1)


def _same(a, b):
    np.testing.assert_array_equal(a.blob_index, b.blob_index)
    np.testing.assert_allclose(a.points, b.points, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.residual_px, b.residual_px, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.residual_mm, b.residual_mm, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.diameter_mm, b.diameter_mm, rtol=0, atol=1e-9)


def test_match_frames_equals_match_points_per_frame(rng):
    """The batched matcher gives every frame set exactly what the one-frame matcher gives:
    occlusions, a ghost from crossing rays, a merged blob, covered blobs, a blob two markers
    share, an oversized blob, an empty camera and an empty frame."""
    rig = four_camera_rig()
    geo = ViewGeometry.from_cameras(rig)
    c0, c1 = rig.cameras[0].center_world, rig.cameras[1].center_world
    G = np.array([5.0, -3.0, 10.0])
    ghost = np.stack(
        [
            G + 40.0 * (G - c0) / np.linalg.norm(G - c0),
            G + 40.0 * (G - c1) / np.linalg.norm(G - c1),
        ]
    )
    frames, radii, merged, covered = [], [], [], []
    for k in range(7):
        X = ghost if k == 2 else rng.uniform(-60, 60, (int(rng.integers(3, 9)), 3))
        hide = {(int(rng.integers(4)), int(rng.integers(len(X)))) for _ in range(3)}
        xy, _ = _blobs(rig, X, rng, hide)
        if k == 4:
            xy[3] = np.zeros((0, 2))  # a camera without blobs
        if k == 5:
            xy = [np.zeros((0, 2))] * 4  # an empty frame set
        xy = [v + rng.normal(0, 1e-4, v.shape) for v in xy]  # ~0.2 px noise
        frames.append(xy)
        # random sizes, except for the ghost's real markers: two views must agree on size
        radii.append([np.full(len(v), 4.0) if k == 2 else rng.uniform(2, 6, len(v)) for v in xy])
        merged.append([np.arange(len(v)) == 0 if k == 3 else np.zeros(len(v), bool) for v in xy])
        covered.append([(rng.random(len(v)) < 0.2) & (k != 2) for v in xy])
        if k == 6:  # a blob two markers share: camera 0's first blob also at the second's place
            xy[0] = np.vstack([xy[0], xy[0][:1] + 1e-5])
            radii[-1][0] = np.append(radii[-1][0], 9.0)  # and an oversized blob
            merged[-1][0] = np.append(merged[-1][0], False)
            covered[-1][0] = np.append(covered[-1][0], False)
    batch = match_frames(geo, frames, radius_px=radii, merged=merged, covered=covered)
    assert len(batch) == len(frames)
    for k, xy in enumerate(frames):
        one = match_points(geo, xy, radius_px=radii[k], merged=merged[k], covered=covered[k])
        _same(batch[k], one)
    assert len(batch[5]) == 0 and batch[5].blob_index.shape == (0, 4)
    assert len(batch[2]) == 2 and np.linalg.norm(batch[2].points - G, axis=1).min() > 30
    plain = match_frames(geo, frames)  # without radii or merged flags
    for k, xy in enumerate(frames):
        _same(plain[k], match_points(geo, xy))
        assert np.isnan(plain[k].diameter_mm).all()
    assert match_frames(geo, []) == []


def test_match_frames_bad_input():
    geo = ViewGeometry.from_cameras(four_camera_rig())
    with pytest.raises(ValueError, match=r"xy\[1\]: expected 4 cameras"):
        match_frames(geo, [[np.zeros((0, 2))] * 4, [np.zeros((0, 2))] * 3])
    with pytest.raises(ValueError, match="merged: expected 1 frames"):
        match_frames(geo, [[np.zeros((0, 2))] * 4], merged=[])
    with pytest.raises(ValueError, match=r"radius_px \(camera 0\): expected 2 values"):
        match_frames(geo, [[np.zeros((2, 2))] * 4], radius_px=[[np.zeros(1)] * 4])


def test_residual_mm_is_the_ray_distance_over_the_views_used(rng):
    """Each point's mm residual is the RMS distance from the rays of exactly the blobs it was
    made from (a merged blob's view left out), and a px residual of ~0.2 px at ~1 m is a
    fraction of a millimetre."""
    from calib.triangulate import ray_distances_mm

    rig = four_camera_rig()
    geo = ViewGeometry.from_cameras(rig)
    X = rng.uniform(-60, 60, (7, 3))
    px = project_all(rig, X) + rng.normal(0, 0.2, (4, 7, 2))
    xy = [cam.undistort(p) for cam, p in zip(rig.cameras, px, strict=True)]
    merged = [np.arange(7) == 0 if c == 1 else np.zeros(7, bool) for c in range(4)]
    fp = match_points(geo, xy, merged=merged)
    assert len(fp) == 7
    obs = np.full((4, 7, 2), np.nan)
    for c in range(4):
        used = fp.blob_index[:, c] >= 0
        obs[c, used] = xy[c][fp.blob_index[used, c]]
    assert (fp.blob_index[:, 1] == 0).sum() == 0  # the merged blob's view was left out
    d = ray_distances_mm(geo.cam_from_world, obs, fp.points)
    np.testing.assert_allclose(fp.residual_mm, np.sqrt(np.nanmean(d**2, axis=0)), rtol=1e-12)
    assert 0.01 < fp.residual_mm.min() and fp.residual_mm.max() < 0.5
