"""The world frame of a calibrated rig.

- ``first-camera``: the reference camera's frame (OpenCV axes), no up axis.
- ``board``: a board lying on the floor in one frame of the capture. The origin is the board's
  first corner, x runs along its rows, and the up axis (Y or Z, the user's choice) is the
  board's normal on the side where the cameras are.
- ``wand``: a static wand or L-frame (non-collinear) in one frame, in the wand file's own
  coordinates, with the same rule for up: the wand's z axis, turned towards the cameras.
"""

from __future__ import annotations

import numpy as np

from calib.rig import UpAxis, WorldFrame
from calib.transform import RigidTransform
from jcor.errors import JcorError


def choose_origin_frame(counts: np.ndarray, poses: np.ndarray, frame: int | None) -> int:
    """The frame whose target pose defines the world: ``frame``, or the most-seen one.

    Parameters
    ----------
    counts : (F,) int
        Observations per frame (all cameras).
    poses : (F, 4, 4) float
        ``ref_from_target``; NaN where unknown.
    """
    valid = np.isfinite(poses).all(axis=(1, 2))
    if frame is not None:
        if not 0 <= frame < poses.shape[0] or not valid[frame]:
            raise JcorError(
                f"origin frame {frame}: the target was not located in that frame "
                f"(frames with a pose: {np.flatnonzero(valid)[:10].tolist()}...)"
            )
        return int(frame)
    if not valid.any():
        raise JcorError("no frame with a located target to put the world origin on")
    return int(np.argmax(np.where(valid, counts, -1)))


def world_from_ref(
    origin: WorldFrame,
    up: UpAxis,
    ref_from_target: np.ndarray | None = None,
    camera_centres_ref: np.ndarray | None = None,
) -> RigidTransform:
    """The transform taking the reference camera's frame to the world frame.

    Parameters
    ----------
    origin : WorldFrame
    up : UpAxis
        Y or Z for a target origin (ignored for ``first-camera``).
    ref_from_target : (4, 4) float
        The target pose in the origin frame (for ``board`` / ``wand``).
    camera_centres_ref : (C, 3) float
        Camera centres in the reference frame (to turn the up axis towards them).
    """
    origin = WorldFrame(origin)
    if origin is WorldFrame.FIRST_CAMERA:
        return RigidTransform.identity()
    if ref_from_target is None or camera_centres_ref is None:
        raise ValueError(f"world_from_ref: origin {origin.value} needs a target pose")
    up = UpAxis(up)
    if up is UpAxis.NONE:
        up = UpAxis.Z
    T = np.asarray(ref_from_target, dtype=np.float64)
    R, t = T[:3, :3], T[:3, 3]
    ex, normal = R[:, 0], R[:, 2]
    if np.dot(np.mean(camera_centres_ref, axis=0) - t, normal) < 0:
        normal = -normal
    if up is UpAxis.Z:
        ez = normal
        ey = np.cross(ez, ex)
        cols = np.stack([ex, ey, ez], axis=1)
    else:
        ey = normal
        ez = np.cross(ex, ey)
        cols = np.stack([ex, ey, ez], axis=1)
    return RigidTransform(cols, t).inverse()


#: The triangulated markers of a static target must fit its geometry to this RMS, mm.
STATIC_TARGET_MAX_RMS_MM = 3.0


def locate_static_target(
    cameras, target, pixels, *, max_rms_mm: float = STATIC_TARGET_MAX_RMS_MM
) -> RigidTransform:
    """Pose of a static wand or L-frame from one labelled view per camera.

    Parameters
    ----------
    cameras : sequence (C) of calib.camera.Camera
        The calibrated rig.
    target : calib.wand.Wand
        A non-collinear target (its own frame defines the world axes).
    pixels : (C, M, 2) float
        Labelled marker pixels per camera, NaN where not seen.
    max_rms_mm : float
        How closely the triangulated markers must fit the target's geometry.

    Returns
    -------
    RigidTransform
        ``world_from_target`` in the rig's current world frame.

    Raises
    ------
    JcorError
        When the target is collinear, a marker is seen by fewer than two cameras, or the
        triangulated markers do not fit the target's geometry (more than ``max_rms_mm`` RMS).
    """
    from calib.transform import fit_similarity
    from calib.triangulate import triangulate_pixels
    from jcor.shapes import check_shape

    if target.collinear:
        raise JcorError(
            f"static target {target.name}: a collinear wand cannot fix the world's orientation; "
            "use an L-frame or a T-wand"
        )
    px = check_shape("pixels", pixels, (len(cameras), target.n_markers, 2))
    X = triangulate_pixels(cameras, px)
    missing = [n for n, x in zip(target.marker_names, X, strict=True) if not np.isfinite(x).all()]
    if missing:
        raise JcorError(
            f"static target {target.name}: marker(s) {', '.join(missing)} seen by fewer than two "
            "cameras; make sure the whole target is in view of at least two cameras"
        )
    _, T = fit_similarity(target.points, X, with_scale=False)
    rms = float(np.sqrt(np.mean(np.sum((T.apply(target.points) - X) ** 2, axis=1))))
    if rms > max_rms_mm:
        raise JcorError(
            f"static target {target.name}: the triangulated markers fit its geometry only to "
            f"{rms:.1f} mm RMS; check the target file, or that only its markers are in view"
        )
    return T


def reframe(rig, world_from_target: RigidTransform, origin: WorldFrame, up: UpAxis):
    """The rig moved into the frame defined by a target pose in its current world.

    The new origin is the target's origin, x its x axis, and the up axis (Y or Z) its z axis
    turned towards the cameras (see :func:`world_from_ref`).
    """
    from dataclasses import replace

    centres = np.array([c.center_world for c in rig.cameras])
    new_from_old = world_from_ref(origin, up, world_from_target.matrix, centres)
    old_from_new = new_from_old.inverse()
    cams = tuple(replace(c, cam_from_world=c.cam_from_world @ old_from_new) for c in rig.cameras)
    up = UpAxis(up) if UpAxis(up) is not UpAxis.NONE else UpAxis.Z
    meta = replace(rig.metadata, world_frame=WorldFrame(origin), up_axis=up)
    return replace(rig, cameras=cams, metadata=meta)
