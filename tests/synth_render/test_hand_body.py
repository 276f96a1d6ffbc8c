import numpy as np
import pytest

from estimate.planes import fit_flexion_plane
from synth_render.hand import (
    FOUR_FINGER_ABDUCTION_DEG,
    PHALANX_LENGTHS_MM,
    FingerPlacement,
    HandBody,
    HandModel,
    girth_ratio,
    placements,
    scaled_hand,
)
from synth_render.visibility import _segment_segment_distance

# Rows 0, 4 and 8 of ANGLES, recorded from the hand model before the four-finger hand was
# given its own planes, angles and sizes: the paper's hand must not change.
ANGLES = np.column_stack([np.linspace(-10, 70, 9), np.linspace(0, 100, 9), np.linspace(-15, 85, 9)])
RECORDED = {
    "TIP2": [
        [10.597593813387565, 150.57938413176683, 20.0],
        [-73.84232473957334, 102.18051304439687, 20.0],
        [-33.57206889446653, 47.569184762572895, 20.0],
    ],
    "DIP2": [
        [9.098983333455, 135.93319584840214, 20.0],
        [-61.69712781302275, 113.01295033725032, 20.0],
        [-51.12910153431592, 48.1605417719123, 20.0],
    ],
    "PIP2": [
        [5.812533399474212, 109.18507698585535, 20.0],
        [-29.558095886070923, 113.30433851372258, 20.0],
        [-55.84355435365846, 84.35187612673981, 20.0],
    ],
    "MCP2": [
        [-0.10462934539829938, 73.40366466914877, 20.0],
        [-0.5660416923491844, 78.67763192793726, 20.0],
        [-3.2130981708121844, 83.26246823913952, 20.0],
    ],
}


def _seg_dist(p, a, b):
    ab = b - a
    s = np.clip(np.sum((p - a) * ab, axis=-1) / np.sum(ab * ab, axis=-1), 0, 1)
    return np.linalg.norm(p - (a + s[..., None] * ab), axis=-1)


def _four_angles(n=40):
    """Every digit on its own ramp (different ranges and phases)."""
    t = np.linspace(0, 1, n)
    out = {}
    for k, d in enumerate((2, 3, 4, 5)):
        f = 0.5 * (1 - np.cos(2 * np.pi * (t - 0.05 * k)))
        out[d] = np.column_stack([(70 + 2 * k) * f, (100 + k) * f - 5, (85 + 3 * k) * f])
    return out


def test_paper_hand_markers_are_unchanged():
    for body in (HandBody(), HandBody(model=HandModel(side="left"))):
        m = body.markers_wrist(ANGLES[[0, 4, 8]])
        s = body.z_sign
        for name, want in RECORDED.items():
            want = np.array(want) * [1, 1, s]
            np.testing.assert_array_equal(m[name], want)
    caps = HandBody().skin_capsules(ANGLES)
    start, end, r = caps[1]
    np.testing.assert_array_equal(start[4], [-42.35366128870298, 100.44448909796913, 20.0])
    np.testing.assert_array_equal(end[4], [-61.39094196923624, 102.11003534187687, 20.0])
    # 8 mm asked for; the curled fingertip of the deepest posture leaves 5.81 mm
    assert r == pytest.approx(5.805800267601834, abs=1e-12)
    centre, half = HandBody().palm_box()
    np.testing.assert_array_equal(np.concatenate([centre, half]), [-17, 35.5, 0, 12, 27.5, 33.5])


def test_four_finger_markers_and_centres():
    body = HandBody(digits=(2, 3, 4, 5))
    names = body.marker_names
    assert names[:7] == ("TIP2", "DIP2", "PIP2", "MCP2", "MCP3", "RWRA", "RWRB")
    assert names.count("MCP3") == 1 and "TIP5" in names and "MCP4" in names
    angles = _four_angles()
    m = body.markers_wrist(angles)
    assert len(m) == len(names) == 7 + 3 + 4 + 4
    truth = body.digit_truth()
    for d, (c, mk) in body.digit_poses(angles).items():
        geom = truth[str(d)]
        # bones keep their lengths, markers their offsets, in every frame
        L = np.linalg.norm(c[:, :-1] - c[:, 1:], axis=2)
        np.testing.assert_allclose(L, np.tile(geom["L_mm"], (len(c), 1)), rtol=1e-12)
        off = np.linalg.norm(mk[:, 1:] - c[:, 1:], axis=2)
        np.testing.assert_allclose(off, np.tile(geom["d_mm"], (len(c), 1)), rtol=1e-12)
        for k, name in enumerate(geom["markers"]):
            np.testing.assert_array_equal(m[name], mk[:, k])
    # digit 3's MCP marker is the knuckle marker MCP3, fixed on the hand, |d_3| from the centre
    _, m3 = body.digit_poses(angles)[3]
    np.testing.assert_array_equal(m3[:, 3], np.tile([0.0, 72.0, 2.0], (len(m3), 1)))
    assert truth["3"]["markers"] == ["TIP3", "DIP3", "PIP3", "MCP3"]
    assert body.marker_radius_mm("RWRA") == 5.0 and body.marker_radius_mm("TIP4") == 3.0


