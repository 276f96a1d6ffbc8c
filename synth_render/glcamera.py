"""The one place where OpenCV camera axes become OpenGL (pyrender) camera axes.

jcor works in OpenCV camera axes: x right, y down, z forward (the viewing direction).
pyrender, like OpenGL, looks down −z of its camera with y up: x right, y up, z backward. The
two frames differ by a half-turn about x, ``gl_from_cv = diag(1, −1, −1)``.

pyrender's :class:`IntrinsicsCamera` puts pixel edges, not pixel centres, at integer
coordinates; OpenCV puts the centre of the top-left pixel at (0, 0). So its principal point
is OpenCV's plus half a pixel.
"""

from __future__ import annotations

import numpy as np

from calib.transform import RigidTransform
from jcor.shapes import check_shape

#: OpenGL camera axes expressed in OpenCV camera axes (and back: it is its own inverse).
GL_FROM_CV = np.diag([1.0, -1.0, -1.0])


def opengl_camera_pose(cam_from_world: RigidTransform) -> np.ndarray:
    """pyrender camera-node pose ``world_from_glcam`` (4, 4) of an OpenCV camera.

    Parameters
    ----------
    cam_from_world : RigidTransform
        OpenCV camera pose (x right, y down, z forward), mm.

    Returns
    -------
    (4, 4) float
        Homogeneous ``world_from_glcam``: its columns are the OpenGL camera's x (right),
        y (up) and z (backward) axes and its centre, in world coordinates.
    """
    world_from_cv = cam_from_world.inverse().matrix
    cv_from_gl = np.eye(4)
    cv_from_gl[:3, :3] = GL_FROM_CV
    return world_from_cv @ cv_from_gl


def pyrender_intrinsics(K, *, scale: float = 1.0) -> tuple[float, float, float, float]:
    """``(fx, fy, cx, cy)`` for pyrender's IntrinsicsCamera from an OpenCV K (3, 3).

    ``scale`` renders a supersampled image: ``scale`` output pixels per input pixel.
    """
    K = check_shape("K", K, (3, 3))
    fx, fy = K[0, 0] * scale, K[1, 1] * scale
    cx = (K[0, 2] + 0.5) * scale
    cy = (K[1, 2] + 0.5) * scale
    return float(fx), float(fy), float(cx), float(cy)
