"""Blob centres of markers beside and behind skin: a dim surface next to a marker, and a
dim surface covering part of it.

Images are drawn at 8× resolution and averaged down (exact anti-aliasing), so the true
centre of each disc is known. The old measurement (one background level per blob, weights
over the rim) put the first case's centre 0.1-0.3 px toward the skin and the second's
0.8 px away from it.
"""

from __future__ import annotations

import numpy as np
import pytest

from recon.detect import DetectOptions, detect_blobs

S = 8  # supersampling


def _render(size, centre, radius, skin_level, skin, in_front, value=230.0, noise=0.0, rng=None):
    """A disc of ``value`` on black, with a region ``skin(x, y) -> bool`` of grey
    ``skin_level`` behind it (``in_front=False``) or covering it (``True``)."""
    w, h = size
    ys, xs = np.mgrid[0 : h * S, 0 : w * S]
    x = (xs + 0.5) / S - 0.5
    y = (ys + 0.5) / S - 0.5
    disc = (x - centre[0]) ** 2 + (y - centre[1]) ** 2 <= radius**2
    region = skin(x, y)
    fine = np.where(region, skin_level, 0.0)
    fine = np.where(disc & ~(region & in_front), value, fine)
    img = fine.reshape(h, S, w, S).mean(axis=(1, 3))
    if noise:
        img = img + rng.normal(0, noise, img.shape)
    return np.clip(np.round(img), 0, 255).astype(np.uint8)


def _error(img, centre, fit="auto"):
    b = detect_blobs(img, DetectOptions(fit=fit))
    assert len(b) == 1, f"expected one blob, found {len(b)}"
    return float(np.hypot(*(b.centroids[0] - centre))), b


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_a_marker_in_front_of_skin_keeps_its_centre(side):
    """Skin behind the right (or left) third of the marker and beyond it: each rim pixel is
    measured against the background on its own side."""
    centre = np.array([31.3, 28.6])
    radius = 5.5
    skin = lambda x, y: side * (x - centre[0]) > 0.3 * radius  # noqa: E731
    img = _render((64, 56), centre, radius, 45.0, skin, in_front=False)
    err, b = _error(img, centre)
    assert err < 0.02
    assert b.radius_px[0] == pytest.approx(radius, rel=0.03)
    err_weighted, _ = _error(img, centre, "weighted")
    assert err_weighted > 3 * err  # one background level for the whole blob


def test_a_marker_partly_behind_skin_is_centred_on_its_rim():
    """Skin in front of the lower fifth of the marker: the circle through the visible rim
    finds the centre, and the radius of the whole marker, where the weighted centroid of the
    visible part is half a pixel off."""
    centre = np.array([30.4, 27.7])
    radius = 6.0
    skin = lambda x, y: y > centre[1] + 0.55 * radius  # noqa: E731
    img = _render((64, 56), centre, radius, 45.0, skin, in_front=True)
    err, b = _error(img, centre)
    assert err < 0.12
    assert b.radius_px[0] == pytest.approx(radius, rel=0.03)
    err_weighted, _ = _error(img, centre, "weighted")
    assert err_weighted > 0.3


def test_whole_markers_keep_the_weighted_centroid(rng):
    """On black, with noise, auto measures whole markers as the weighted centroid does."""
    for k in range(5):
        centre = np.array([30.0, 26.0]) + rng.uniform(-0.5, 0.5, 2)
        img = _render((64, 56), centre, 4.0 + k, 0.0, lambda x, y: x < -99, False, 230.0, 1.5, rng)
        auto = detect_blobs(img)
        weighted = detect_blobs(img, DetectOptions(fit="weighted"))
        np.testing.assert_allclose(auto.centroids, weighted.centroids, atol=0.01)
        assert np.hypot(*(auto.centroids[0] - centre)) < 0.03


def _blurred(img_fine_args, rng):
    """``_render``'s image, blurred as a lens does (σ 0.6 px) before its noise (1.5)."""
    import cv2

    img = _render(*img_fine_args).astype(np.float32)
    img = cv2.GaussianBlur(img, (0, 0), 0.6) + rng.normal(0, 1.5, img.shape)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


@pytest.mark.parametrize("gap", [0.5, 1.5])
def test_a_marker_with_skin_just_beyond_its_rim_is_centred_on_its_edge(gap):
    """Skin (an eighth of the marker's level) starting ``gap`` px beyond the rim, as where a
    marker sits beside a finger: the rim pixels toward the skin are measured against the
    skin's level, which the marker's blurred edge does not reach, and the coverage centre moved
    0.06-0.07 px away from the skin on average. The edge, where the grey level rises fastest,
    gives it within 0.03 px (0.025 px with 0.5 px of black between, 0.015 px with 1.5 px)."""
    rng = np.random.default_rng(3)
    along = []
    for k in range(16):
        centre = np.array([31.0, 28.0]) + rng.uniform(-0.5, 0.5, 2)
        radius = 5.0 + 0.1 * k
        theta = k * np.pi / 8
        n = np.array([np.cos(theta), np.sin(theta)])
        edge = radius + gap
        skin = lambda x, y, c=centre, n=n, e=edge: (x - c[0]) * n[0] + (y - c[1]) * n[1] > e  # noqa: E731
        img = _blurred(((64, 56), centre, radius, 31.0, skin, False, 255.0), rng)
        b = detect_blobs(img)
        assert len(b) == 1 and not b.covered[0]
        along.append((b.centroids[0] - centre) @ n)
    along = np.array(along)
    assert abs(along.mean()) < 0.03
    assert np.abs(along).max() < 0.05
