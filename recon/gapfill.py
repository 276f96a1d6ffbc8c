"""Gap filling: cubic splines across short interior gaps, each fill checked for its error.

Each gap of a marker (a run of frames without a position) that has measured frames on both
sides and is at most ``max_gap_frames`` long is bridged by a cubic spline (scipy
``CubicSpline``, not-a-knot ends) through up to ``context_frames`` frames with a position on
each side, up to the next gap, fitted per marker to all three axes, as the paper did.

Gap length alone does not bound a spline's error: ten frames of a finger flexing four times
a second are bridged millimetres off, ten frames of a slow reach within microns. So each
fill's error is estimated from the marker's own motion next to the gap
(:func:`leave_out_error`): artificial gaps of the same length are cut into the measured
stretches on either side (at least one on each), bridged the same way, and the bridges
compared with the samples that were measured there; their RMS difference, less the
marker's measurement noise (from its fourth differences, :func:`noise_sd_mm`), scaled to
the largest error along a gap, is the gap's ``error_mm``, mm. A gap is filled only when
that estimate is at most ``fill_tolerance_mm``; otherwise it stays a gap (a gap is better
than a wrong point).

Gaps left empty are logged, per marker, with the reason: touching the trial's start or end
(nothing to interpolate from on that side), longer than ``max_gap_frames``, too short a
measured stretch on one side to check a fill against, or an estimated error above the
tolerance. The frames that were filled are recorded in ``Trajectory.filled``.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from recon.trajectory import Trajectory

logger = logging.getLogger(__name__)

__all__ = [
    "CHECK_WINDOWS_PER_SIDE",
    "DEFAULT_FILL_TOLERANCE_MM",
    "Gap",
    "GapFillResult",
    "check_tolerance",
    "fill_gaps_spline",
    "find_gaps",
    "gap_runs",
    "leave_out_error",
    "leave_out_windows",
    "log_unfilled",
    "noise_sd_mm",
    "unbroken_run",
]

#: Largest estimated error of a fill, mm, below which a gap is filled (Vicon Nexus's rule:
#: a gap is better than a wrong point).
DEFAULT_FILL_TOLERANCE_MM = 0.2
#: Artificial gaps cut on each side of a gap to check its fill.
CHECK_WINDOWS_PER_SIDE = 2
#: Measured frames kept between a gap and the artificial gaps that check it, and between
#: those, so that each is bridged from its own measured neighbours.
CHECK_MARGIN_FRAMES = 3


@dataclass(frozen=True)
class Gap:
    """A run of frames in which one marker has no position.

    ``start`` and ``stop`` are 0-based frame indices into the trajectory, ``stop`` exclusive.
    ``error_mm`` is the estimated largest error of its fill, mm (for a gap left empty, of the
    fill that was refused; NaN when none could be estimated), and ``reason`` says how it was
    filled or why it was left. Neither takes part in comparisons.
    """

    marker: str
    start: int
    stop: int
    error_mm: float = field(default=math.nan, compare=False)
    reason: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        if not 0 <= self.start < self.stop:
            raise ValueError(
                f"Gap: need 0 <= start < stop, got start={self.start}, stop={self.stop}"
            )

    @property
    def length(self) -> int:
        """Number of frames in the gap."""
        return self.stop - self.start

    def judged(self, *, error_mm: float = math.nan, reason: str = "") -> Gap:
        """This gap with its fill's estimated error and the reason it was filled or left."""
        return Gap(self.marker, self.start, self.stop, error_mm=float(error_mm), reason=reason)

    def frames_text(self, first_frame: int = 1) -> str:
        """``frames 12-41`` (or ``frame 12``) as the file counts frames."""
        a, b = self.start + first_frame, self.stop - 1 + first_frame
        return f"frame {a}" if a == b else f"frames {a}-{b}"


@dataclass(frozen=True)
class GapFillResult:
    """Outcome of gap filling.

    Attributes
    ----------
    trajectory : Trajectory
        The trajectory with filled gaps; its ``filled`` mask is True at filled samples (merged
        with any mask it had before).
    filled : list of Gap
        Gaps that were bridged, each with its estimated error.
    unfilled : list of Gap
        Gaps left NaN, each with its reason (and the estimated error of the refused fill).
    """

    trajectory: Trajectory
    filled: list[Gap]
    unfilled: list[Gap]


