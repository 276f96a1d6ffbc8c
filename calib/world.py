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
