"""Comparing two calibrations of the same cameras: one rig against a reference rig.

The reference is the truth of a synthetic capture, or another calibration of the same rig
(another day, another target, another tool). A calibration is free to choose its own world
frame, so the two are compared after that gauge is aligned away:

- :func:`align_rigs`: the rigid transform that best maps one rig's world frame onto the
  other's, from the camera centres and points along their optical axes, and the scale of the
  camera centres (reported, not aligned: a calibration's scale is one of its errors);
- :func:`calibration_errors`: per camera, the pose error (deg, mm) and the focal-length
  error (%) after that alignment.

Cameras are matched by name; positions are in mm.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from calib.camera import Camera
from calib.rig import Rig
from calib.transform import RigidTransform, fit_similarity, rotation_angle_deg

AXIS_POINT_MM = 500.0  # how far along each optical axis the second alignment point lies


@dataclass(frozen=True)
class RigAlignment:
    """How one rig's world frame maps onto a reference rig's.

    Attributes
    ----------
    true_from_est : RigidTransform
        Maps the compared rig's world into the reference's (rigid, fitted to the camera
        centres and to points ``AXIS_POINT_MM`` along each optical axis).
    scale : float
        The similarity fit's scale of the camera centres alone: reference distances over the
        compared rig's (1 for a perfect scale).
    """

    true_from_est: RigidTransform
    scale: float


@dataclass(frozen=True)
class CameraError:
    """One camera's error after the alignment.

    Attributes
    ----------
    name : str
    rotation_deg : float
        Angle of the rotation between the two orientations, degrees.
    position_mm : float
        Distance between the two camera centres, mm.
    focal_pct : float
        Mean of fx and fy, compared rig over reference, minus 1, in %.
    """

    name: str
    rotation_deg: float
    position_mm: float
    focal_pct: float


def _cameras(rig: Rig | Sequence[Camera]) -> Rig:
    return rig if isinstance(rig, Rig) else Rig(cameras=tuple(rig))


def _anchor_points(cameras: Sequence[Camera]) -> np.ndarray:
    """(2C, 3): each camera's centre, then a point along its optical axis, in its world."""
    pts = []
    for cam in cameras:
        world_from_cam = cam.cam_from_world.inverse()
        pts.append(world_from_cam.apply(np.zeros(3)))
        pts.append(world_from_cam.apply(np.array([0.0, 0.0, AXIS_POINT_MM])))
    return np.array(pts)


def align_rigs(estimated: Rig | Sequence[Camera], true: Rig | Sequence[Camera]) -> RigAlignment:
    """Align ``estimated``'s world frame to ``true``'s, the reference.

    Parameters
    ----------
    estimated, true : Rig or sequence of Camera
        The rig to compare and the reference; every camera of ``true`` must be in
        ``estimated`` (matched by name, in any order). Two or more cameras.

    Raises
    ------
    calib.rig.UnknownCameraError
        A camera of ``true`` that ``estimated`` does not have.
    """
    est_rig, true_rig = _cameras(estimated), _cameras(true)
    est = [est_rig.camera(n) for n in true_rig.names]
    src, dst = _anchor_points(est), _anchor_points(true_rig.cameras)
    _, rigid = fit_similarity(src, dst, with_scale=False)
    scale, _ = fit_similarity(src[::2], dst[::2], with_scale=True)  # the camera centres
    return RigAlignment(rigid, scale)


def calibration_errors(
    estimated: Rig | Sequence[Camera],
    true: Rig | Sequence[Camera],
    alignment: RigAlignment | None = None,
) -> list[CameraError]:
    """Pose and focal-length errors of each camera of ``true`` after the gauge alignment.

    Parameters
    ----------
    estimated, true : Rig or sequence of Camera
        As for :func:`align_rigs`.
    alignment : RigAlignment, optional
        ``align_rigs(estimated, true)`` when not given.

    Returns
    -------
    list of CameraError
        In the order of ``true``'s cameras.
    """
    est_rig, true_rig = _cameras(estimated), _cameras(true)
    if alignment is None:
        alignment = align_rigs(est_rig, true_rig)
    est_from_true = alignment.true_from_est.inverse()
    out = []
    for true_cam in true_rig.cameras:
        cam = est_rig.camera(true_cam.name)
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
