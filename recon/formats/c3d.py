"""C3D files through ezc3d: labels, rate, units and residuals of the POINT section.

C3D keeps a fourth value per point sample: the residual (here: the reconstruction's
per-sample quality, e.g. reprojection RMS in px), with -1 meaning "no point" (a gap). Points
are stored as float32. Residuals are stored as an 8-bit count of ``|POINT:SCALE|``; the
writer picks the scale so that the largest residual fits (255 steps), so residuals round-trip
to within half a step. The number of contributing cameras (``Trajectory.n_cameras``) is
written as that many low bits of the 7-bit C3D camera mask (so at most 7), and read back as
the number of bits set.
"""

from __future__ import annotations

import logging
import pathlib
from collections.abc import Sequence

import numpy as np

from jcor.errors import InputFileError
from jcor.fileio import atomic_path
from recon.formats.c3d_structure import check_c3d_structure
from recon.formats.reading import existing_file, make_trajectory
from recon.formats.units import mm_per_unit
from recon.trajectory import Trajectory

logger = logging.getLogger(__name__)

#: Residual steps of the 8-bit C3D residual field.
RESIDUAL_STEPS = 255
#: Cameras the C3D camera mask can name.
MASK_CAMERAS = 7


def _ezc3d():
    try:
        import ezc3d
    except ImportError:  # pragma: no cover - ezc3d is a dependency
        raise InputFileError("reading and writing C3D needs ezc3d: pip install ezc3d") from None
    return ezc3d


def _labels(point_params: dict, n_points: int) -> list[str]:
    labels = list(point_params["LABELS"]["value"])
    extra = 2
    while len(labels) < n_points and f"LABELS{extra}" in point_params:
        labels += list(point_params[f"LABELS{extra}"]["value"])
        extra += 1
    return [label.strip() for label in labels[:n_points]]


def read_c3d(
    path: str | pathlib.Path,
    *,
    markers: Sequence[str] | None = None,
    expect_units: str = "mm",
    convert_units: bool = False,
) -> Trajectory:
    """Read the points of a C3D file into a trajectory in mm.

    Samples with a negative residual (the C3D gap convention) are gaps. Residuals are kept;
    when every valid sample has residual 0 (a file that records none), ``residuals`` is None.
    ``POINT:UNITS`` must be ``expect_units`` unless ``convert_units``; a file without it is
    taken to be in mm.

    Raises
    ------
    InputFileError
        Unreadable or truncated file, unit mismatch, bad rate, no points.
    MissingMarkerError
        Requested markers absent from the file.
    """
    path = existing_file(path)
    expected_frames = check_c3d_structure(path).n_frames
    ezc3d = _ezc3d()
    try:
        c3d = ezc3d.c3d(str(path), extract_forceplat_data=False)
    except (RuntimeError, OSError, ValueError, IndexError) as exc:
        raise InputFileError(f"{path}: not a readable C3D file, or truncated ({exc})") from None
    header = c3d["header"]["points"]
    point_params = c3d["parameters"]["POINT"]
    points = np.asarray(c3d["data"]["points"], dtype=np.float64)  # (4, M, T)
    n_points = points.shape[1]
    if n_points and expected_frames is not None and points.shape[2] != expected_frames:
        raise InputFileError(
            f"{path}: truncated: the header announces {expected_frames} frames but "
            f"{points.shape[2]} were read"
        )
    if n_points == 0:
        raise InputFileError(f"{path}: the C3D file holds no 3D points")
    labels = _labels(point_params, n_points)
    if len(labels) != n_points:
        raise InputFileError(
            f"{path}: POINT:LABELS names {len(labels)} points but the file holds {n_points}"
        )
    rate_hz = float(header["frame_rate"])
    if "RATE" in point_params and len(point_params["RATE"]["value"]):
        rate_hz = float(point_params["RATE"]["value"][0])
    # the rate is stored as float32: take the shortest decimal that it stands for (59.94)
    rate_hz = float(str(np.float32(rate_hz)))
    if "UNITS" in point_params and len(point_params["UNITS"]["value"]):
        units = str(point_params["UNITS"]["value"][0])
    else:
        logger.warning("%s: no POINT:UNITS parameter; assuming mm", path)
        units = "mm"
    scale = mm_per_unit(units, path, expect_units=expect_units, convert_units=convert_units)
    positions = points[:3].transpose(2, 1, 0) * scale
    residuals = np.asarray(c3d["data"]["meta_points"]["residuals"], dtype=np.float64)[0].T
    gap = residuals < 0
    positions[gap] = np.nan
    residuals[gap | np.isnan(positions[..., 0])] = np.nan
    if not np.any(residuals[~np.isnan(residuals)]):
        residuals = None
    masks = np.asarray(c3d["data"]["meta_points"]["camera_masks"], dtype=bool)  # (7, M, T)
    n_cameras = masks.sum(axis=0).T.astype(np.int64) if masks.any() else None
    return make_trajectory(
        path,
        labels,
        positions,
        rate_hz=rate_hz,
        first_frame=int(header["first_frame"]) + 1,
        residuals=residuals,
        n_cameras=n_cameras,
        requested=markers,
    )


