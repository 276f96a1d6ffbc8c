"""C3D trajectories: the POINT data of a C3D file as a :class:`recon.trajectory.Trajectory`.

The bytes are parsed and written by :mod:`recon.formats.c3d_format`, jcor's own C3D reader
and writer (pure Python and NumPy; why, and what it checks, is said there). This module maps
them to a trajectory in mm:

- labels from ``POINT:LABELS`` (``LABELS2``, ... beyond 255 points), with subject prefixes
  (``Matt:C7``) stripped unless ``keep_prefix``; points that ``POINT:ANGLES``, ``FORCES``,
  ``MOMENTS``, ``POWERS`` (and the other groups of ``POINT:TYPE_GROUPS``) list are model
  outputs in degrees, newtons and watts, not marker positions, and are left out;
- ``POINT:UNITS`` converted to mm (a file without it is taken to be in mm);
- residuals in mm (the point unit, scaled with the positions), NaN in gaps; a file whose
  valid residuals are all 0 (one that records none) reads with ``residuals=None``;
- ``filled``: in a marker whose samples record positive residuals, the valid samples with
  residual 0 ("none recorded") are gap-filled ones, as jcor and Vicon Nexus write them;
  they read as ``filled`` with NaN residuals (``filled`` is None when there are none);
- ``camera_mask``: each sample's 7-bit camera mask (bit c: camera c + 1 of the file
  contributed), and ``n_cameras``, the number of bits set (both ``None`` when every mask is
  empty).

On writing, residuals are stored in steps of ``|POINT:SCALE|`` chosen so that the largest
residual is 255 steps, unless that leaves the median residual fewer than 8 steps (a few
outliers far beyond the rest): then the step is the median / 8 and the residuals beyond
255 steps are clipped there, with a warning (:func:`residual_scale`). Residuals up to 255
steps come back within half a step; a positive residual is at least one step, never the 0
that means "none recorded". The camera mask is ``camera_mask``'s first 7 bits (cameras 1 to
7, all that C3D can name; samples seen by later cameras are counted in a warning, and those
seen by none of cameras 1 to 7 read back with 0 cameras); a trajectory with only
``n_cameras`` gets that many low bits (7 for more than 7 cameras), so that the count reads
back. Gaps get residual -1.
"""

from __future__ import annotations

import logging
import pathlib
from collections.abc import Sequence

import numpy as np

from jcor import __version__
from jcor.errors import InputFileError
from jcor.fileio import write_bytes_atomic
from recon.formats.c3d_format import (
    MASK_CAMERAS,
    RESIDUAL_STEPS,
    encode_c3d_points,
    read_c3d_points,
)
from recon.formats.reading import existing_file, make_trajectory, trajectory_only
from recon.formats.units import mm_per_unit, unit_key
from recon.formats.writing import check_writable
from recon.trajectory import Trajectory

logger = logging.getLogger(__name__)

#: The software named in the MANUFACTURER group of the files jcor writes.
SOFTWARE = "jcor"

__all__ = [
    "MASK_CAMERAS",
    "RESIDUAL_STEPS",
    "read_c3d",
    "read_c3d_with_units",
    "residual_codes",
    "residual_scale",
    "write_c3d",
]