def find_gaps(traj: Trajectory) -> list[Gap]:
    """All gaps of all markers, ordered by marker then frame."""
    return gap_runs(~traj.valid, traj.markers)


def gap_runs(mask: np.ndarray, names) -> list[Gap]:
    """Runs of True in each column of ``mask`` (T, M) bool, as gaps of ``names`` (M,), ordered
    by marker then frame."""
    padded = np.zeros((mask.shape[0] + 2, mask.shape[1]), dtype=np.int8)
    padded[1:-1] = mask
    edges = np.diff(padded, axis=0)  # +1 at a run's first frame, -1 after its last
    gaps = []
    for m, name in enumerate(names):
        starts = np.flatnonzero(edges[:, m] == 1)
        stops = np.flatnonzero(edges[:, m] == -1)
        gaps += [Gap(name, int(a), int(b)) for a, b in zip(starts, stops, strict=True)]
    return gaps


def check_tolerance(fill_tolerance_mm: float) -> float:
    """``fill_tolerance_mm`` as a float, > 0 (``math.inf`` fills whatever the estimate)."""
    if isinstance(fill_tolerance_mm, bool) or not isinstance(
        fill_tolerance_mm, int | float | np.integer | np.floating
    ):
        raise ValueError(f"fill_tolerance_mm: expected a number, got {fill_tolerance_mm!r}")
    value = float(fill_tolerance_mm)
    if not value > 0:
        raise ValueError(f"fill_tolerance_mm: must be > 0, got {fill_tolerance_mm}")
    return value


def leave_out_windows(
    known: np.ndarray,
    start: int,
    stop: int,
    *,
    per_side: int = CHECK_WINDOWS_PER_SIDE,
    margin: int = CHECK_MARGIN_FRAMES,
) -> list[tuple[int, int]]:
    """Artificial gaps of the gap ``[start, stop)``'s length beside it, where all is known.

    Up to ``per_side`` windows before the gap and as many after it, nearest first, each
    ``margin`` known frames away from the gap and from the next window, and each with a
    known frame on both of its sides (so that it is interior).

    Parameters
    ----------
    known : (T,) bool
        Frames whose samples are measured (the truth the windows are checked against).

    Returns
    -------
    list of (int, int)
        ``(start, stop)`` of each window, stop exclusive.
    """
    T = len(known)
    n = stop - start
    out = []
    for side in (-1, 1):
        edge = start if side < 0 else stop  # first frame beside the gap, on this side
        for k in range(per_side):
            if side < 0:
                e = edge - margin - k * (n + margin)
                s = e - n
            else:
                s = edge + margin + k * (n + margin)
                e = s + n
            lo, hi = s - margin, e + margin  # the window and the known frames around it
            if s < 1 or e > T - 1:
                break
            if not known[max(lo, 0) : min(hi, T)].all():
                break  # the measured stretch on this side ends here
            out.append((s, e))
    return out


#: Ratio of a fill's largest error to its RMS error, for an error that rises from the
#: gap's ends to its middle (√2 for half a sine wave; 1.37 for a parabola).
PEAK_PER_RMS = math.sqrt(2.0)
#: Sum of the squared weights of a fourth difference (1, -4, 6, -4, 1): white noise of SD σ
#: has fourth differences of variance 70 σ².
FOURTH_DIFFERENCE_GAIN = 70.0


def noise_sd_mm(track: np.ndarray, known: np.ndarray) -> float:
    """Measurement noise of one marker, mm per coordinate, from its fourth differences.

    A marker's motion is smooth at the frame rate (a finger flexing twice a second at
    120 Hz has fourth differences of a few microns), so the fourth differences of its
    measured runs are its noise; their robust spread (1.4826 × the median absolute value)
    over √70 is the noise's SD.

    Parameters
    ----------
    track : (T, 3) float
    known : (T,) bool
        Measured frames.
    """
    ok = known[4:] & known[3:-1] & known[2:-2] & known[1:-3] & known[:-4]
    if not ok.any():
        return 0.0
    d4 = track[4:] - 4 * track[3:-1] + 6 * track[2:-2] - 4 * track[1:-3] + track[:-4]
    d4 = d4[ok]
    mad = np.median(np.abs(d4 - np.median(d4, axis=0)), axis=0)
    return float(np.sqrt(np.mean((1.4826 * mad) ** 2) / FOURTH_DIFFERENCE_GAIN))


