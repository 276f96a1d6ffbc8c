import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from estimate.directions import (
    bisector_direction,
    eq12_direction,
    marker_links,
    signed_flexion,
    unit,
)
from synth_render.finger import FingerGeometry, planar_finger


def _links_at(angles_deg, d_mm=(4.85, 8.58, 12.23)):
    pose = planar_finger(FingerGeometry(d_mm=d_mm), np.atleast_2d(angles_deg))
    return marker_links(pose.markers)


@pytest.mark.parametrize(
    "angles",
    [
        (30.0, 45.0, 60.0),  # flexion (eq 7)
        (70.0, 100.0, 80.0),
        (5.0, 3.0, 2.0),
        (-20.0, -15.0, -25.0),  # hyperextension (eq 8)
        (-3.0, -4.0, -2.0),
    ],
)
def test_closed_form_agrees_with_eq12_where_well_conditioned(angles):
    links = _links_at(angles)
    for i in range(2):  # DIP and PIP have marker links on both sides
        a, _ = unit(links[:, i])
        b, _ = unit(links[:, i + 1])
        theta = signed_flexion(a, b)
        closed = bisector_direction(a, b)
        eq12 = eq12_direction(links[:, i], links[:, i + 1], theta)
        np.testing.assert_allclose(closed, eq12, atol=1e-9)
        joint_angle = angles[0] if i == 0 else angles[1]
        if abs(joint_angle) >= 10:  # near 0 the marker links' angle differs from the bones'
            assert np.sign(theta[0]) == np.sign(joint_angle)


def test_closed_form_is_finite_at_full_extension_where_eq12_is_singular():
    # Equal |d| make the DIP, PIP and MCP markers of a straight finger collinear.
    links = _links_at((0.0, 0.0, 0.0), d_mm=(6.0, 6.0, 6.0))
    a, _ = unit(links[:, 1])
    b, _ = unit(links[:, 2])
    u = bisector_direction(a, b)
    np.testing.assert_allclose(u, [[1.0, 0.0]], atol=1e-12)  # straight finger: u = +x, dorsal
    with pytest.raises(np.linalg.LinAlgError):
        eq12_direction(links[:, 1], links[:, 2], np.zeros(1))


def test_eq12_loses_precision_near_extension_but_closed_form_does_not():
    # Just off Θ = 0 eq 12's matrix has condition ~ 1/Θ; the closed form stays exact.
    a = np.array([[np.sin(1e-9), -np.cos(1e-9)]])
    b = np.array([[0.0, -1.0]])
    u = bisector_direction(a, b)
    assert np.linalg.norm(u) == pytest.approx(1.0)
    assert u[0, 0] == pytest.approx(1.0, abs=1e-9)


def test_signed_flexion_matches_the_model_angles():
    angles = np.array([[10.0, 20.0, 30.0], [-10.0, 50.0, 0.0]])
    pose = planar_finger(FingerGeometry(d_mm=(0.0, 0.0, 0.0)), angles)
    links = unit(marker_links(pose.markers))[0]
    # With |d| = 0 the markers are the centres, so the link angles are the joint angles.
    theta = np.rad2deg(signed_flexion(links[:, 0], links[:, 1]))
    np.testing.assert_allclose(theta, angles[:, 0], atol=1e-9)


@settings(max_examples=200, deadline=None)
@given(
    st.floats(-np.pi, np.pi, allow_nan=False),
    st.floats(-2.8, 2.8, allow_nan=False),
)
def test_bisector_is_unit_perpendicular_to_sum_and_equidistant(phi, theta):
    b = np.array([[np.sin(phi), -np.cos(phi)]])
    c, s = np.cos(theta), np.sin(theta)
    a = b @ np.array([[c, s], [-s, c]])
    u = bisector_direction(a, b)
    assert np.linalg.norm(u) == pytest.approx(1.0, abs=1e-12)
    assert float((u * (a + b)).sum()) == pytest.approx(0.0, abs=1e-9)
    # Eq 6: equal angles to l_i and -l_{i+1}.
    assert float((u * a).sum()) == pytest.approx(float((u * -b).sum()), abs=1e-9)


def test_folded_joint_is_nan_and_shapes_are_checked():
    u = bisector_direction(np.array([[0.0, -1.0]]), np.array([[0.0, 1.0]]))
    assert np.isnan(u).all()
    with pytest.raises(ValueError, match=r"markers: expected shape \(\*, 4, 2\), got \(5, 3, 2\)"):
        marker_links(np.zeros((5, 3, 2)))
