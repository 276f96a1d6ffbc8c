import numpy as np
import pytest

from synth_render.distortion import pinhole_view
from synth_render.rig_generator import RigSpec, make_rig
from synth_render.sensor import SensorOptions, expose


def test_remap_samples_the_pinhole_image_where_the_ray_lands(rng):
    rig = make_rig(
        RigSpec(
            width_px=160, height_px=128, focal_px=200.0, distortion=(-0.3, 0.1, 0.002, -0.001, 0.0)
        )
    )
    cam = rig.cameras[0]
    view = pinhole_view(cam, supersample=2, margin_px=3)
    w, h = view.size
    assert w > 160 and h > 128  # margin for the barrel's corners
    # world points -> distorted pixel (camera model) and pinhole pixel (view.K)
    p = cam.cam_from_world.inverse().apply(
        np.column_stack([rng.uniform(-0.4, 0.4, (50, 2)), np.ones(50)]) * 500.0
    )
    u = cam.project(p)
    keep = (u[:, 0] > 1) & (u[:, 0] < 158) & (u[:, 1] > 1) & (u[:, 1] < 126)
    u, p = u[keep], p[keep]
    pc = cam.cam_from_world.apply(p)
    pin = (pc[:, :2] / pc[:, 2:]) @ view.K[:2, :2].T + view.K[:2, 2]
    # the fine map, bilinearly interpolated at u, gives the fine pinhole pixel of the ray
    fine_u = (u + 0.5) * 2 - 0.5
    import cv2

    mx = cv2.remap(
        view.map_x,
        fine_u[:, 0:1].astype(np.float32),
        fine_u[:, 1:2].astype(np.float32),
        cv2.INTER_LINEAR,
    ).ravel()
    my = cv2.remap(
        view.map_y,
        fine_u[:, 0:1].astype(np.float32),
        fine_u[:, 1:2].astype(np.float32),
        cv2.INTER_LINEAR,
    ).ravel()
    np.testing.assert_allclose(mx, (pin[:, 0] + 0.5) * 2 - 0.5, atol=0.02)
    np.testing.assert_allclose(my, (pin[:, 1] + 0.5) * 2 - 0.5, atol=0.02)


def test_no_distortion_no_remap():
    cam = make_rig(RigSpec(width_px=64, height_px=48, distortion=(0,) * 5)).cameras[0]
    v = pinhole_view(cam, supersample=3)
    assert v.map_x is None and v.size == (64, 48)
    img = np.zeros((48 * 3, 64 * 3), np.float32)
    img[:3, :3] = 1.0
    out = v.resample(img)
    assert out.shape == (48, 64) and out[0, 0] == 1.0 and out.sum() == 1.0
    with pytest.raises(ValueError, match="supersample"):
        pinhole_view(cam, supersample=0)


def test_sensor_noise_exposure_blur(rng):
    img = np.full((200, 200), 0.5, np.float32)
    clean = expose(img, SensorOptions(), rng)
    assert clean.dtype == np.uint8 and np.all(clean == 128)
    noisy = expose(img, SensorOptions(noise_sd=3.0), rng)
    assert noisy.std() == pytest.approx(3.0, rel=0.05)
    assert np.all(expose(img, SensorOptions(exposure=4.0), rng) == 255)
    dot = np.zeros((41, 41), np.float32)
    dot[18:23, 18:23] = 1.0
    blurred = expose(dot, SensorOptions(blur_sigma_px=2.0), rng)
    assert 100 < blurred[20, 20] < 230 and blurred[20, 25] > 0 and blurred[0, 0] == 0
    assert blurred.sum() == pytest.approx(25 * 255, rel=0.02)
    with pytest.raises(ValueError, match="noise_sd"):
        SensorOptions(noise_sd=-1)