def leave_out_error(
    predict: Callable[[np.ndarray, int, int], np.ndarray | None],
    truth: np.ndarray,
    known: np.ndarray,
    start: int,
    stop: int,
    *,
    noise_mm: float = 0.0,
    per_side: int = CHECK_WINDOWS_PER_SIDE,
    margin: int = CHECK_MARGIN_FRAMES,
) -> tuple[float, int]:
    """The largest error to expect of a fill method on ``[start, stop)``, mm, from its errors
    on artificial gaps of the same length beside it.

    Each artificial gap (:func:`leave_out_windows`) is filled by ``predict`` and compared
    with the measured samples there. Their RMS difference, less the measured samples' own
    noise (``noise_mm`` per coordinate: 3 ``noise_mm``² in mean square), times
    :data:`PEAK_PER_RMS`, is that gap's largest error; the estimate is the largest of them.
    It needs an artificial gap checked on each side: a fill's error comes from the motion
    at both of its ends, and a marker seen only briefly on one side (between two gaps, as it
    is hidden and found again) is where a fill goes wrong unseen from the other side.

    Parameters
    ----------
    predict : callable ``(known, s, e) -> (e - s, 3) float or None``
        The fill method: positions for frames ``s..e-1`` from the frames that ``known``
        (T,) bool marks (the artificial gap is marked unknown), or None when it cannot fill.
    truth : (T, 3) float
        The measured positions, mm.
    known : (T,) bool
        Frames whose samples are measured (NaN-free in ``truth``).
    start, stop : int
        The gap to be filled (stop exclusive).
    noise_mm : float
        Noise SD of the measured samples per coordinate, mm (:func:`noise_sd_mm`).

    Returns
    -------
    (float, int)
        The estimate (NaN unless a window could be checked on each side), and the number
        of windows checked.
    """
    worst, checked, sides = 0.0, 0, set()
    for s, e in leave_out_windows(known, start, stop, per_side=per_side, margin=margin):
        cut = known.copy()
        cut[s:e] = False
        cut[start:stop] = False
        guess = predict(cut, s, e)
        if guess is None:
            continue
        mean_square = float(np.mean(np.sum((guess - truth[s:e]) ** 2, axis=-1)))
        rms = math.sqrt(max(mean_square - 3 * noise_mm**2, 0.0))
        worst = max(worst, PEAK_PER_RMS * rms)
        checked += 1
        sides.add(s < start)
    return (worst if len(sides) == 2 else math.nan), checked


def unbroken_run(have: np.ndarray, edge: int, side: int) -> np.ndarray:
    """The frames of the unbroken run of ``have`` (T,) bool that ends just before ``edge``
    (``side`` -1) or starts at it (+1), in time order: a spline's context stops at the next
    gap, or it would bridge that gap too."""
    if side < 0:
        lost = np.nonzero(~have[:edge])[0]
        return np.arange(lost[-1] + 1 if len(lost) else 0, edge)
    lost = np.nonzero(~have[edge:])[0]
    return np.arange(edge, edge + lost[0] if len(lost) else len(have))


def _spline_predictor(track: np.ndarray, context_frames: int):
    """The spline fill of one marker's track (T, 3) as a ``predict`` of leave_out_error."""
    from scipy.interpolate import CubicSpline

    frames = np.arange(len(track))

    def predict(have: np.ndarray, s: int, e: int) -> np.ndarray | None:
        before = unbroken_run(have, s, -1)[-context_frames:]
        after = unbroken_run(have, e, 1)[:context_frames]
        if len(before) == 0 or len(after) == 0:
            return None
        knots = np.concatenate([before, after])
        if len(knots) < 2:
            return None
        return CubicSpline(knots, track[knots])(frames[s:e])

    return predict


