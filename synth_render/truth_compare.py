"""Comparing each stage of the chain with the synthetic truth.

- :func:`align_rigs` and :func:`calibration_errors` (with :class:`RigAlignment` and
  :class:`CameraError`): the calibrated rig against the true one, per camera pose error (deg,
  mm) and focal-length error (%), after the calibration's own choice of world frame is
  aligned away (the scale error is reported, not aligned). They are :mod:`calib.compare`'s,
  re-exported here; they compare any two calibrations of the same cameras.
- :func:`marker_errors`: reconstructed 3D markers against the true tracks.
- :func:`centre_errors`: estimated joint-centre tracks against the true ones, in {w}.

Shapes: ``(T, M, 3)`` marker tracks; ``(T, 4, 3)`` joint centres (TIP, DIP, PIP, MCP).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from calib.compare import CameraError, RigAlignment, align_rigs, calibration_errors
from jcor.shapes import check_shape

__all__ = [
    "CameraError",
    "MarkerError",
    "RigAlignment",
    "align_rigs",
    "calibration_errors",
    "centre_errors",
    "marker_errors",
]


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
