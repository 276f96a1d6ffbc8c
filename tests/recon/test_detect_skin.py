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
