"""Rendered marker centroids against the projection of the true centres, and skin gaps."""

import numpy as np
import pytest

from synth_render.render import Body, RenderOptions, RigRenderer, sphere_mesh
from synth_render.rig_generator import RigSpec, make_rig
from synth_render.sensor import SensorOptions, expose

pytestmark = pytest.mark.render


def moments_centroids(image, approx, radius_px):
    """Intensity-weighted centroid of the pixels within ``radius_px`` of each approximate
    position ``(N, 2)``; NaN where the window is dark or cut by the image border."""
    img = image.astype(np.float64)
    h, w = img.shape
    out = np.full((len(approx), 2), np.nan)
    ys, xs = np.mgrid[0:h, 0:w]
    for k, (x0, y0) in enumerate(approx):
        win = (xs - x0) ** 2 + (ys - y0) ** 2 <= radius_px**2
        if x0 < radius_px or y0 < radius_px or x0 > w - 1 - radius_px or y0 > h - 1 - radius_px:
            continue
        wts = img[win]
        if wts.sum() <= 0:
            continue
        out[k] = [(wts * xs[win]).sum() / wts.sum(), (wts * ys[win]).sum() / wts.sum()]
    return out


def sphere_image_centre_offset_px(camera, centres_world, radius_mm):
    """Perspective bias of a sphere's image: distance (px) between the centre of its
    silhouette ellipse and the projection of its centre, for an undistorted camera.

    The silhouette is the cone of half-angle asin(r/D) around the ray to the centre; along
    the radial direction its edges are at tan(θ ± α), so its centre is at
    (tan(θ+α) + tan(θ−α))/2 instead of tan θ (in units of f).
    """
    pc = camera.cam_from_world.apply(centres_world)
    D = np.linalg.norm(pc, axis=1)
    theta = np.arccos(pc[:, 2] / D)
    alpha = np.arcsin(radius_mm / D)
    centre = 0.5 * (np.tan(theta + alpha) + np.tan(theta - alpha))
    return camera.K[0, 0] * (centre - np.tan(theta))


def _scatter_scene(rig, rng, n_frames, n_markers, radius, spread_mm):
    """Markers at random positions, at least 25 mm apart within a frame."""
    pos = np.empty((n_frames, n_markers, 3))
    for t in range(n_frames):
        pts = []
        while len(pts) < n_markers:
            p = rng.uniform(-spread_mm, spread_mm, 3)
            if all(np.linalg.norm(p - q) > 25 for q in pts):
                pts.append(p)
        pos[t] = pts
    v, f = sphere_mesh(radius, 3)
    bodies = []
    for m in range(n_markers):
        P = np.tile(np.eye(4), (n_frames, 1, 1))
        P[:, :3, 3] = pos[:, m]
        bodies.append(Body(name=f"m{m}", vertices=v, faces=f, level=1.0, poses=P))
    return pos, bodies


def _centroid_errors(rig, pos, bodies, options, radius):
    errors, bias = [], []
    with RigRenderer(rig, bodies, options) as renderer:
        for t in range(pos.shape[0]):
            images = renderer.render_frame(t)
            for cam, img in zip(rig.cameras, images, strict=True):
                frame = expose(img, SensorOptions(), np.random.default_rng(0))
                proj = cam.project(pos[t])
                r_px = cam.K[0, 0] * radius / cam.cam_from_world.apply(pos[t])[:, 2]
                found = moments_centroids(frame, proj, r_px.max() + 3)
                # a disc touching another's window (or hidden behind it) is not a clean test
                gap = np.linalg.norm(proj[:, None] - proj[None], axis=2) + np.eye(len(proj)) * 1e9
                ok = np.isfinite(found[:, 0]) & (gap.min(axis=1) > 2 * r_px.max() + 4)
                errors.append(found[ok] - proj[ok])
                bias.append(sphere_image_centre_offset_px(cam, pos[t][ok], radius))
    return np.concatenate(errors), np.concatenate(bias)


def test_marker_centroids_match_projection_without_distortion(gl_context, rng):
    # 6 mm markers 1 m away, f = 1600 px: 9.6 px discs; perspective bias below 0.003 px.
    rig = make_rig(RigSpec(width_px=320, height_px=256, focal_px=1600.0, distortion=(0,) * 5))
    pos, bodies = _scatter_scene(rig, rng, n_frames=4, n_markers=5, radius=3.0, spread_mm=40)
    err, bias = _centroid_errors(rig, pos, bodies, RenderOptions(supersample=2), 3.0)
    assert len(err) >= 60  # most markers in view of all four cameras
    assert np.abs(bias).max() < 0.003
    assert np.abs(err).max() < 0.05
    assert np.sqrt(np.mean(err**2)) < 0.02