def read_c3d_with_units(
    path: str | pathlib.Path,
    *,
    markers: Sequence[str] | None = None,
    expect_units: str = "mm",
    convert_units: bool = False,
    keep_prefix: bool = False,
) -> tuple[Trajectory, str]:
    """Read the marker positions of a C3D file into a trajectory in mm, and the file's unit.

    Parameters
    ----------
    path : path
        The C3D file (any processor format, integer or float storage).
    markers : sequence of str, optional
        Markers to return, in this order (all of the file's when None).
    expect_units : {"mm", "cm", "m"}
        Length unit ``POINT:UNITS`` must declare, unless ``convert_units``.
    convert_units : bool
        Accept other declared units and convert them to mm.
    keep_prefix : bool
        Keep subject prefixes in the labels (``Matt:C7``) instead of stripping them.

    Returns
    -------
    (Trajectory, str)
        The trajectory in mm, and the unit ``POINT:UNITS`` declares (``"mm"``, ``"cm"`` or
        ``"m"``; ``"mm"`` without it).

    Raises
    ------
    InputFileError
        Unreadable, damaged or truncated file, unit mismatch, bad rate, no points.
    MissingMarkerError
        Requested markers absent from the file.
    """
    path = existing_file(path)
    points = read_c3d_points(path)
    keep = ~points.model_outputs
    if not keep.any():
        raise InputFileError(
            f"{path}: the C3D file holds no marker positions, only model outputs (angles, "
            "forces, moments, powers)"
        )
    if not keep.all():
        logger.info(
            "%s: %d model outputs (POINT:ANGLES, FORCES, ...) left out: they are not positions",
            path,
            int((~keep).sum()),
        )
    if points.units is None:
        logger.warning("%s: no POINT:UNITS parameter; assuming mm", path)
        units = "mm"
    else:
        units = points.units
    scale = mm_per_unit(units, path, expect_units=expect_units, convert_units=convert_units)
    index = np.flatnonzero(keep)
    with np.errstate(over="ignore"):  # a value beyond float64 is refused as infinite below
        positions = points.positions[:, index] * scale
        residuals = points.residuals[:, index] * scale
    if not np.any(residuals[~np.isnan(residuals)]):
        residuals = None
    masks = points.camera_masks[:, index]
    n_cameras = camera_mask = None
    if masks.any():
        camera_mask = masks.astype(np.int64)
        n_cameras = sum((masks >> bit) & 1 for bit in range(MASK_CAMERAS)).astype(np.int64)
    # the rate is stored as float32: take the shortest decimal that it stands for (59.94)
    rate_hz = float(str(np.float32(points.rate_hz)))
    traj = make_trajectory(
        path,
        [points.labels[i] for i in index],
        positions,
        rate_hz=rate_hz,
        first_frame=points.first_frame,
        residuals=residuals,
        n_cameras=n_cameras,
        camera_mask=camera_mask,
        requested=markers,
        keep_prefix=keep_prefix,
        locations=[f"point {i + 1} of POINT:LABELS" for i in index],
    )
    return _mark_filled(traj), unit_key(units)


def _mark_filled(traj: Trajectory) -> Trajectory:
    """Flag as filled the valid samples with residual 0 of markers whose other samples have
    positive residuals: the file records residuals, and 0 is "none recorded", which is what
    gap filling leaves (jcor, Vicon Nexus). A marker with no positive residual anywhere (a
    virtual marker, or a file that records none) is not flagged. Where the file gives the
    cameras, a filled sample must have none (a measured sample whose residual rounded to 0
    still names its cameras). Their residuals read NaN."""
    if traj.residuals is None:
        return traj
    recorded = (traj.residuals > 0).any(axis=0)  # NaN compares False
    filled = traj.valid & (traj.residuals == 0) & recorded[None, :]
    if traj.camera_mask is not None:
        filled &= traj.camera_mask == 0
    if not filled.any():
        return traj
    return traj.replace(residuals=np.where(filled, np.nan, traj.residuals), filled=filled)


#: Steps the median positive residual is given at least: the step is the largest residual /
#: 255 unless that leaves the median fewer steps, when a few large residuals (outliers)
#: would round the rest coarsely; then the step is the median / this, and residuals beyond
#: 255 steps (about 32 times the median) are clipped there.
MEDIAN_STEPS = 8


def residual_scale(residuals: np.ndarray | None) -> float:
    """``|POINT:SCALE|``: the residual step, so that the residuals that matter fit 255 steps.

    The step is the largest positive residual / 255, so that every residual comes back
    within half a step, unless that step leaves the median positive residual fewer than
    :data:`MEDIAN_STEPS` steps: then the step is the median / :data:`MEDIAN_STEPS`, and the
    residuals beyond 255 steps (outliers beyond about 32 times the median) are written as
    255 steps (clipped; :func:`write_c3d` logs a warning). The median moves little with a
    few outliers, however many of them (up to half the residuals), so the residuals up to
    the clip always come back within half a step, and that step is at most 1/8 of the
    median.
    """
    if residuals is None:
        return 1.0
    positive = residuals[np.isfinite(residuals) & (residuals > 0)]
    if not positive.size:
        return 1.0
    largest = float(positive.max())
    median = float(np.median(positive))
    reach = min(largest, RESIDUAL_STEPS * median / MEDIAN_STEPS)
    # float32 as stored; nudged up so that reach / step <= 255 holds after rounding
    return float(np.float32(max(reach / RESIDUAL_STEPS * (1 + 1e-6), 1e-12)))


