"""Intrinsics (K and distortion) of one camera from board views, with OpenCV."""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from calib.camera import Camera, DistortionModel
from calib.transform import RigidTransform
from jcor.errors import JcorError
from jcor.shapes import check_shape

log = logging.getLogger(__name__)

MIN_VIEW_POINTS = 6
MIN_VIEWS = 3


@dataclass(frozen=True, kw_only=True)
class IntrinsicsResult:
    """One camera's intrinsic calibration.

    Attributes
    ----------
    camera : Camera
        K and distortion; pose is the identity.
    rms_px : float
        OpenCV's RMS reprojection error over the views used, px.
    used : (F,) bool
        Which views entered the calibration.
    cam_from_board : tuple (F) of RigidTransform or None
        The board pose per used view.
    per_view_rms_px : (F,) float
        NaN for views not used.
    """

    camera: Camera
    rms_px: float
    used: np.ndarray
    cam_from_board: tuple[RigidTransform | None, ...]
    per_view_rms_px: np.ndarray


def usable_view(object_points: np.ndarray, pixels: np.ndarray) -> bool:
    """Enough corners (≥ 6), and not all on one line of the board."""
    ok = np.isfinite(pixels).all(axis=1)
    if ok.sum() < MIN_VIEW_POINTS:
        return False
    o = object_points[ok, :2]
    s = np.linalg.svd(o - o.mean(axis=0), compute_uv=False)
    return bool(s[1] > 1e-6 * s[0])


def calibrate_intrinsics(
    name: str,
    object_points,
    observations,
    size: tuple[int, int],
    *,
    model: DistortionModel = DistortionModel.OPENCV,
    fix_k3: bool = False,
) -> IntrinsicsResult:
    """``cv2.calibrateCamera`` on the usable views of one camera.

    Parameters
    ----------
    name : str
        Camera name (for messages and the result).
    object_points : (N, 3) float
        Board corners, mm.
    observations : (F, N, 2) float
        Detected corners per view, NaN where not seen (partial views count).
    size : (int, int)
        Image (width, height), px.
    model : DistortionModel
        ``opencv`` (5 coefficients) or ``rational`` (8).
    fix_k3 : bool
        Hold k3 at 0 (for narrow lenses; lets the bundle adjustment refine distortion).

    Raises
    ------
    JcorError
        When fewer than 3 views are usable (naming the camera).
    """
    import cv2

    pts = check_shape("object_points", object_points, ("N", 3))
    obs = check_shape("observations", observations, (None, pts.shape[0], 2))
    model = DistortionModel(model)
    if model is DistortionModel.FISHEYE:
        raise JcorError(
            f"camera {name}: fisheye intrinsics from a board are not supported yet; "
            "calibrate with the opencv or rational model, or give --intrinsics"
        )
    used = np.array([usable_view(pts, v) for v in obs])
    if used.sum() < MIN_VIEWS:
        raise JcorError(
            f"camera {name}: only {int(used.sum())} usable board views (need ≥ {MIN_VIEWS} "
            f"with ≥ {MIN_VIEW_POINTS} corners not on one line); record more views"
        )
    idx = np.flatnonzero(used)
    obj_list, img_list = [], []
    for f in idx:
        ok = np.isfinite(obs[f]).all(axis=1)
        obj_list.append(pts[ok].astype(np.float32))
        img_list.append(obs[f][ok].astype(np.float32).reshape(-1, 1, 2))
    flags = 0
    if model is DistortionModel.RATIONAL:
        flags |= cv2.CALIB_RATIONAL_MODEL
    if fix_k3:
        flags |= cv2.CALIB_FIX_K3
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-12)
    w, h = (int(v) for v in size)
    if any(len(o) < 4 for o in obj_list):
        raise JcorError(f"camera {name}: a view has fewer than 4 corners")
    rms, K, dist, rvecs, tvecs = cv2.calibrateCamera(
        obj_list, img_list, (w, h), None, None, flags=flags, criteria=crit
    )
    dist = np.asarray(dist, np.float64).ravel()[: model.n_coeffs]
    camera = Camera(name=name, size=(w, h), K=K, dist=dist, model=model)
    poses: list[RigidTransform | None] = [None] * obs.shape[0]
    per_view = np.full(obs.shape[0], np.nan)
    for k, f in enumerate(idx):
        T = RigidTransform.from_rvec(np.ravel(rvecs[k]), np.ravel(tvecs[k]))
        poses[f] = T
        proj, _ = cv2.projectPoints(obj_list[k].astype(np.float64), rvecs[k], tvecs[k], K, dist)
        e = proj.reshape(-1, 2) - img_list[k].reshape(-1, 2)
        per_view[f] = float(np.sqrt(np.mean(np.sum(e**2, axis=1))))
    log.info("camera %s: intrinsics from %d views, RMS %.3f px", name, len(idx), rms)
    return IntrinsicsResult(
        camera=camera,
        rms_px=float(rms),
        used=used,
        cam_from_board=tuple(poses),
        per_view_rms_px=per_view,
    )
