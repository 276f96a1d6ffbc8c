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
    camera : Camera
        The camera whose lens the remap reproduces.
    """

    K: np.ndarray
    size: tuple[int, int]
    supersample: int
    map_x: np.ndarray | None
    map_y: np.ndarray | None
    out_size: tuple[int, int]
    camera: Camera | None = None

    def distort(self, normalised) -> np.ndarray:
        """Normalised image coordinates ``(N, 2)`` to the camera's distorted pixels."""
        xy = np.asarray(normalised, dtype=np.float64)
        pc = np.column_stack([xy, np.ones(len(xy))])
        world = self.camera.cam_from_world.inverse().apply(pc)
        return self.camera.project(world)

    def resample(self, pinhole, window=None, background: float = 0.0) -> np.ndarray:
        """The distorted camera image ``(H, W)`` float32 from a pinhole render.

        Parameters
        ----------
        pinhole : (h, w) float
            The fine pinhole image, or only the part of it inside ``window``.
        window : (x0, y0, w, h) int, optional
            Where ``pinhole`` lies in the fine pinhole image; everything outside it is
            ``background``. Only the output pixels that can see the window are computed.
        background : float
            Level of the pixels outside ``window``.
        """
        import cv2

        img = np.asarray(pinhole, dtype=np.float32)
        s = self.supersample
        W, H = self.out_size
        if window is None:
            if self.map_x is not None:
                img = cv2.remap(
                    img, self.map_x, self.map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT
                )
            if s > 1:  # the mean of each s × s block
                img = cv2.resize(img, self.out_size, interpolation=cv2.INTER_AREA)
            return img
        out = np.full((H, W), background, np.float32)
        x0, y0, w, h = window
        if w == 0 or h == 0:
            return out
        ox0, oy0, ox1, oy1 = self._output_window(window)
        if ox1 <= ox0 or oy1 <= oy0:
            return out
        fy, fx = slice(oy0 * s, oy1 * s), slice(ox0 * s, ox1 * s)
        if self.map_x is None:
            # pinhole grid = output grid: pad the window with background to whole pixels
            fine = np.full(((oy1 - oy0) * s, (ox1 - ox0) * s), background, np.float32)
            fine[y0 - oy0 * s : y0 - oy0 * s + h, x0 - ox0 * s : x0 - ox0 * s + w] = img
        else:
            # shifting a float32 map by whole pixels is exact, so the samples are those of
            # the full remap; samples outside the window read the background
            fine = cv2.remap(
                img,
                self.map_x[fy, fx] - np.float32(x0),
                self.map_y[fy, fx] - np.float32(y0),
                cv2.INTER_LINEAR,
                borderMode=cv2.BORDER_CONSTANT,
                borderValue=float(background),
            )
        if s > 1:
            fine = cv2.resize(fine, (ox1 - ox0, oy1 - oy0), interpolation=cv2.INTER_AREA)
        out[oy0:oy1, ox0:ox1] = fine
        return out

    def _output_window(self, window) -> tuple[int, int, int, int]:
        """Output pixels ``[ox0, ox1) × [oy0, oy1)`` whose samples can fall in the fine pinhole
        ``window``: the distorted image of the window's boundary, plus 2 px."""
        import math

        x0, y0, w, h = window
        s = self.supersample
        W, H = self.out_size
        # the window's outer edges in pinhole output-pixel coordinates (fine pixel i spans
        # [i/s − 0.5, (i + 1)/s − 0.5])
        xa, xb = x0 / s - 0.5, (x0 + w) / s - 0.5
        ya, yb = y0 / s - 0.5, (y0 + h) / s - 0.5
        if self.map_x is None:
            bx = np.array([xa, xb])
            by = np.array([ya, yb])
        else:
            t = np.linspace(0.0, 1.0, 33)
            ex, ey = xa + (xb - xa) * t, ya + (yb - ya) * t
            bx = np.r_[ex, ex, np.full(33, xa), np.full(33, xb)]
            by = np.r_[np.full(33, ya), np.full(33, yb), ey, ey]
            K = self.K
            yn = (by - K[1, 2]) / K[1, 1]
            xn = (bx - K[0, 2] - K[0, 1] * yn) / K[0, 0]
            px = self.distort(np.column_stack([xn, yn]))
            bx, by = px[:, 0], px[:, 1]
        pad = 2.0
        ox0 = max(0, math.floor(bx.min() - pad))
        oy0 = max(0, math.floor(by.min() - pad))
        ox1 = min(W, math.ceil(bx.max() + pad) + 1)
        oy1 = min(H, math.ceil(by.max() + pad) + 1)
        return ox0, oy0, ox1, oy1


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
        return PinholeView(
            K=K,
            size=(w, h),
            supersample=s,
            map_x=None,
            map_y=None,
            out_size=(w, h),
            camera=camera,
        )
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
        K=Kp,
        size=(wp, hp),
        supersample=s,
        map_x=map_x,
        map_y=map_y,
        out_size=(w, h),
        camera=camera,
    )