def residual_codes(residuals: np.ndarray, step: float) -> np.ndarray:
    """The 8-bit residual field of each sample: residual / step rounded, clipped at 255 steps.

    A positive residual is at least 1 step (0 means "none recorded" in C3D); NaN is 0.
    """
    r = np.nan_to_num(residuals, nan=0.0)
    counts = np.minimum(np.round(r / step), RESIDUAL_STEPS)
    counts[(r > 0) & (counts < 1)] = 1
    return counts.astype(np.int64)


def write_c3d(path: str | pathlib.Path, traj: Trajectory) -> pathlib.Path:
    """Write ``traj`` as a C3D file (float32 points in mm, residuals in mm), atomically.

    Gaps are written as the C3D gap convention (residual -1). Residuals must be >= 0. The
    camera mask holds cameras 1 to 7 (see the module); later cameras are left out. The
    first frame is ``traj.first_frame`` (>= 1).

    Residuals are stored as :func:`residual_scale` and :func:`residual_codes` say: within
    half a step, outliers clipped at 255 steps (logged as a warning naming ``path``, how many
    were clipped, the clip value and the largest residual), and none of them 0. Samples
    seen by cameras beyond the 7th are logged as a warning too.

    Raises
    ------
    UnwritableError
        For what a C3D file cannot hold (see :func:`recon.formats.writing.check_writable`):
        negative residuals, a first frame below 1, labels that are not
        ASCII or longer than 255 characters, more labels than the parameter section holds.
    """
    path = pathlib.Path(path)
    check_writable(traj, path)
    step = residual_scale(traj.residuals)
    codes = np.zeros((traj.n_frames, traj.n_markers), dtype=np.int64)
    if traj.residuals is not None:
        codes = residual_codes(traj.residuals, step)
        _warn_clipped(path, traj.residuals, step)
    full = (1 << MASK_CAMERAS) - 1
    if traj.camera_mask is not None:
        _warn_cameras_beyond(path, traj.camera_mask, full)
        codes |= (traj.camera_mask & full) << 8
    elif traj.n_cameras is not None:
        codes |= ((1 << np.minimum(traj.n_cameras, MASK_CAMERAS)) - 1) << 8
    codes[~traj.valid] = -1
    data = encode_c3d_points(
        labels=list(traj.markers),
        positions=np.nan_to_num(traj.positions, nan=0.0),
        codes=codes,
        residual_step=step,
        rate_hz=traj.rate_hz,
        first_frame=traj.first_frame,
        units="mm",
        software=SOFTWARE,
        version=__version__,
    )
    return write_bytes_atomic(path, data)


def _warn_clipped(path: pathlib.Path, residuals: np.ndarray, step: float) -> None:
    """Log the residuals written as 255 steps that lie more than half a step beyond them."""
    with np.errstate(invalid="ignore"):
        clipped = np.round(np.nan_to_num(residuals, nan=0.0) / step) > RESIDUAL_STEPS
    if clipped.any():
        logger.warning(
            "%s: %d of %d residuals are beyond %.4g mm (255 steps of %.4g mm, set by the median "
            "residual %.4g mm) and are written as %.4g mm; the largest was %.4g mm",
            path,
            int(clipped.sum()),
            int(np.isfinite(residuals).sum()),
            RESIDUAL_STEPS * np.float32(step),
            np.float32(step),
            MEDIAN_STEPS * np.float32(step),
            RESIDUAL_STEPS * np.float32(step),
            float(np.nanmax(residuals)),
        )


def _warn_cameras_beyond(path: pathlib.Path, camera_mask: np.ndarray, full: int) -> None:
    """Log the samples seen by cameras beyond the 7th, which a C3D camera mask cannot name."""
    beyond = (camera_mask >> MASK_CAMERAS) != 0
    if beyond.any():
        empty = beyond & ((camera_mask & full) == 0)
        logger.warning(
            "%s: %d samples were seen by cameras beyond the 7th, which a C3D camera mask cannot "
            "name; their masks keep cameras 1 to 7 only (%d of them then name no camera and "
            "read back seen by 0 cameras)",
            path,
            int(beyond.sum()),
            int(empty.sum()),
        )


read_c3d = trajectory_only(read_c3d_with_units)
