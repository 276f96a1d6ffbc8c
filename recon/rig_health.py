"""Whether the rig still fits the footage: each camera's reprojection residual in this capture
against what its calibration promised.

A camera moved or turned since the calibration, or one exposing at other instants than the
rig says, still takes part in matching (its blobs fall within the matching tolerances), but
its views no longer agree with the others': its reprojection residual over the points that
three or more cameras saw (each triangulated from the other cameras) rises from what the
calibration reached (the rig file's ``[metadata.camera_rms_px]``) to tenths of a pixel or
more; the other cameras' rise less, through the points that camera helped triangulate.
:func:`camera_residuals_px` measures it; :func:`rig_health_warnings` says which cameras are
off and what to do.

Shapes: per frame, per camera, ``(n, 2)`` undistorted normalised blob coordinates, the ones the
frame's :class:`recon.match.FramePoints` index.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from calib.camera import Camera
from recon.match import FramePoints

__all__ = ["CameraResidual", "camera_residuals_px", "rig_health_warnings"]

MIN_VIEWS = 3  # a two-view point's residual is shared by its two cameras: it names neither
MIN_POINTS = 20  # observations a camera needs for its residual to be judged
WARN_FACTOR = 3.0  # a camera is off beyond this many times its calibration residual ...
WARN_MARGIN_PX = 0.2  # ... and this much above it
STANDOUT = 1.5  # the worst camera alone is named when its residual is this many times the next


@dataclass(frozen=True)
class CameraResidual:
    """A camera's reprojection RMS (px) over its views of points seen by three or more
    cameras, and how many views that is."""

    rms_px: float
    n: int


def camera_residuals_px(
    frames: Sequence[FramePoints],
    undistorted: Sequence[Sequence[np.ndarray]],
    cameras: Sequence[Camera],
) -> list[CameraResidual]:
    """Per camera, its leave-one-out reprojection RMS (px) over the points that at least
    :data:`MIN_VIEWS` cameras saw, over the whole capture: each point triangulated from the
    other cameras' views only, then projected into this one. A camera that moved shows its
    own error this way; in a residual against all views together it would spread into the
    others' through the triangulation.

    Parameters
    ----------
    frames : sequence (T) of FramePoints
    undistorted : sequence (T) of sequence (C) of (n, 2) float
        The normalised blob coordinates each frame's ``blob_index`` refers to.
    cameras : sequence (C) of Camera
    """
    from calib.triangulate import ViewGeometry, triangulate_dlt

    C = len(cameras)
    columns = []
    for fp, und in zip(frames, undistorted, strict=True):
        if len(fp) == 0:
            continue
        sel = fp.n_views >= MIN_VIEWS
        if not sel.any():
            continue
        idx = fp.blob_index[sel]
        obs = np.full((C, len(idx), 2), np.nan)
        for c in range(C):
            ok = idx[:, c] >= 0
            obs[c, ok] = np.asarray(und[c])[idx[ok, c]]
        columns.append(obs)
    if not columns:
        return [CameraResidual(float("nan"), 0) for _ in range(C)]
    obs = np.concatenate(columns, axis=1)  # (C, N, 2)
    geo = ViewGeometry.from_cameras(cameras)
    out = []
    for c in range(C):
        seen = np.isfinite(obs[c]).all(axis=1)
        if not seen.any():
            out.append(CameraResidual(float("nan"), 0))
            continue
        others = obs[:, seen].copy()
        others[c] = np.nan
        X = triangulate_dlt(geo.cam_from_world, others)
        Xc = X @ geo.cam_from_world[c, :, :3].T + geo.cam_from_world[c, :, 3]
        proj = Xc[:, :2] / Xc[:, 2:3]
        e2 = np.sum((proj - obs[c, seen]) ** 2, axis=1) * geo.focal_px[c] ** 2
        good = np.isfinite(e2)
        n = int(good.sum())
        out.append(CameraResidual(float(np.sqrt(e2[good].mean())) if n else float("nan"), n))
    return out


def rig_health_warnings(
    names: Sequence[str],
    residuals: Sequence[CameraResidual],
    calibration_px: Mapping[str, float],
) -> list[str]:
    """What to say when the residuals here are well above what the calibration promised.

    A camera is off when it has at least :data:`MIN_POINTS` views and its residual exceeds
    :data:`WARN_FACTOR` × its calibration RMS and that RMS + :data:`WARN_MARGIN_PX` (without
    a calibration figure, the median residual of the other cameras stands in). One moved
    camera raises the others' residuals too, less: when the worst camera's excess is at least
    :data:`STANDOUT` × the next one's, it alone is named; otherwise every camera that is off.
    """
    known = {
        n: r.rms_px
        for n, r in zip(names, residuals, strict=True)
        if r.n >= MIN_POINTS and np.isfinite(r.rms_px)
    }
    off = {}
    for name, rms in known.items():
        promised = calibration_px.get(name)
        what = "at calibration"
        if promised is None:
            others = [v for k, v in known.items() if k != name]
            if not others:
                continue
            promised, what = float(np.median(others)), "the other cameras' median"
        if rms > WARN_FACTOR * promised and rms > promised + WARN_MARGIN_PX:
            off[name] = (rms, promised, what, rms / max(promised, 1e-9))
    if not off:
        return []
    ranked = sorted(off, key=lambda n: off[n][0], reverse=True)
    advice = (
        "the camera may have moved or turned since the calibration, or expose at other "
        "instants than the rig says: recalibrate, or measure the time offsets (jcor sync)"
    )
    if len(ranked) == 1 or off[ranked[0]][0] >= STANDOUT * off[ranked[1]][0]:
        name = ranked[0]
        rms, promised, what, _ = off[name]
        rest = [known[n] for n in known if n != name]
        follow = (
            f" (the other cameras' {min(rest):.2f}-{max(rest):.2f} px follow from it)"
            if len(ranked) > 1 and rest
            else ""
        )
        return [
            f"camera {name}: reprojection residual {rms:.2f} px in this capture against "
            f"{promised:.2f} px {what}{follow}; {advice}"
        ]
    listed = ", ".join(f"{n} {off[n][0]:.2f} px ({off[n][1]:.2f} {off[n][2]})" for n in ranked)
    return [
        f"cameras {', '.join(ranked)}: reprojection residuals in this capture well above the "
        f"calibration's ({listed}); the rig no longer fits this capture: cameras may have "
        "moved or turned since the calibration, or expose at other instants than the rig "
        "says: recalibrate, or measure the time offsets (jcor sync)"
    ]
