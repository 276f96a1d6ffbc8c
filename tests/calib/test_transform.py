"""fit_similarity (Umeyama) and rotation_angle_deg."""

from __future__ import annotations

import numpy as np
import pytest

from calib.transform import RigidTransform, fit_similarity, rotation_angle_deg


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


def test_fit_similarity_rejects_too_few_points():
    with pytest.raises(ValueError, match="at least 2"):
        fit_similarity(np.full((3, 3), np.nan), np.zeros((3, 3)))
    with pytest.raises(ValueError, match="dst"):
        fit_similarity(np.zeros((3, 3)), np.zeros((4, 3)))


def test_rotation_angle():
    a = RigidTransform.identity()
    b = RigidTransform.from_rvec(np.array([0.0, 0.0, np.radians(30.0)]), np.zeros(3))
    assert rotation_angle_deg(a, b) == pytest.approx(30.0)
