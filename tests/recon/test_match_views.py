"""Per-view handling in the matcher: a blob two markers share, a view whose centre is off,
an oversized blob, and the stricter test of two-view points.

Each case is built so that the matcher without that handling gets it wrong: it loses a
marker, averages a wrong view into a point, or keeps a two-view point that is off.
"""

from __future__ import annotations

import numpy as np

from calib.triangulate import ViewGeometry
from recon.match import MatchOptions, match_points
from synth_render.fixtures.observations import project_all
from synth_render.fixtures.rigs import four_camera_rig

DIAMETER_MM = 6.0


def _views(rig, X, hide=()):
    """Per camera: pixel centres (n, 2), radii px (n,), and which marker each blob is."""
    px = project_all(rig, X)
    out = []
    for c, cam in enumerate(rig.cameras):
        keep = [n for n in range(len(X)) if (c, n) not in hide]
        depth = cam.cam_from_world.apply(X[keep])[:, 2]
        out.append([px[c, keep].copy(), 0.5 * DIAMETER_MM * cam.K[0, 0] / depth, keep])
    return out


def _match(rig, views, options=None):
    geo = ViewGeometry.from_cameras(rig)
    xy = [cam.undistort(v[0]) for cam, v in zip(rig.cameras, views, strict=True)]
    return match_points(geo, xy, radius_px=[v[1] for v in views], options=options)


def _nearest(fp, X):
    """Per true marker: the distance to the nearest point and that point's index."""
    d = np.linalg.norm(fp.points[:, None] - X[None], axis=-1)
    return d.min(axis=0), d.argmin(axis=0)


def test_a_blob_two_markers_share_is_left_out_of_both_points():
    """Markers 0 and 1 project onto one blob in camera 3 (a blob no detector can split): the
    earlier matcher gave that blob to one point and lost the other marker. Both are now
    triangulated from their three clean views, exactly."""
    rig = four_camera_rig()
    cam3 = rig.cameras[3]
    a = np.array([0.0, 0.0, 0.0])
    ray = a - cam3.center_world
    b = a + 25.0 * ray / np.linalg.norm(ray)  # behind marker 0 as camera 3 sees it
    X = np.stack([a, b, [40.0, -30.0, 10.0], [-35.0, 20.0, -15.0]])
    views = _views(rig, X)
    px, radius, who = views[3]
    both = [who.index(0), who.index(1)]
    px[both[0]] = px[both].mean(axis=0)  # one blob where both project
    views[3] = [np.delete(px, both[1], axis=0), np.delete(radius, both[1]), who]
    fp = _match(rig, views)
    err, idx = _nearest(fp, X)
    assert err.max() < 1e-6
    for m in (0, 1):
        assert fp.blob_index[idx[m], 3] == -1 and fp.n_views[idx[m]] == 3


def test_a_view_whose_centre_is_off_is_left_out():
    """A 0.6 px error in one of four views (a partly covered marker's centre) moved the point
    by tenths of a mm; the view is now left out and the point exact."""
    rig = four_camera_rig()
    X = np.array([[5.0, -3.0, 10.0], [40.0, 20.0, -10.0]])
    views = _views(rig, X)
    views[2][0][views[2][2].index(0)] += [0.6, 0.0]
    fp = _match(rig, views)
    err, idx = _nearest(fp, X)
    assert err.max() < 1e-6
    assert fp.blob_index[idx[0], 2] == -1 and fp.n_views[idx[0]] == 3 and fp.n_views[idx[1]] == 4


def test_noisy_views_are_all_kept():
    """Views are outliers against the typical error of their frame set, so that noisy footage
    (0.3 px here) keeps every view of every point."""
    rng = np.random.default_rng(3)
    rig = four_camera_rig()
    X = rng.uniform(-60, 60, (7, 3))
    views = _views(rig, X)
    for v in views:
        v[0] += rng.normal(0, 0.3, v[0].shape)
    fp = _match(rig, views)
    assert len(fp) == 7 and (fp.n_views == 4).all()


def test_an_oversized_blob_is_left_out():
    """A blob 1.6 times the size the other views give (two markers in it) is left out where
    three views remain; its centre is off too much to be kept."""
    rig = four_camera_rig()
    X = np.array([[5.0, -3.0, 10.0], [40.0, 20.0, -10.0]])
    views = _views(rig, X)
    i = views[1][2].index(0)
    views[1][1][i] *= 1.6
    views[1][0][i] += [0.15, 0.0]  # within the outlier tolerance
    fp = _match(rig, views, MatchOptions(view_outlier_px=0.5))
    err, idx = _nearest(fp, X)
    assert err.max() < 1e-6 and fp.blob_index[idx[0], 1] == -1


def test_two_views_that_disagree_on_size_give_no_point():
    """A marker only two cameras see, one of them through a blob 0.8 times the size of the
    other (partly covered, its centre off along the epipolar line where the residual cannot
    see it): no point, rather than a point millimetres off."""
    rig = four_camera_rig()
    X = np.array([[5.0, -3.0, 10.0], [40.0, 20.0, -10.0], [-30.0, 25.0, 5.0]])
    hide = {(2, 0), (3, 0)}
    views = _views(rig, X, hide)
    i = views[1][2].index(0)
    views[1][1][i] *= 0.8
    fp = _match(rig, views)
    err, _ = _nearest(fp, X)
    assert err[0] > 5.0 and err[1:].max() < 1e-6
    # The same marker with blobs of one size is kept.
    fp = _match(rig, _views(rig, X, hide))
    err, idx = _nearest(fp, X)
    assert err.max() < 1e-6 and fp.n_views[idx[0]] == 2


def test_two_views_far_off_the_epipolar_line_give_no_point():
    """Two views whose rays pass 0.5 px apart (residual ≫ the frame's typical 0) give no
    point; the looser overall limit (2 px) let it through."""
    rig = four_camera_rig()
    X = np.array([[5.0, -3.0, 10.0], [40.0, 20.0, -10.0], [-30.0, 25.0, 5.0]])
    hide = {(2, 0), (3, 0)}
    views = _views(rig, X, hide)
    views[1][0][views[1][2].index(0)] += [0.0, 1.0]
    fp = _match(rig, views)
    err, _ = _nearest(fp, X)
    assert err[0] > 5.0 and err[1:].max() < 1e-6  # no point for marker 0, not one 0.4 mm off
