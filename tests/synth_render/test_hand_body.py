import numpy as np
import pytest

from synth_render.hand import HandBody, HandModel, scaled_hand


def _seg_dist(p, a, b):
    ab = b - a
    s = np.clip(np.sum((p - a) * ab, axis=-1) / np.sum(ab * ab, axis=-1), 0, 1)
    return np.linalg.norm(p - (a + s[..., None] * ab), axis=-1)


def test_four_finger_markers_and_centres():
    body = HandBody(digits=(2, 3, 4, 5))
    names = body.marker_names
    assert names[:7] == ("TIP2", "DIP2", "PIP2", "MCP2", "MCP3", "RWRA", "RWRB")
    assert "MCP3" in names and names.count("MCP3") == 1 and "TIP5" in names and "MCP4" in names
    angles = np.tile([30.0, 40.0, 20.0], (5, 1))
    m = body.markers_wrist(angles)
    assert len(m) == len(names) == 7 + 3 + 4 + 4
    # the index finger is exactly HandModel's
    ref = HandModel().markers_wrist(angles)
    np.testing.assert_array_equal(m["TIP2"], ref["TIP2"])
    poses = body.digit_poses(angles)
    c5, m5 = poses[5]
    # digit 5's markers sit |d_i| (scaled by 0.8) from its centres
    np.testing.assert_allclose(
        np.linalg.norm(m5[:, 1:] - c5[:, 1:], axis=2)[0],
        0.8 * np.array(body.model.finger.d_mm),
        rtol=1e-12,
    )
    assert body.marker_radius_mm("RWRA") == 5.0 and body.marker_radius_mm("TIP4") == 3.0


def test_skin_lies_under_the_markers():
    body = HandBody(digits=(2, 3, 4, 5))
    angles = np.column_stack([np.linspace(0, 70, 8), np.linspace(0, 100, 8), np.linspace(0, 85, 8)])
    caps = body.skin_capsules(angles)
    assert len(caps) == 12
    mk = body.markers_wrist(angles)
    marker_pts = np.stack([mk[n] for n in body.marker_names], axis=1)  # (T, M, 3)
    for start, end, radius in caps:
        d = _seg_dist(marker_pts, start[:, None], end[:, None])
        # no marker centre is buried in skin (it may touch: a marker sits on the skin)
        assert d.min() >= radius - 1e-6
    centre, half = body.palm_box()
    assert centre[0] + half[0] <= -body.wrist_marker_diameter_mm / 2 + 1e-9  # palm under markers


def test_scaled_hand_scales_every_length():
    m = HandModel()
    s = scaled_hand(m, 1.2)
    a = np.tile([20.0, 30.0, 40.0], (1, 1))
    pm, ps = m.markers_wrist(a), s.markers_wrist(a)
    for k in pm:
        np.testing.assert_allclose(ps[k], 1.2 * pm[k], atol=1e-12)
    with pytest.raises(ValueError, match="scale"):
        scaled_hand(m, 0.0)


def test_bad_digits_and_sizes():
    with pytest.raises(ValueError, match="digits"):
        HandBody(digits=(2, 3))
    with pytest.raises(ValueError, match="finger_marker_diameter_mm"):
        HandBody(finger_marker_diameter_mm=0)
