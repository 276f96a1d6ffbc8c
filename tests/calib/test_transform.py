"""fit_similarity (Umeyama), rotation_angle_deg and look_at."""

from __future__ import annotations

import numpy as np
import pytest

from calib.transform import (
    RigidTransform,
    fit_similarities,
    fit_similarity,
    look_at,
    rotation_angle_deg,
)


def test_fit_similarity_recovers_random_similarities(rng):
    for _ in range(20):
        T = RigidTransform.from_rvec(rng.normal(size=3), rng.normal(size=3) * 500)
        s = rng.uniform(0.5, 2.0)
        src = rng.normal(size=(10, 3)) * 300
        dst = s * src @ T.rotation.T + T.translation
        s_hat, T_hat = fit_similarity(src, dst)
        assert s_hat == pytest.approx(s, rel=1e-12)
        np.testing.assert_allclose(T_hat.matrix, T.matrix, atol=1e-9)
        s_r, T_r = fit_similarity(src, src @ T.rotation.T + T.translation, with_scale=False)
        assert s_r == 1.0 and rotation_angle_deg(T_r, T) < 1e-9


def test_fit_similarity_clips_the_scale_and_refits_the_translation(rng):
    T = RigidTransform.from_rvec(rng.normal(size=3), rng.normal(size=3) * 500)
    # Four points 10 mm from their centroid, scaled 1.5: clipped to 1.25, each ends 2.5 mm off.
    src = np.array([[15.0, 6, 7], [-5, 6, 7], [5, 16, 7], [5, -4, 7]])  # centroid (5, 6, 7)
    dst = 1.5 * src @ T.rotation.T + T.translation
    s, T_hat = fit_similarity(src, dst, scale_range=(0.8, 1.25))
    assert s == 1.25 and rotation_angle_deg(T_hat, T) < 1e-9
    # The translation is the best one for the clipped scale: the centroids coincide.
    fitted = s * src @ T_hat.rotation.T + T_hat.translation
    np.testing.assert_allclose(fitted.mean(axis=0), dst.mean(axis=0), atol=1e-9)
    err = np.linalg.norm(fitted - dst, axis=1)
    np.testing.assert_allclose(err, 2.5, atol=1e-9)
    s_lo, _ = fit_similarity(src, 0.5 * src, scale_range=(0.8, 1.25))
    assert s_lo == 0.8
    # Within the range, the same fit as without one.
    s_in, T_in = fit_similarity(src, 1.1 * src @ T.rotation.T, scale_range=(0.8, 1.25))
    s_free, T_free = fit_similarity(src, 1.1 * src @ T.rotation.T)
    assert s_in == s_free and np.array_equal(T_in.matrix, T_free.matrix)


def test_fit_similarity_rejects_a_bad_scale_range():
    src = np.eye(3)
    with pytest.raises(ValueError, match="scale_range: need 0 < lo ≤ hi"):
        fit_similarity(src, src, scale_range=(1.2, 1.1))
    with pytest.raises(ValueError, match="scale_range needs with_scale=True"):
        fit_similarity(src, src, with_scale=False, scale_range=(0.9, 1.1))


def test_fit_similarity_rejects_too_few_points():
    with pytest.raises(ValueError, match="at least 2"):
        fit_similarity(np.full((3, 3), np.nan), np.zeros((3, 3)))
    with pytest.raises(ValueError, match="dst"):
        fit_similarity(np.zeros((3, 3)), np.zeros((4, 3)))


def test_rotation_angle():
    a = RigidTransform.identity()
    b = RigidTransform.from_rvec(np.array([0.0, 0.0, np.radians(30.0)]), np.zeros(3))
    assert rotation_angle_deg(a, b) == pytest.approx(30.0)


def test_look_at_puts_the_target_on_the_optical_axis(rng):
    for _ in range(20):
        centre = rng.normal(scale=1000, size=3)
        target = rng.normal(scale=200, size=3)
        T = look_at(centre, target)
        assert np.linalg.det(T.rotation) == pytest.approx(1.0)
        np.testing.assert_allclose(T.inverse().translation, centre, atol=1e-9)
        p = T.apply(target)
        np.testing.assert_allclose(p[:2], 0, atol=1e-9)
        assert p[2] == pytest.approx(np.linalg.norm(target - centre))
        # image x is horizontal, image y points down (against world z)
        assert abs(T.rotation[0, 2]) < 1e-12 and T.rotation[1, 2] < 0


def test_look_at_axes_for_a_known_view():
    # at +x looking at the origin, z up: image x is world +y, image y is world -z
    T = look_at([1000.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    np.testing.assert_allclose(T.rotation, [[0, 1, 0], [0, 0, -1], [-1, 0, 0]], atol=1e-15)
    np.testing.assert_allclose(T.translation, [0, 0, 1000.0], atol=1e-12)
    # another up: y up, looking down from above along -z
    T = look_at([0.0, 0.0, 500.0], [0.0, 0.0, 0.0], up_world=(0.0, 2.0, 0.0))
    np.testing.assert_allclose(T.rotation @ [0.0, 1.0, 0.0], [0, -1, 0], atol=1e-15)


def test_look_at_rejects_degenerate_views():
    with pytest.raises(ValueError, match="parallel to up"):
        look_at([0, 0, 10], [0, 0, 0])
    with pytest.raises(ValueError, match="parallel to up"):
        look_at([0, 0, 10], [0, 0, 0], up_world=(0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="target is the camera centre"):
        look_at([1, 2, 3], [1, 2, 3])
    with pytest.raises(ValueError, match="finite"):
        look_at([np.nan, 0, 0], [0, 0, 0])
    with pytest.raises(ValueError, match="target_world"):
        look_at([0, 0, 10], [0, 0])


def test_batched_fits_equal_the_single_fit(rng):
    src = rng.normal(scale=50.0, size=(6, 5, 3))
    dst = np.empty_like(src)
    for b in range(len(src)):
        T = RigidTransform.from_rvec(rng.normal(size=3), rng.normal(scale=100.0, size=3))
        dst[b] = 1.1 * src[b] @ T.rotation.T + T.translation + rng.normal(scale=0.1, size=(5, 3))
    s, R, t = fit_similarities(src, dst, scale_range=(0.9, 1.05))
    assert s.shape == (6,) and R.shape == (6, 3, 3) and t.shape == (6, 3)
    np.testing.assert_allclose(s, 1.05)  # clipped
    for b in range(len(src)):
        s1, T1 = fit_similarity(src[b], dst[b], scale_range=(0.9, 1.05))
        assert s1 == pytest.approx(s[b], abs=1e-12)
        np.testing.assert_allclose(T1.rotation, R[b], atol=1e-12)
        np.testing.assert_allclose(T1.translation, t[b], atol=1e-9)
    with pytest.raises(ValueError, match="must be finite"):
        fit_similarities(np.full((1, 3, 3), np.nan), np.zeros((1, 3, 3)))
    with pytest.raises(ValueError, match=r"dst: expected shape \(6, 5, 3\)"):
        fit_similarities(src, dst[:, :4])
