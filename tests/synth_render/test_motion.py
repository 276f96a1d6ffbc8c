import numpy as np
import pytest

from synth_render.motion import FlexionMotion, RigidMotion


def test_flexion_from_extension_to_full_flexion(rng):
    m = FlexionMotion(cycles=2, cycle_s=1.0, amplitude_jitter=0.0, lag=(0.0, 0.0, 0.0))
    a = m.angles_deg(rng)
    assert a.shape == (240, 3)
    np.testing.assert_allclose(a[0], m.extension_deg)
    np.testing.assert_allclose(a.max(axis=0), m.flexion_deg, atol=0.05)
    np.testing.assert_allclose(a.min(axis=0), m.extension_deg, atol=1e-9)


def test_lag_and_hyperextension(rng):
    m = FlexionMotion(
        cycles=1,
        cycle_s=1.0,
        lag=(0.2, 0.0, 0.0),
        amplitude_jitter=0.0,
        hyperextension_deg=(0.0, 0.0, 20.0),
    )
    a = m.angles_deg(rng)
    # DIP lags by 0.2 of the cycle: its peak comes 24 frames after PIP's
    assert np.argmax(a[:, 0]) - np.argmax(a[:, 1]) == pytest.approx(24, abs=1)
    assert a[:, 2].min() == pytest.approx(-20.0, abs=0.1)
    assert a[:, 1].min() == pytest.approx(0.0, abs=1e-9)


def test_jitter_is_reproducible_and_bounded():
    m = FlexionMotion(amplitude_jitter=0.1)
    a1 = m.angles_deg(np.random.default_rng(5))
    a2 = m.angles_deg(np.random.default_rng(5))
    a3 = m.angles_deg(np.random.default_rng(6))
    np.testing.assert_array_equal(a1, a2)
    assert np.abs(a1 - a3).max() > 0.5
    assert np.all(a1.max(axis=0) <= 1.1 * np.array(m.flexion_deg) + 1e-9)


def test_rigid_motion_is_a_rotation_and_smooth(rng):
    m = RigidMotion()
    t = np.arange(480) / 120.0
    R, tr = m.world_from_wrist(t, rng)
    assert R.shape == (480, 3, 3) and tr.shape == (480, 3)
    np.testing.assert_allclose(
        R @ R.transpose(0, 2, 1), np.broadcast_to(np.eye(3), R.shape), atol=1e-12
    )
    # dorsal (wrist x) stays roughly up, within the 8 deg wobble about each axis
    assert np.all(R[:, 2, 0] > np.cos(np.deg2rad(20)))
    assert np.abs(np.diff(tr, axis=0)).max() < 2.0  # mm per frame: smooth
    assert np.all(np.abs(tr - m.base_position_mm) <= np.array(m.translation_amplitude_mm) + 1e-9)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"rate_hz": 0}, "rate_hz"),
        ({"cycles": 0}, "cycles"),
        ({"flexion_deg": (10, 10, -5)}, "flexion_deg"),
        ({"lag": (0, -1, 0)}, "lag"),
        ({"hyperextension_deg": (1, 2)}, "hyperextension_deg"),
    ],
)
def test_bad_flexion_parameters_name_the_key(kwargs, match):
    with pytest.raises(ValueError, match=match):
        FlexionMotion(**kwargs)