def test_digit_sizes_follow_the_phalanx_proportions():
    body = HandBody(digits=(2, 3, 4, 5))
    L2 = np.array(body.model.finger.L_mm)
    for d in (3, 4, 5):
        geom = body.digit_frame(d).geometry
        prox, mid, dist = PHALANX_LENGTHS_MM[d]
        want = L2 * [dist / 15.8, mid / 22.4, prox / 39.8]
        np.testing.assert_allclose(geom.L_mm, want, rtol=1e-12)
        np.testing.assert_allclose(geom.d_mm, girth_ratio(d) * np.array(body.model.finger.d_mm))
    # the middle finger's proximal phalanx is 44.6 / 39.8 of the index finger's
    assert body.digit_frame(3).geometry.L_mm[2] == pytest.approx(37.69 * 44.6 / 39.8)
    assert girth_ratio(5) == pytest.approx((32.7 + 18.1 + 16.0) / (39.8 + 22.4 + 15.8))


@pytest.mark.parametrize("side", ["right", "left"])
def test_each_digit_flexes_in_its_abducted_plane(side):
    body = HandBody(model=HandModel(side=side), digits=(2, 3, 4, 5))
    s = body.z_sign
    truth = body.digit_truth()
    for d, (c, mk) in body.digit_poses(_four_angles()).items():
        a = FOUR_FINGER_ABDUCTION_DEG[d]
        n = np.array(truth[str(d)]["plane_normal_wrist"])
        np.testing.assert_allclose(n, [0, -s * np.sin(np.radians(a)), np.cos(np.radians(a))])
        assert truth[str(d)]["plane_rotation_x_deg"] == pytest.approx(s * a, abs=1e-12)
        assert truth[str(d)]["abduction_deg"] == a
        # centres and markers all lie in the plane through the MCP centre
        mcp = np.array(truth[str(d)]["mcp_wrist_mm"])
        np.testing.assert_allclose((np.concatenate([c, mk]) - mcp) @ n, 0.0, atol=1e-10)
        # and the fitted plane of the markers is the true one
        plane = fit_flexion_plane(mk)
        np.testing.assert_allclose(plane.normal, n, atol=1e-12)
        # an extended finger points away from the middle finger: its tip is radial (a > 0)
        tip_z = s * (c[0, 0, 2] - mcp[2])
        assert np.sign(tip_z) == np.sign(a) or a == 0.0
    # the left hand is the right hand mirrored in z
    right = HandBody(digits=(2, 3, 4, 5)).markers_wrist(_four_angles())
    if side == "left":
        left = body.markers_wrist(_four_angles())
        for name in right:
            np.testing.assert_allclose(left[name], right[name] * [1, 1, -1], atol=1e-12)


def test_a_tilted_plane_has_the_given_normal():
    body = HandBody(
        digits=(2, 3, 4, 5),
        fingers=(FingerPlacement(digit=5, abduction_deg=-9.0, tilt_deg=6.0),),
    )
    f = body.digit_frame(5)
    a, t = np.radians(-9.0), np.radians(6.0)
    want = [np.sin(t), -np.sin(a) * np.cos(t), np.cos(a) * np.cos(t)]
    np.testing.assert_allclose(f.normal, want, atol=1e-15)
    assert f.rotation_x_deg == pytest.approx(-9.0) and f.rotation_y_deg == pytest.approx(6.0)
    # the in-plane distal axis is {w}'s y projected on the plane
    R = f.wrist_from_plane_R
    y = np.array([0.0, 1.0, 0.0])
    v = y - (y @ f.normal) * f.normal
    np.testing.assert_allclose(R[:, 1], v / np.linalg.norm(v), atol=1e-15)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-15)
    # flexing the tilted little finger moves its tip radially (+z of a right hand)
    c, _ = body.digit_poses({d: np.tile([60.0, 90.0, 80.0], (1, 1)) for d in body.digits})[5]
    c0, _ = body.digit_poses({d: np.zeros((1, 3)) for d in body.digits})[5]
    assert c[0, 0, 2] - c0[0, 0, 2] > 3.0