def fill_gaps_spline(
    traj: Trajectory,
    *,
    max_gap_frames: int = 10,
    context_frames: int = 10,
    fill_tolerance_mm: float = DEFAULT_FILL_TOLERANCE_MM,
) -> GapFillResult:
    """Fill interior gaps of up to ``max_gap_frames`` frames with cubic splines, where the
    fill's estimated error is at most ``fill_tolerance_mm`` (see the module docstring).

    Parameters
    ----------
    traj : Trajectory
        Positions (T, M, 3) with NaN in gaps. Samples already flagged in ``traj.filled`` are
        used as the spline's context but never as the truth a fill is checked against.
    max_gap_frames : int
        Longest gap (in frames) that is filled; 0 fills nothing.
    context_frames : int
        Frames with a position used on each side of a gap (fewer where the trial or another
        gap comes first), at least 1.
    fill_tolerance_mm : float
        Largest estimated error of a fill, mm (> 0; ``math.inf``: fill whatever the
        estimate, even where none can be made).

    Returns
    -------
    GapFillResult
        The filled trajectory (residuals stay NaN at filled samples) and the gaps that were
        and were not filled, each with its estimated error and reason.
    """
    if isinstance(max_gap_frames, bool) or not isinstance(max_gap_frames, int | np.integer):
        raise ValueError(f"max_gap_frames: expected an int, got {max_gap_frames!r}")
    if max_gap_frames < 0:
        raise ValueError(f"max_gap_frames: must be >= 0, got {max_gap_frames}")
    if context_frames < 1:
        raise ValueError(f"context_frames: must be >= 1, got {context_frames}")
    tolerance = check_tolerance(fill_tolerance_mm)

    positions = np.array(traj.positions)  # writable copy
    valid = traj.valid
    measured = valid if traj.filled is None else valid & ~traj.filled
    filled_mask = np.zeros((traj.n_frames, traj.n_markers), dtype=bool)
    filled: list[Gap] = []
    unfilled: list[Gap] = []
    T = traj.n_frames
    for gap in find_gaps(traj):
        m = traj.markers.index(gap.marker)
        a, b = gap.start, gap.stop
        if a == 0 and b == T:
            unfilled.append(gap.judged(reason="the marker has no position in the trial"))
            continue
        if a == 0:
            unfilled.append(
                gap.judged(
                    reason="it touches the trial's start: nothing before it to interpolate from",
                )
            )
            continue
        if b == T:
            unfilled.append(
                gap.judged(
                    reason="it touches the trial's end: nothing after it to interpolate from"
                )
            )
            continue
        if gap.length > max_gap_frames:
            unfilled.append(
                gap.judged(
                    reason=f"it is longer than {max_gap_frames} frames, the longest gap filled "
                    "by the spline",
                )
            )
            continue
        predict = _spline_predictor(positions[:, m], context_frames)
        noise = noise_sd_mm(positions[:, m], measured[:, m])
        error, _ = leave_out_error(predict, positions[:, m], measured[:, m], a, b, noise_mm=noise)
        if not error <= tolerance and not (math.isnan(error) and math.isinf(tolerance)):
            reason = (
                f"no measured stretch of {gap.length + 2 * CHECK_MARGIN_FRAMES} frames on each "
                "side of it to check a fill against"
                if math.isnan(error)
                else f"the spline's error is estimated at {error:.2f} mm, above the fill "
                f"tolerance of {tolerance:g} mm"
            )
            unfilled.append(gap.judged(error_mm=error, reason=reason))
            continue
        positions[a:b, m] = predict(valid[:, m], a, b)
        filled_mask[a:b, m] = True
        filled.append(gap.judged(error_mm=error, reason="cubic spline"))
    if traj.filled is not None:
        filled_mask |= traj.filled
    log_filled(filled, "spline fill")
    log_unfilled(unfilled, traj.first_frame, "spline fill")
    return GapFillResult(
        trajectory=traj.replace(positions=positions, filled=filled_mask),
        filled=filled,
        unfilled=unfilled,
    )


def log_filled(gaps: list[Gap], what: str, log: logging.Logger = logger) -> None:
    """Log the gaps a fill filled: how many, how many samples, the largest estimated error."""
    if gaps:
        log.info(
            "%s: %d gap(s), %d samples, largest estimated error %.3f mm",
            what,
            len(gaps),
            sum(g.length for g in gaps),
            np.nanmax([g.error_mm for g in gaps] + [0.0]),
        )


def log_unfilled(
    gaps: list[Gap], first_frame: int, what: str, log: logging.Logger = logger
) -> None:
    """Log the gaps a fill left empty, one line per marker, each gap with its reason."""
    by_marker: dict[str, list[Gap]] = {}
    for g in gaps:
        by_marker.setdefault(g.marker, []).append(g)
    for marker, items in by_marker.items():
        log.info(
            "%s: %s left empty: %s",
            what,
            marker,
            "; ".join(f"{g.frames_text(first_frame)} ({g.reason})" for g in items),
        )
