"""The camera model: pinhole intrinsics, OpenCV distortion and a pose in the world frame.

Conventions: OpenCV camera axes (x right, y down, z forward), pixels with the origin at the
centre of the top-left pixel, world units in mm. ``cam_from_world`` maps world points into
the camera frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

from calib.transform import RigidTransform
from jcor.shapes import check_shape


class DistortionModel(StrEnum):
    """Lens distortion models, in OpenCV's coefficient order."""

    OPENCV = "opencv"  # k1 k2 p1 p2 k3
    RATIONAL = "rational"  # k1 k2 p1 p2 k3 k4 k5 k6
    FISHEYE = "fisheye"  # k1 k2 k3 k4 (cv2.fisheye)

    @property
    def n_coeffs(self) -> int:
        return {"opencv": 5, "rational": 8, "fisheye": 4}[self.value]


@dataclass(frozen=True, kw_only=True)
class Camera:
    """One calibrated camera.

    Attributes
    ----------
    name : str
        As in the rig file and the capture folder.
    size : (int, int)
        Image (width, height) in px.
    K : (3, 3) float
        Intrinsic matrix; fx, fy > 0.
    dist : (n,) float
        Distortion coefficients for ``model`` (n = 5, 8 or 4).
    cam_from_world : RigidTransform
        Pose; translation in mm.
    model : DistortionModel
    """

    name: str
    size: tuple[int, int]
    K: np.ndarray
    dist: np.ndarray = field(default_factory=lambda: np.zeros(5))
    cam_from_world: RigidTransform = field(default_factory=RigidTransform.identity)
    model: DistortionModel = DistortionModel.OPENCV

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError("camera name: must be a non-empty string")
        w, h = (int(v) for v in self.size)
        if w <= 0 or h <= 0:
            raise ValueError(f"camera {self.name}: size must be positive, got {self.size}")
        K = check_shape(f"camera {self.name}: K", self.K, (3, 3)).copy()
        if not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0:
            raise ValueError(f"camera {self.name}: focal length must be finite and > 0")
        model = DistortionModel(self.model)
        dist = np.asarray(self.dist, dtype=np.float64).ravel().copy()
        if dist.size < model.n_coeffs:
            dist = np.concatenate([dist, np.zeros(model.n_coeffs - dist.size)])
        if dist.size != model.n_coeffs or not np.all(np.isfinite(dist)):
            raise ValueError(
                f"camera {self.name}: {model.value} distortion needs {model.n_coeffs} finite "
                f"coefficients, got {np.asarray(self.dist).size}"
            )
        K.setflags(write=False)
        dist.setflags(write=False)
        object.__setattr__(self, "size", (w, h))
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "dist", dist)
        object.__setattr__(self, "model", model)

    @property
    def center_world(self) -> np.ndarray:
        """Optical centre in the world frame, (3,) mm."""
        return self.cam_from_world.inverse().translation

    def project(self, points_world) -> np.ndarray:
        """Project world points ``(N, 3)`` mm to distorted pixels ``(N, 2)``.

        Points behind the camera (z ≤ 0 in the camera frame) come back as NaN.
        """
        import cv2

        p = check_shape("points_world", points_world, (None, 3))
        out = np.full((p.shape[0], 2), np.nan)
        if p.shape[0] == 0:
            return out
        pc = self.cam_from_world.apply(p)
        ok = np.isfinite(pc).all(axis=1) & (pc[:, 2] > 0)
        if not ok.any():
            return out
        obj = pc[ok].reshape(-1, 1, 3)
        zero = np.zeros(3)
        if self.model is DistortionModel.FISHEYE:
            img, _ = cv2.fisheye.projectPoints(obj, zero, zero, self.K, self.dist)
        else:
            img, _ = cv2.projectPoints(obj, zero, zero, self.K, self.dist)
        out[ok] = img.reshape(-1, 2)
        return out

    def undistort(self, pixels) -> np.ndarray:
        """Distorted pixels ``(N, 2)`` to normalised image coordinates ``(N, 2)`` (z = 1)."""
        import cv2

        px = check_shape("pixels", pixels, (None, 2))
        out = np.full_like(px, np.nan)
        ok = np.isfinite(px).all(axis=1)
        if not ok.any():
            return out
        src = px[ok].reshape(-1, 1, 2)
        if self.model is DistortionModel.FISHEYE:
            und = cv2.fisheye.undistortPoints(src, self.K, self.dist)
        else:
            crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-12)
            und = cv2.undistortPoints(src, self.K, self.dist, None, None, None, crit)
        out[ok] = und.reshape(-1, 2)
        return out