def test_skin_lies_under_the_markers_and_fingers_touch_at_most():
    body = HandBody(digits=(2, 3, 4, 5))
    angles = _four_angles(30)
    caps = body.skin_capsules(angles)
    assert len(caps) == 12
    mk = body.markers_wrist(angles)
    marker_pts = np.stack([mk[n] for n in body.marker_names], axis=1)  # (T, M, 3)
    marker_r = np.array([body.marker_radius_mm(n) for n in body.marker_names])
    for start, end, radius in caps:
        d = _seg_dist(marker_pts, start[:, None], end[:, None])
        # no part of a marker is buried in skin (it may touch: a marker sits on the skin)
        assert (d - marker_r).min() >= radius - 1e-9
    # neighbouring fingers: apart when extended, touching (≤ 2 mm of soft tissue) in flexion
    flat = body.skin_capsules({d: np.zeros((1, 3)) for d in body.digits})
    for i in range(12):
        for j in range(i + 1, 12):
            if i // 3 == j // 3:
                continue
            for cs in (caps, flat):
                (a0, a1, ra), (b0, b1, rb) = cs[i], cs[j]
                gap = _segment_segment_distance(a0, a1, b0, b1) - ra - rb
                assert gap.min() > (-2.0 if cs is caps else 0.0)
    centre, half = body.palm_box()
    assert centre[0] + half[0] <= -body.wrist_marker_diameter_mm / 2 + 1e-9  # palm under markers


def test_skin_never_takes_in_part_of_a_marker():
    body = HandBody()
    caps = body.skin_capsules(ANGLES)
    mk = body.markers_wrist(ANGLES)
    pts = np.stack([mk[n] for n in body.marker_names], axis=1)
    marker_r = np.array([body.marker_radius_mm(n) for n in body.marker_names])
    asked = body.skin_radius_mm
    for k, (start, end, radius) in enumerate(caps):
        gap = _seg_dist(pts, start[:, None], end[:, None]) - marker_r - radius
        assert gap.min() >= -1e-9
        assert radius <= asked[k]
    # The capsules as asked reach into markers: the fingertip into the distal capsule by
    # 1.04 mm in every frame, and into the middle one in deep flexion; the cut radii touch.
    start, end, _ = caps[0]
    tip = _seg_dist(mk["TIP2"], start, end) - body.marker_radius_mm("TIP2")
    assert asked[0] - tip.max() == pytest.approx(1.04, abs=0.01)
    assert [round(r, 2) for _, _, r in caps] == [5.96, 5.81, 8.09]
    # Extended, only the fingertip's capsule is cut: the joint markers sit on their skin
    flat = body.skin_capsules(np.zeros((1, 3)))
    assert [round(r, 2) for _, _, r in flat] == [5.96, asked[1], asked[2]]


def test_skin_refuses_a_marker_on_the_bone():
    body = HandBody()
    mk = body.markers_wrist(ANGLES)
    through = (mk["TIP2"] - [[0.0, 5.0, 0.0]], mk["TIP2"] + [[0.0, 5.0, 0.0]], 7.0)
    with pytest.raises(ValueError, match=r"skin capsule 0: marker TIP2 comes within 0\.00 mm"):
        body._clear_of_markers([through], ANGLES)


def test_placements_fill_defaults_and_refuse_bad_tables():
    paper = placements((2,))
    assert paper[0].abduction_deg == 0.0 and paper[0].tilt_deg == 0.0
    four = placements((2, 3, 4, 5), (FingerPlacement(digit=4, tilt_deg=2.0),))
    assert [p.abduction_deg for p in four] == [5.0, 0.0, -4.0, -9.0]
    assert four[2].tilt_deg == 2.0 and len(four[3].L_mm) == 3
    with pytest.raises(ValueError, match="digit 4 is given twice"):
        placements((2, 3, 4, 5), (FingerPlacement(digit=4), FingerPlacement(digit=4)))
    with pytest.raises(ValueError, match="digit 3 is not one of the hand's digits"):
        placements((2,), (FingerPlacement(digit=3),))
    with pytest.raises(ValueError, match="L_mm: the index finger's sizes"):
        FingerPlacement(digit=2, L_mm=(1.0, 2.0, 3.0))
    with pytest.raises(ValueError, match="abduction_deg: expected within"):
        FingerPlacement(digit=3, abduction_deg=40.0)
    with pytest.raises(ValueError, match="tilt_deg: expected a finite number"):
        FingerPlacement(digit=3, tilt_deg="x")
    with pytest.raises(ValueError, match="digit: expected 2, 3, 4 or 5"):
        FingerPlacement(digit=6)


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
    with pytest.raises(ValueError, match=r"angles_deg: no joint angles for digit\(s\) \[5\]"):
        HandBody(digits=(2, 3, 4, 5)).digit_poses({d: np.zeros((2, 3)) for d in (2, 3, 4)})