def test_marker_centroids_match_projection_with_distortion(gl_context, rng):
    # Strong barrel distortion (4 px at the corners), 9.6 px discs at 500 mm.
    dist = (-0.3, 0.1, 0.001, -0.001, 0.0)
    rig = make_rig(
        RigSpec(width_px=320, height_px=256, focal_px=800.0, distance_mm=500.0, distortion=dist)
    )
    cam = rig.cameras[0]
    corner = np.array([[0.0, 0.0]])
    shift = np.linalg.norm(cam.K[:2, :2] @ cam.undistort(corner)[0] + cam.K[:2, 2] - corner)
    assert shift > 4.0  # the remap really moves pixels
    pos, bodies = _scatter_scene(rig, rng, n_frames=4, n_markers=5, radius=3.0, spread_mm=60)
    err, bias = _centroid_errors(rig, pos, bodies, RenderOptions(supersample=2), 3.0)
    assert len(err) >= 50
    assert np.abs(bias).max() < 0.01
    assert np.abs(err).max() < 0.1
    assert np.sqrt(np.mean(err**2)) < 0.04


def test_without_supersampling_msaa_alone_is_coarser(gl_context, rng):
    rig = make_rig(RigSpec(width_px=320, height_px=256, focal_px=1600.0, distortion=(0,) * 5))
    pos, bodies = _scatter_scene(rig, rng, n_frames=3, n_markers=5, radius=3.0, spread_mm=40)
    err1, _ = _centroid_errors(rig, pos, bodies, RenderOptions(supersample=1), 3.0)
    err2, _ = _centroid_errors(rig, pos, bodies, RenderOptions(supersample=2), 3.0)
    assert np.sqrt(np.mean(err1**2)) > np.sqrt(np.mean(err2**2))
    assert np.abs(err1).max() < 0.15


def test_lit_shading_renders_bright_markers(gl_context, rng):
    rig = make_rig(RigSpec(width_px=320, height_px=256, focal_px=1600.0, distortion=(0,) * 5))
    pos, bodies = _scatter_scene(rig, rng, n_frames=1, n_markers=3, radius=3.0, spread_mm=30)
    with RigRenderer(rig, bodies, RenderOptions(shading="lit")) as r:
        images = r.render_frame(0)
    for cam, img in zip(rig.cameras, images, strict=True):
        p = np.rint(cam.project(pos[0])).astype(int)
        assert np.all(img[p[:, 1], p[:, 0]] > 0.3)
        assert img[0, 0] == 0.0


@pytest.mark.parametrize("distortion", [(0.0,) * 5, (-0.2, 0.05, 0.001, 0.0, 0.0)])
def test_cropped_render_equals_full_render(gl_context, distortion):
    """Rendering only the window that holds the bodies gives the same image as a full render."""
    import dataclasses

    from synth_render.scene import scene_from_dict
    from synth_render.trial import simulate_trial, trial_bodies

    scene = scene_from_dict(
        {"motion": {"cycles": 1, "cycle_s": 1.0, "rate_hz": 4.0}, "hand": {"skin": True}}
    )
    rig = make_rig(RigSpec(width_px=320, height_px=256, focal_px=500.0, distortion=distortion))
    s = np.random.default_rng(0).spawn(2)
    body = scene.hand.body()
    tr = simulate_trial(body, scene.motion, scene.rigid, s[0], s[1])
    bodies = trial_bodies(body, tr, skin=True, subdivisions=3, marker_level=1.0, skin_level=0.12)
    full_opts = RenderOptions(crop=False)
    with RigRenderer(rig, bodies, full_opts) as full:
        reference = [full.render_frame(t) for t in range(tr.n_frames)]
    with RigRenderer(rig, bodies, dataclasses.replace(full_opts, crop=True)) as crop:
        rois = []
        for t in range(tr.n_frames):
            b = crop.render_frame(t)
            for c in range(len(rig)):
                rois.append(crop._roi(c, crop._world_corners(t)))
                diff = np.abs(reference[t][c] - b[c])
                # at most one of a pixel's 16 samples (2×2 supersampling, 4× MSAA) of the
                # skin (level 0.12) lands on the other side of an edge: 0.0075, 1.9/255
                assert diff.max() <= 2.5 / 255
                assert diff.mean() < 1e-4
    # the windows really are smaller than the image
    area = np.mean([w * h for _, _, w, h in rois]) / (crop.views[0].size[0] * 2) ** 2
    assert area < 0.6


def test_two_live_renderers_and_closing_one(gl_context, rng):
    """Closing one renderer leaves another one working (pyrender's own delete would end the
    process-wide EGL display)."""
    rig = make_rig(RigSpec(width_px=160, height_px=128, focal_px=800.0, distortion=(0,) * 5))
    _, bodies = _scatter_scene(rig, rng, n_frames=2, n_markers=2, radius=3.0, spread_mm=30)
    a = RigRenderer(rig, bodies, RenderOptions())
    b = RigRenderer(rig, bodies, RenderOptions())
    first = a.render_frame(0)
    np.testing.assert_array_equal(b.render_frame(0)[1], first[1])
    b.close()
    np.testing.assert_array_equal(a.render_frame(0)[2], first[2])
    a.close()
    a.close()  # closing twice is harmless
