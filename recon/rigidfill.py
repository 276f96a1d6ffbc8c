"""Rigid-body gap filling of hand markers from the other markers rigid with them.

The rigid group is the marker set's rigid markers (:attr:`recon.markerset.MarkerSet.rigid`:
RWRA, RWRB and MCP3 in the built-in sets; MCP2 moves with the index finger's MCP flexion and
is not one of them). The group is checked on the trial itself first: a marker whose
distances to the others vary over the trial by more than ``rigid_tolerance_mm`` (after a
short moving average, which takes out the measurement noise) is left out of the group for
that trial, and a log line names it with the variation in mm.

The group's shape is learnt from the trial: the frames where all of it is measured are
aligned (a rigid fit, ``calib.transform.fit_similarity`` without scale) and averaged. For
each gap of a group marker, the other group markers measured throughout the gap decide how
it is filled:

- three or more: the shape is fitted to them (rotation and translation) in each frame and
  the missing marker is placed by the fit. The fill's error is estimated as the larger of
  the fit's RMS residual in the gap's frames and the error of the same fit on frames beside
  the gap where the marker was measured (left out, placed by the fit, and compared with its
  measurement: the RMS difference less the marker's noise, times
  :data:`recon.gapfill.PEAK_PER_RMS`);
- two: the missing marker lies on the circle of points at its known distances from those
  two; its angle about their line is not given by them, so it is interpolated across the
  gap by a least-squares cubic in time through the angles measured on both sides. The
  fill's error is estimated by cutting artificial gaps of the same length beside it,
  filling them the same way and comparing with the measured samples
  (:func:`recon.gapfill.leave_out_error`);
- fewer: the gap is left.

A gap is filled only where its estimated error is at most ``fill_tolerance_mm``; the rest
stay gaps, logged per marker with the estimate and the tolerance. Filled samples are
flagged in ``Trajectory.filled``; their residuals stay NaN.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np

from calib.transform import fit_similarities, fit_similarity
from recon.gapfill import (
    DEFAULT_FILL_TOLERANCE_MM,
    PEAK_PER_RMS,
    Gap,
    check_tolerance,
    gap_runs,
    leave_out_error,
    log_filled,
    log_unfilled,
    noise_sd_mm,
    unbroken_run,
)
from recon.markerset import MarkerSet
from recon.trajectory import Trajectory

log = logging.getLogger(__name__)

__all__ = [
    "CHECK_FRAMES",
    "DEFAULT_RIGID_TOLERANCE_MM",
    "RigidFillResult",
    "fill_gaps_rigid",
    "rigid_group",
]

#: Largest variation, mm, of a marker's distances to the other rigid markers over a trial
#: (robust range, after a moving average over :data:`SMOOTH_S`) for it to count as rigid.
DEFAULT_RIGID_TOLERANCE_MM = 1.0
#: Moving-average window, seconds, applied to the distances before their variation is taken.
SMOOTH_S = 0.1
#: Percentiles whose difference is a distance's variation (robust to a few mislabels).
VARIATION_PERCENTILES = (1.0, 99.0)
#: Frames on each side of a gap where the rigid fit is checked against the measured marker.
CHECK_FRAMES = 10
#: Frames with the angle measured, on each side of a gap, that the angle's cubic is fitted to
#: (at least the gap's length).
CONTEXT_FRAMES = 10
#: Degree of the polynomial in time fitted to the angle about the two markers' line.
ANGLE_DEGREE = 3
#: Closest two markers may be, mm, for the line through them to carry the circle fill.
MIN_SPACING_MM = 1e-6


@dataclass(frozen=True)
class RigidFillResult:
    """Attributes
    ----------
    trajectory : Trajectory
    filled : list of Gap
        Runs of frames filled, per marker, each with its estimated error (``error_mm``).
    unfilled : list of Gap
        Gaps of rigid markers left empty, each with its reason.
    group : tuple of str
        The rigid markers used for this trial (after the trial's rigidity check).
    """

    trajectory: Trajectory
    filled: list[Gap]
    unfilled: list[Gap] = field(default_factory=list)
    group: tuple[str, ...] = ()


def _rigid_fit(src: np.ndarray, dst: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Proper rotation R and translation t with ``dst ≈ src @ R.T + t``; (n, 3) inputs."""
    _, T = fit_similarity(src, dst, with_scale=False)
    return T.rotation, T.translation


def _reference_shape(P: np.ndarray, ok: np.ndarray) -> np.ndarray | None:
    """Mean shape (h, 3) over frames where all h markers are measured, or None."""
    full = np.nonzero(ok.all(axis=1))[0]
    if len(full) == 0:
        return None
    ref = P[full[0]].copy()
    src = P[full]
    for _ in range(2):
        _, R, tr = fit_similarities(src, np.broadcast_to(ref, src.shape), with_scale=False)
        ref = (np.einsum("bij,bnj->bni", R, src) + tr[:, None, :]).mean(axis=0)
    return ref


def _variation(d: np.ndarray, window: int) -> float:
    """Robust range of a distance series (measured frames only), after a moving average."""
    if len(d) < 2:
        return 0.0
    if window > 1 and len(d) >= window:
        d = np.convolve(d, np.ones(window) / window, mode="valid")
    lo, hi = np.percentile(d, VARIATION_PERCENTILES)
    return float(hi - lo)


def rigid_group(
    H: np.ndarray,
    ok: np.ndarray,
    names: list[str],
    *,
    rate_hz: float,
    tolerance_mm: float = DEFAULT_RIGID_TOLERANCE_MM,
) -> tuple[list[int], dict[str, tuple[float, float]]]:
    """The markers that stay rigid together over the trial.

    Parameters
    ----------
    H : (T, h, 3) float
        The candidate markers' positions, mm.
    ok : (T, h) bool
        Where each is measured.
    names : list of h str
    rate_hz : float
    tolerance_mm : float

    Returns
    -------
    (list of int, dict)
        Indices (into ``names``) kept, and the markers left out with the smallest and the
        largest variation of their distances to the others still in the group, mm. The
        marker that varies most against every other is left out first, until all that
        remain vary by at most ``tolerance_mm``.
    """
    h = len(names)
    window = max(1, round(SMOOTH_S * rate_hz))
    var = np.zeros((h, h))
    for i in range(h):
        for j in range(i + 1, h):
            both = ok[:, i] & ok[:, j]
            d = np.linalg.norm(H[both, i] - H[both, j], axis=-1)
            var[i, j] = var[j, i] = _variation(d, window)
    keep = list(range(h))
    dropped: dict[str, float] = {}
    while len(keep) > 1:
        # each marker's least variation against any other kept one
        score = {i: min(var[i, j] for j in keep if j != i) for i in keep}
        worst = max(keep, key=lambda i: score[i])
        if score[worst] <= tolerance_mm:
            break
        most = max(var[worst, j] for j in keep if j != worst)
        dropped[names[worst]] = (score[worst], most)
        keep.remove(worst)
    return keep, dropped


def _axis_basis(a: np.ndarray, b: np.ndarray, e: np.ndarray):
    """Unit axis u (T, 3) from a to b and two unit normals p, q (T, 3) from world vector e."""
    u = b - a
    u = u / np.linalg.norm(u, axis=-1, keepdims=True)
    p = e - (u @ e)[:, None] * u
    p = p / np.linalg.norm(p, axis=-1, keepdims=True)
    q = np.cross(u, p)
    return u, p, q


def _circle_predictor(H, a: int, b: int, j: int, da: float, db: float, context: int):
    """Fill of marker j on the circle about markers a-b, its angle interpolated across the gap
    by a least-squares cubic through the angles measured on both sides, each side up to the
    next gap (:func:`recon.gapfill.unbroken_run`)."""
    T = H.shape[0]
    frames = np.arange(T)
    A, B, X = H[:, a], H[:, b], H[:, j]
    L = np.linalg.norm(B - A, axis=-1)
    apart = np.isfinite(L) & (L > MIN_SPACING_MM)
    mean_u = ((B - A)[apart] / L[apart, None]).sum(axis=0) if apart.any() else np.zeros(3)
    e = np.eye(3)[int(np.argmin(np.abs(mean_u)))]  # the world axis farthest from the line

    def circle(t):
        u, p, q = _axis_basis(A[t], B[t], e)
        x = (da**2 - db**2 + L[t] ** 2) / (2 * L[t])  # along u from a
        r = np.sqrt(np.maximum(da**2 - x**2, 0.0))
        return A[t] + x[:, None] * u, r, p, q

    def predict(have: np.ndarray, s: int, stop: int) -> np.ndarray | None:
        n = max(context, stop - s)
        before = unbroken_run(have, s, -1)[-n:]
        after = unbroken_run(have, stop, 1)[:n]
        if len(before) == 0 or len(after) == 0:
            return None
        knots = np.concatenate([before, after])
        if not apart[knots].all() or not apart[s:stop].all():
            return None  # the two markers coincide: no line to turn about
        c, _, p, q = circle(knots)
        v = X[knots] - c
        phi = np.unwrap(np.arctan2(np.einsum("ij,ij->i", v, q), np.einsum("ij,ij->i", v, p)))
        gap = frames[s:stop]
        # a least-squares cubic in time: the angle is smooth, its samples noisy
        degree = min(ANGLE_DEGREE, len(knots) - 1)
        centre, half = (knots[0] + knots[-1]) / 2, max((knots[-1] - knots[0]) / 2, 1)
        coef = np.polynomial.polynomial.polyfit((knots - centre) / half, phi, degree)
        ang = np.polynomial.polynomial.polyval((gap - centre) / half, coef)
        c, r, p, q = circle(gap)
        out = c + r[:, None] * (np.cos(ang)[:, None] * p + np.sin(ang)[:, None] * q)
        return out if np.isfinite(out).all() else None

    return predict


def fill_gaps_rigid(
    traj: Trajectory,
    markerset: MarkerSet,
    *,
    min_markers: int = 2,
    fill_tolerance_mm: float = DEFAULT_FILL_TOLERANCE_MM,
    rigid_tolerance_mm: float = DEFAULT_RIGID_TOLERANCE_MM,
) -> RigidFillResult:
    """Fill gaps of rigid hand markers from the others (see the module docstring).

    Parameters
    ----------
    traj : Trajectory
        (T, M, 3) positions with NaN gaps; markers are matched by name.
    markerset : MarkerSet
        Its rigid markers (:attr:`MarkerSet.rigid_indices`) are the candidate group.
    min_markers : int
        Fewest other group markers measured throughout a gap to fill it (2 or more; 2
        allows the circle fill).
    fill_tolerance_mm : float
        Largest estimated error of a fill, mm (> 0; ``math.inf`` fills whatever the
        estimate).
    rigid_tolerance_mm : float
        Largest variation of a marker's distances to the others over the trial, mm, for it
        to stay in the group.

    Returns
    -------
    RigidFillResult
    """
    tolerance = check_tolerance(fill_tolerance_mm)
    if not rigid_tolerance_mm > 0:
        raise ValueError(f"rigid_tolerance_mm: must be > 0, got {rigid_tolerance_mm}")
    names = [
        markerset.markers[i]
        for i in markerset.rigid_indices
        if markerset.markers[i] in traj.markers
    ]
    if len(names) < 3:
        return RigidFillResult(traj, [], [], tuple(names))
    cols = [traj.markers.index(n) for n in names]
    P = np.array(traj.positions)
    measured = traj.valid.copy()
    if traj.filled is not None:
        measured &= ~traj.filled
    keep, dropped = rigid_group(
        P[:, cols], measured[:, cols], names, rate_hz=traj.rate_hz, tolerance_mm=rigid_tolerance_mm
    )
    for name, (least, most) in dropped.items():
        log.info(
            "rigid fill: %s left out of the rigid group for this trial: its distances to the "
            "other rigid markers vary by %.2f to %.2f mm (more than %g mm)",
            name,
            least,
            most,
            rigid_tolerance_mm,
        )
    names = [names[k] for k in keep]
    cols = [cols[k] for k in keep]
    if len(names) < 3:
        return RigidFillResult(traj, [], [], tuple(names))
    H = P[:, cols]
    ok = measured[:, cols]
    ref = _reference_shape(H, ok)
    if ref is None:
        log.info("rigid fill: no frame with all rigid markers %s; nothing filled", names)
        return RigidFillResult(traj, [], [], tuple(names))
    need = max(min_markers, 2)
    new_filled = np.zeros(traj.valid.shape, dtype=bool)
    filled: list[Gap] = []
    unfilled: list[Gap] = []
    for gap in gap_runs(~traj.valid[:, cols], names):
        j = names.index(gap.marker)
        s, e = gap.start, gap.stop
        others = [k for k in range(len(names)) if k != j and ok[s:e, k].all()]
        if len(others) < need:
            unfilled.append(
                gap.judged(
                    reason=f"fewer than {need} other rigid markers are measured throughout it",
                )
            )
            continue
        if len(others) >= 3:
            guess, error, how = _fit_fill(H, ok, ref, j, others, s, e)
        else:
            guess, error, how = _circle_fill(H, ok, ref, j, others, s, e)
        if guess is not None and not np.isfinite(guess).all():
            guess = None
        if guess is None or not (error <= tolerance or math.isinf(tolerance)):
            if guess is None or math.isnan(error):
                why = f"{how}: nothing measured beside it to check a fill against"
            else:
                why = (
                    f"{how}: error estimated at {error:.2f} mm, above the fill tolerance of "
                    f"{tolerance:g} mm"
                )
            unfilled.append(gap.judged(error_mm=error, reason=why))
            continue
        P[s:e, cols[j]] = guess
        new_filled[s:e, cols[j]] = True
        filled.append(gap.judged(error_mm=error, reason=how))
    log_filled(filled, "rigid fill", log)
    log_unfilled(unfilled, traj.first_frame, "rigid fill", log)
    out = new_filled if traj.filled is None else (traj.filled | new_filled)
    return RigidFillResult(traj.replace(positions=P, filled=out), filled, unfilled, tuple(names))


def _fit_fill(H, ok, ref, j, others, s, e):
    """Marker j placed by the rigid fit to ``others`` in frames s..e-1; its error estimate."""
    how = f"rigid fit to {len(others)} markers"
    guess = np.empty((e - s, 3))
    worst_residual = 0.0
    for k, t in enumerate(range(s, e)):
        R, tr = _rigid_fit(ref[others], H[t, others])
        guess[k] = R @ ref[j] + tr
        fitted = ref[others] @ R.T + tr
        rms = float(np.sqrt(np.mean(np.sum((fitted - H[t, others]) ** 2, axis=-1))))
        worst_residual = max(worst_residual, rms)
    # frames beside the gap where j and the same markers were measured: place j, compare
    usable = ok[:, j] & ok[:, others].all(axis=1)
    frames = np.flatnonzero(usable)
    check = np.concatenate([frames[frames < s][-CHECK_FRAMES:], frames[frames >= e][:CHECK_FRAMES]])
    if len(check) == 0:
        return guess, math.nan, how
    squares = []
    for t in check:
        R, tr = _rigid_fit(ref[others], H[t, others])
        squares.append(float(np.sum((R @ ref[j] + tr - H[t, j]) ** 2)))
    noise = noise_sd_mm(H[:, j], ok[:, j])
    checked = PEAK_PER_RMS * math.sqrt(max(np.mean(squares) - 3 * noise**2, 0.0))
    return guess, max(checked, worst_residual), how


def _circle_fill(H, ok, ref, j, others, s, e):
    """Marker j on the circle about the two ``others``, its angle splined; error estimate."""
    a, b = others
    how = "circle about 2 markers"
    da = float(np.linalg.norm(ref[j] - ref[a]))
    db = float(np.linalg.norm(ref[j] - ref[b]))
    predict = _circle_predictor(H, a, b, j, da, db, CONTEXT_FRAMES)
    known = ok[:, j] & ok[:, a] & ok[:, b]
    guess = predict(known, s, e)
    if guess is None:
        return None, math.nan, how
    error, _ = leave_out_error(
        predict, H[:, j], known, s, e, noise_mm=noise_sd_mm(H[:, j], ok[:, j])
    )
    return guess, error, how
