"""Comparing each stage of the chain with the synthetic truth.

- :func:`align_rigs`: the rigid transform (and, separately, the scale) that best maps a
  calibrated rig's world frame onto the true one, from the camera centres and points along
  their optical axes. A calibration is free to choose its own world frame, so errors are
  compared after aligning that gauge away (and the scale error is reported, not aligned).
- :func:`calibration_errors`: per camera, pose error (deg, mm) and focal-length error (%).
- :func:`marker_errors`: reconstructed 3D markers against the true tracks.
- :func:`centre_errors`: estimated joint-centre tracks against the true ones, in {w}.

Shapes: ``(T, M, 3)`` marker tracks; ``(T, 4, 3)`` joint centres (TIP, DIP, PIP, MCP).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from calib.rig import Rig
from calib.transform import RigidTransform, fit_similarity, rotation_angle_deg
from jcor.shapes import check_shape

AXIS_POINT_MM = 500.0  # how far along each optical axis the second alignment point lies


@dataclass(frozen=True)
class RigAlignment:
    """``true_from_est`` maps the calibrated world into the true one (rigid, from the camera
    centres and points along the optical axes); ``scale`` is the similarity fit's scale of the
    camera centres alone (1 for a perfect scale)."""

    true_from_est: RigidTransform
    scale: float


def _anchor_points(rig: Rig) -> np.ndarray:
    pts = []
    for cam in rig.cameras:
        world_from_cam = cam.cam_from_world.inverse()
        pts.append(world_from_cam.apply(np.zeros(3)))
        pts.append(world_from_cam.apply(np.array([0.0, 0.0, AXIS_POINT_MM])))
    return np.array(pts)


def align_rigs(estimated: Rig, true: Rig) -> RigAlignment:
    """Align ``estimated``'s world frame to ``true``'s (cameras matched by name)."""
    est = Rig(cameras=tuple(estimated.camera(n) for n in true.names), metadata=estimated.metadata)
    src, dst = _anchor_points(est), _anchor_points(true)
    _, rigid = fit_similarity(src, dst, with_scale=False)
    scale, _ = fit_similarity(src[::2], dst[::2], with_scale=True)  # the camera centres
    return RigAlignment(rigid, scale)


@dataclass(frozen=True)
class CameraError:
    name: str
    rotation_deg: float
    position_mm: float
    focal_pct: float


def calibration_errors(estimated: Rig, true: Rig, alignment: RigAlignment) -> list[CameraError]:
    """Pose and focal-length errors of each camera after the gauge alignment."""
    est_from_true = alignment.true_from_est.inverse()
    out = []
    for true_cam in true.cameras:
        cam = estimated.camera(true_cam.name)
        cam_from_true = cam.cam_from_world @ est_from_true
        pos = np.linalg.norm(
            cam_from_true.inverse().translation - true_cam.cam_from_world.inverse().translation
        )
        f_est = (cam.K[0, 0] + cam.K[1, 1]) / 2
        f_true = (true_cam.K[0, 0] + true_cam.K[1, 1]) / 2
        out.append(
            CameraError(
                name=true_cam.name,
                rotation_deg=rotation_angle_deg(cam_from_true, true_cam.cam_from_world),
                position_mm=float(pos),
                focal_pct=float(100 * (f_est - f_true) / f_true),
            )
        )
    return out


@dataclass(frozen=True)
class MarkerError:
    """Per marker: RMS and max 3D error over measured samples (mm) and coverage.

    ``coverage`` is the fraction of frames with a position (measured or filled);
    ``measured`` the fraction seen by the cameras.
    """

    name: str
    rms_mm: float
    max_mm: float
    coverage: float
    measured: float


def marker_errors(
    names, estimated_world, true_world, alignment: RigAlignment, measured_mask=None
) -> list[MarkerError]:
    """Errors of reconstructed markers ``(T, M, 3)`` (calibrated world) against the truth.

    The error statistics use every frame that has a position; ``measured_mask`` ``(T, M)``
    (True where the sample was measured, not filled) gives the ``measured`` fraction.
    """
    est = check_shape("estimated_world", estimated_world, ("T", "M", 3))
    tru = check_shape("true_world", true_world, ("T", "M", 3))
    if est.shape != tru.shape:
        raise ValueError(f"true_world: expected shape {est.shape}, got {tru.shape}")
    mapped = alignment.true_from_est.apply(est)
    err = np.linalg.norm(mapped - tru, axis=2)
    have = np.isfinite(err)
    meas = have if measured_mask is None else np.asarray(measured_mask, dtype=bool)
    out = []
    for m, name in enumerate(names):
        e = err[have[:, m], m]
        out.append(
            MarkerError(
                name=name,
                rms_mm=float(np.sqrt(np.mean(e**2))) if e.size else float("nan"),
                max_mm=float(e.max()) if e.size else float("nan"),
                coverage=float(have[:, m].mean()),
                measured=float(meas[:, m].mean()),
            )
        )
    return out


def centre_errors(estimated_wrist, true_wrist) -> np.ndarray:
    """RMS over frames of the planar distance between estimated and true centres, mm.

    Parameters
    ----------
    estimated_wrist, true_wrist : (T, 4, 3) float
        C_0..C_3 in {w}; frames with NaN are skipped.

    Returns
    -------
    (3,) float
        DIP, PIP, MCP.
    """
    est = check_shape("estimated_wrist", estimated_wrist, ("T", 4, 3))
    tru = check_shape("true_wrist", true_wrist, ("T", 4, 3))
    d = np.linalg.norm(est[:, 1:, :2] - tru[:, 1:, :2], axis=2)
    ok = np.isfinite(d).all(axis=1)
    return np.sqrt(np.mean(d[ok] ** 2, axis=0)) if ok.any() else np.full(3, np.nan)
