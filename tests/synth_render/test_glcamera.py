import numpy as np
import pytest

from calib.transform import RigidTransform
from synth_render.glcamera import GL_FROM_CV, opengl_camera_pose, pyrender_intrinsics


def _random_pose(rng) -> RigidTransform:
    return RigidTransform.from_rvec(rng.normal(size=3), rng.normal(scale=500, size=3))


def test_gl_pose_maps_points_to_flipped_axes(rng):
    for _ in range(20):
        cam_from_world = _random_pose(rng)
        world_from_gl = opengl_camera_pose(cam_from_world)
        p = rng.normal(scale=300, size=(10, 3))
        p_cv = cam_from_world.apply(p)
        gl_from_world = np.linalg.inv(world_from_gl)
        p_gl = p @ gl_from_world[:3, :3].T + gl_from_world[:3, 3]
        np.testing.assert_allclose(p_gl, p_cv @ GL_FROM_CV.T, atol=1e-9)
        R = world_from_gl[:3, :3]
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)


def test_point_ahead_of_opencv_camera_is_on_minus_z_in_gl():
    cam_from_world = RigidTransform.identity()
    pose = opengl_camera_pose(cam_from_world)
    # OpenCV: ahead (+z), below centre (+y), right (+x)  ->  GL: -z, -y, +x
    p_gl = np.linalg.inv(pose) @ np.array([10.0, 20.0, 1000.0, 1.0])
    np.testing.assert_allclose(p_gl[:3], [10.0, -20.0, -1000.0])
    # the GL camera centre is the OpenCV camera centre
    t = RigidTransform.from_rvec([0.1, -0.2, 0.3], [5.0, 6.0, 7.0])
    np.testing.assert_allclose(opengl_camera_pose(t)[:3, 3], t.inverse().translation)


def test_pyrender_intrinsics_shift_half_pixel_and_scale():
    K = np.array([[800.0, 0, 319.5], [0, 810.0, 255.5], [0, 0, 1]])
    assert pyrender_intrinsics(K) == (800.0, 810.0, 320.0, 256.0)
    assert pyrender_intrinsics(K, scale=2) == (1600.0, 1620.0, 640.0, 512.0)
    with pytest.raises(ValueError, match=r"K: expected shape \(3, 3\)"):
        pyrender_intrinsics(np.eye(2))
