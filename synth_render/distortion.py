"""Lens distortion by remapping: a pinhole render resampled through the camera model.

pyrender renders an ideal pinhole image. For each pixel of the distorted output image the
camera model (:meth:`calib.camera.Camera.undistort`, OpenCV convention) gives the normalised
ray it sees; the pinhole image is sampled there. The pinhole image is rendered with enough
margin to cover every ray the distorted image sees, and, with ``supersample`` s > 1, at s
times the resolution: the output is then computed on an s-times finer grid and averaged down,
which anti-aliases the marker discs.

Shapes: ``(H, W)`` images; maps ``(s·H, s·W)`` float32.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from calib.camera import Camera

#: Spacing of the grid on which the undistortion is solved exactly, px.
GRID_STEP_PX = 2


@dataclass(frozen=True)
class PinholeView:
    """The pinhole image to render for one camera, and how to resample it.

    Attributes
    ----------
    K : (3, 3) float
        Intrinsics of the pinhole image in *output* pixel units (principal point shifted by the
        margin).
    size : (int, int)
        Pinhole image (width, height) in output pixels; render it at ``supersample`` times.
    supersample : int
    map_x, map_y : (s·H, s·W) float32 or None
        Where each fine output pixel samples the fine pinhole image; None without distortion.
    out_size : (int, int)
        The camera's (width, height).
    """

    K: np.ndarray
    size: tuple[int, int]
    supersample: int
    map_x: np.ndarray | None
    map_y: np.ndarray | None
    out_size: tuple[int, int]

    def resample(self, pinhole) -> np.ndarray:
        """The distorted camera image ``(H, W)`` float32 from the pinhole render
        ``(s·h_p, s·w_p)``."""
        import cv2

        img = np.asarray(pinhole, dtype=np.float32)
        s = self.supersample
        if self.map_x is not None:
            img = cv2.remap(
                img, self.map_x, self.map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT
            )
        if s > 1:  # the mean of each s × s block
            img = cv2.resize(img, self.out_size, interpolation=cv2.INTER_AREA)
        return img


def _lerp_matrix(grid: np.ndarray, at: np.ndarray):
    """Sparse ``(len(at), len(grid))`` weights of linear interpolation on a regular ``grid``."""
    from scipy import sparse

    step = grid[1] - grid[0]
    pos = (at - grid[0]) / step
    i = np.clip(np.floor(pos).astype(int), 0, grid.size - 2)
    f = pos - i
    rows = np.arange(at.size)
    return sparse.csr_array(
        (np.r_[1 - f, f], (np.r_[rows, rows], np.r_[i, i + 1])), shape=(at.size, grid.size)
    )


def pinhole_view(camera: Camera, *, supersample: int = 1, margin_px: int = 4) -> PinholeView:
    """Plan the pinhole render and the remap for ``camera``.

    Parameters
    ----------
    camera : Camera
    supersample : int
        Fine samples per output pixel along each axis (1 = none).
    margin_px : int
        Extra border of the pinhole image beyond what the distorted image sees, px.
    """
    if int(supersample) != supersample or supersample < 1:
        raise ValueError(f"supersample: must be a whole number ≥ 1, got {supersample}")
    s = int(supersample)
    w, h = camera.size
    K = np.array(camera.K, dtype=np.float64)
    if not np.any(camera.dist):
        return PinholeView(K=K, size=(w, h), supersample=s, map_x=None, map_y=None, out_size=(w, h))
    # The undistortion is smooth: solve it exactly on a grid every GRID_STEP_PX px (with a
    # border), then interpolate it linearly (in float64, separably) to the fine output grid
    # (output pixel coordinates, centre of the top-left pixel at 0). The interpolation error
    # is below 1e-3 px for the distortions a lens has; solving every fine pixel is 50× slower.
    gx = np.arange(-GRID_STEP_PX, w + 2 * GRID_STEP_PX, GRID_STEP_PX, dtype=np.float64)
    gy = np.arange(-GRID_STEP_PX, h + 2 * GRID_STEP_PX, GRID_STEP_PX, dtype=np.float64)
    uu, vv = np.meshgrid(gx, gy)
    norm = camera.undistort(np.column_stack([uu.ravel(), vv.ravel()]))
    if not np.all(np.isfinite(norm)):
        raise ValueError(f"camera {camera.name}: distortion cannot be inverted over the image")
    us = (np.arange(s * w) + 0.5) / s - 0.5
    vs = (np.arange(s * h) + 0.5) / s - 0.5
    Wx, Wy = _lerp_matrix(gx, us), _lerp_matrix(gy, vs)
    nx = (Wx @ (Wy @ norm[:, 0].reshape(gy.size, gx.size)).T).T
    ny = (Wx @ (Wy @ norm[:, 1].reshape(gy.size, gx.size)).T).T
    xp = (K[0, 0] * nx + K[0, 1] * ny + K[0, 2]).ravel()
    yp = (K[1, 1] * ny + K[1, 2]).ravel()
    ox = max(0, math.ceil(-xp.min())) + margin_px
    oy = max(0, math.ceil(-yp.min())) + margin_px
    wp = math.ceil(xp.max()) + 1 + ox + margin_px
    hp = math.ceil(yp.max()) + 1 + oy + margin_px
    Kp = K.copy()
    Kp[0, 2] += ox
    Kp[1, 2] += oy
    map_x = ((xp + ox + 0.5) * s - 0.5).reshape(s * h, s * w).astype(np.float32)
    map_y = ((yp + oy + 0.5) * s - 0.5).reshape(s * h, s * w).astype(np.float32)
    return PinholeView(
        K=Kp, size=(wp, hp), supersample=s, map_x=map_x, map_y=map_y, out_size=(w, h)
    )