def residual_scale(residuals: np.ndarray | None) -> float:
    """``|POINT:SCALE|``: the residual step, so that the largest residual fits in 255 steps."""
    if residuals is None or not np.isfinite(residuals).any():
        return 1.0
    largest = float(np.nanmax(residuals))
    if largest <= 0:
        return 1.0
    # float32 as stored; nudged up so that largest / step <= 255 holds after rounding
    return float(np.float32(max(largest / RESIDUAL_STEPS * (1 + 1e-6), 1e-6)))


def write_c3d(path: str | pathlib.Path, traj: Trajectory) -> pathlib.Path:
    """Write ``traj`` as a C3D file (float32 points in mm, residuals), atomically.

    Gaps are written as the C3D gap convention (residual -1). Residuals must be >= 0, and
    ``n_cameras`` at most 7 (the C3D camera mask has 7 bits).
    """
    path = pathlib.Path(path)
    if traj.residuals is not None and (traj.residuals < 0).any():
        raise ValueError("residuals: C3D residuals must be >= 0 (negative means a gap)")
    if traj.n_cameras is not None and (traj.n_cameras > MASK_CAMERAS).any():
        raise ValueError(
            f"n_cameras: the C3D camera mask holds at most {MASK_CAMERAS} cameras, got "
            f"{int(traj.n_cameras.max())}"
        )
    ezc3d = _ezc3d()
    n_frames, n_markers = traj.n_frames, traj.n_markers
    c3d = ezc3d.c3d()
    step = residual_scale(traj.residuals)
    point_params = c3d["parameters"]["POINT"]
    point_params["RATE"]["value"] = [traj.rate_hz]
    point_params["LABELS"]["value"] = list(traj.markers)
    point_params["DESCRIPTIONS"]["value"] = [""] * n_markers
    point_params["UNITS"]["value"] = ["mm"]
    point_params["SCALE"]["value"] = [-step]  # negative: float storage
    c3d["header"]["points"]["first_frame"] = traj.first_frame - 1

    points = np.ones((4, n_markers, n_frames))
    points[:3] = traj.positions.transpose(2, 1, 0)
    gap = ~traj.valid  # (T, M)
    if traj.residuals is None:
        residuals = np.zeros((n_frames, n_markers))
    else:
        # ezc3d truncates residual / step to an integer; write the centre of the nearest step
        counts = np.round(np.nan_to_num(traj.residuals, nan=0.0) / step)
        residuals = (np.minimum(counts, RESIDUAL_STEPS) + 0.5) * step
    residuals[gap] = -1.0
    c3d["data"]["points"] = points
    masks = np.zeros((MASK_CAMERAS, n_markers, n_frames), dtype=bool)
    if traj.n_cameras is not None:
        masks = np.arange(MASK_CAMERAS)[:, None, None] < traj.n_cameras.T[None]
    c3d["data"]["meta_points"] = {"residuals": residuals.T[np.newaxis], "camera_masks": masks}
    with atomic_path(path) as tmp:
        c3d.write(str(tmp))
    return path
